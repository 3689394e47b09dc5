"""benchmarks/table.py: the performance table of benchmarks/README.md, laid out from the
rows the committed benchmark records carry; the row builders and rows.py, which put them
there."""

import json
import re
import shutil
import subprocess
import sys

import pytest

from tests.helpers import BENCHMARKS, load_benchmark

RESULTS = BENCHMARKS / "results"

table = load_benchmark("table")
rows = load_benchmark("rows")
common = load_benchmark("_common")
fmt = load_benchmark("_format")

CPU = {"cpu_count": 2, "cpu_model": "Intel(R) Xeon(R) Processor", "jax_backend": "cpu",
       "gpus": []}


def _committed():
    """(path, record) of every committed benchmark record."""
    out = []
    for path in sorted(RESULTS.glob("*.json")):
        record = json.loads(path.read_text())
        if isinstance(record, dict) and "benchmark" in record:
            out.append((path, record))
    return out


def _readme(tmp_path):
    path = tmp_path / "README.md"
    path.write_text(f"# project\n\nintro\n\n{table.START}\nold table\n{table.END}\n\nmore\n")
    return path


def _write(folder, name, record):
    path = folder / f"{name}.json"
    path.write_text(json.dumps(record))
    return path


def _copy_results(tmp_path, prefix):
    """The committed JSON in ``tmp_path``, and the newest record of ``prefix`` read back."""
    for path in RESULTS.glob("*.json"):
        shutil.copy(path, tmp_path)
    paths = sorted(tmp_path.glob(f"{prefix}*.json"))
    if not paths:
        pytest.skip(f"no {prefix} JSON committed")
    return paths[-1], json.loads(paths[-1].read_text())


def _check(tmp_path, capsys, results):
    """``table.py --check`` of a README holding the committed table against ``results``:
    its exit status and stderr."""
    readme = _readme(tmp_path)
    table.write_readme(readme, RESULTS)
    code = table.main(["--readme", str(readme), "--results", str(results), "--check"])
    return code, capsys.readouterr().err


# --- the committed records and benchmarks/README.md ------------------------------------


def test_the_blocks_live_in_benchmarks_readme_and_match_the_committed_json():
    assert table.README == BENCHMARKS / "README.md"
    text = table.README.read_text()
    for script in ("table", "goals", "scaling"):
        block = load_benchmark(script).BLOCK
        assert text.count(block.start) == 1 and text.count(block.end) == 1
        assert block.main(["--check"]) == 0, f"run: python benchmarks/{script}.py --write-readme"
    # The main README points here and holds no block of its own.
    main = (BENCHMARKS.parent / "README.md").read_text()
    assert "benchmarks/README.md" in main
    assert "<!-- performance table" not in main and "<!-- scaling estimate" not in main


def test_every_committed_record_carries_the_rows_its_builder_makes():
    committed = _committed()
    assert committed, "no benchmark JSON committed"
    for path, record in committed:
        assert "table" in record, f"run: python benchmarks/rows.py {path}"
        assert "error" not in record["table"], path.name
        assert record["table"] == rows.rebuilt(record)["table"], path.name
    assert rows.main(["--check"]) == 0


def test_every_committed_benchmark_has_a_row():
    headline = table.headline_rows(RESULTS)
    assert {r["benchmark"] for _, r in _committed()} <= {r[1] for r in headline}
    text = table.render(RESULTS)
    assert "python benchmarks/table.py --write-readme" in text
    assert "benchmarks/results/" in text
    header = next(line for line in text.splitlines() if line.startswith("| Device"))
    assert header == "| Device | Benchmark | Figure | jaxintent | Peer | Ratio | Floor |"
    assert all(len(r) == 7 for r in headline)


# --- table.py: any benchmark's rows, laid out ------------------------------------------


def _toy(created="1", machine=CPU, **table_key):
    """A record of a benchmark table.py has never heard of: nothing but its rows."""
    headline = [fmt.row("toy at N=3", "3 ex/s", "peer", "1 ex/s", "3×", "30% of copy"),
                fmt.row("toy alone", "2 s")]
    return {"benchmark": "toy", "created": created, "machine": machine,
            "table": {"headline": headline,
                      "scaling": [{"what": "ex/s", "series": "N=1: 1, 3: 3"}], **table_key}}


def test_any_benchmark_is_laid_out_from_its_rows_alone(tmp_path):
    _write(tmp_path, "toy", _toy())
    svm = next(r for p, r in _committed() if r["benchmark"] == "svm")
    _write(tmp_path, "svm", {**svm, "machine": CPU})
    device = "CPU 2 cores (Intel Xeon)"
    svm_rows = [[device, "svm", r["figure"], r["jaxintent"], f"{r['peer']}: {r['peer_figure']}",
                 r["ratio"], r["floor"]] for r in svm["table"]["headline"]]
    # A benchmark named in table.ORDER comes first; the others after it, by name.
    assert table.headline_rows(tmp_path) == svm_rows + [
        [device, "toy", "toy at N=3", "3 ex/s", "peer: 1 ex/s", "3×", "30% of copy"],
        [device, "toy", "toy alone", "2 s", "", "", ""]]
    assert table.scaling_rows(tmp_path)[-1] == [device, "toy: ex/s", "N=1: 1, 3: 3"]
    text = table.render(tmp_path)
    assert "| toy | toy alone | 2 s |  |  |  |" in text


def test_newest_per_benchmark_and_device(tmp_path):
    robot = sorted(RESULTS.glob("robot-cpu*.json"))
    if not robot:
        pytest.skip("no robot JSON committed")
    record = json.loads(robot[0].read_text())

    def variant(name, created, ratio, machine=None):
        changed = {**record, "created": created, "mjx_over_rollout": ratio,
                   "machine": machine or record["machine"]}
        _write(tmp_path, name, rows.rebuilt(changed))

    variant("robot-a", "20000101T000000Z", 99.0)
    variant("robot-b", "20300101T000000Z", 2.5)
    variant("robot-c", "19990101T000000Z", 7.0, {
        "jax_backend": "gpu", "gpus": ["NVIDIA H100 80GB HBM3, 81559 MiB, 550"]})
    headline = table.headline_rows(tmp_path)
    assert [(r[0], r[5]) for r in headline] == [(table.device_name(record["machine"]), "2.5×"),
                                                ("NVIDIA H100 80GB HBM3", "7×")]


# --- errors: exit status 2, naming the file and the field ------------------------------


def test_a_record_without_rows_is_an_error_until_rows_py_adds_them(tmp_path, capsys):
    path, record = _copy_results(tmp_path, "gesture-")
    del record["table"]
    path.write_text(json.dumps(record, indent=2) + "\n")
    with pytest.raises(table.BadResult, match=rf"^{re.escape(path.name)} .*no field 'table'"):
        table.render(tmp_path)
    code, err = _check(tmp_path, capsys, tmp_path)
    assert code == 2 and path.name in err and "benchmarks/rows.py" in err
    assert rows.main(["--check", str(path)]) == 1  # stale, and left so
    assert "table" not in json.loads(path.read_text())
    assert rows.main([str(path)]) == 0
    assert json.loads(path.read_text())["table"] == rows.rebuilt(record)["table"]
    assert table.render(tmp_path) == table.render(RESULTS)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t["headline"][0].pop("ratio"), r"'table\.headline\[0\]\.ratio' is missing"),
    (lambda t: t["headline"][0].update(jaxintent=3.5),
     r"'table\.headline\[0\]\.jaxintent' holds 3\.5, not a string"),
    (lambda t: t["headline"][0].update(ration="2×"),
     r"'table\.headline\[0\]\.ration' is none of figure, "),
    (lambda t: t["headline"][0].update(figure=" "), r"'table\.headline\[0\]\.figure' is empty"),
    (lambda t: t["headline"].__setitem__(0, "a row"), r"'table\.headline\[0\]' is not an obj"),
    (lambda t: t.pop("headline"), r"'table\.headline' is missing or not a list"),
    (lambda t: t["scaling"][0].pop("series"), r"'table\.scaling\[0\]\.series' is missing"),
    (lambda t: t.update(error="KeyError: 'n'"), r"row builder's error \(KeyError: 'n'\)"),
])
def test_a_malformed_row_is_an_error_naming_the_file_and_the_field(tmp_path, capsys, edit,
                                                                    message):
    path, record = _copy_results(tmp_path, "gesture-")
    edit(record["table"])
    path.write_text(json.dumps(record))
    with pytest.raises(table.BadResult, match=rf"^{re.escape(path.name)} .*{message}"):
        table.render(tmp_path)
    code, err = _check(tmp_path, capsys, tmp_path)
    assert code == 2 and path.name in err and re.search(message, err)
    readme = _readme(tmp_path)
    args = ["--readme", str(readme), "--results", str(tmp_path)]
    assert table.main([*args, "--write-readme"]) == 2
    assert "old table" in readme.read_text()  # left as it was


def test_a_builder_failing_keeps_the_measurement_and_the_table_names_the_file(tmp_path,
                                                                              capsys):
    path, record = _copy_results(tmp_path, "speech-cpu")
    row = record["inference"][0]
    # The field the builder reads: the best PyTorch form where the row holds one.
    key = "torch_s" if row.get("torch_best") is None else "torch_best_s"
    row["torch_seconds"] = row.pop(key)
    path.write_text(json.dumps(record))
    assert rows.main([str(path)]) == 2  # as speech.py would have written it
    written = json.loads(path.read_text())
    assert written["table"] == {"error": f"KeyError: '{key}'"}
    assert written["inference"][0]["torch_seconds"] == row["torch_seconds"]
    code, err = _check(tmp_path, capsys, tmp_path)
    assert code == 2 and path.name in err and f"KeyError: '{key}'" in err


def test_a_benchmark_without_a_builder_is_an_error_in_rows_py(tmp_path, capsys):
    path = _write(tmp_path, "rocket", {"benchmark": "rocket-launch", "created": "1"})
    assert rows.main([str(path)]) == 2
    assert "benchmarks/_rocket_rows.py does not exist" in capsys.readouterr().err
    assert rows.builder("fusion-profile") is rows.BUILDERS["fusion"].table


def test_missing_markers_are_an_error(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text("# project\n")
    for action in ("--write-readme", "--check"):
        assert table.main(["--readme", str(readme), "--results", str(RESULTS), action]) == 2
        assert table.START in capsys.readouterr().err
    assert readme.read_text() == "# project\n"


# --- writing and checking a README -----------------------------------------------------


def test_write_then_check(tmp_path, capsys):
    readme = _readme(tmp_path)
    args = ["--readme", str(readme), "--results", str(RESULTS)]
    assert table.main([*args, "--check"]) == 1
    assert table.main([*args, "--write-readme"]) == 0
    text = readme.read_text()
    assert text.startswith("# project\n\nintro\n\n" + table.START)
    assert text.endswith(table.END + "\n\nmore\n")
    assert "old table" not in text
    assert table.render(RESULTS) in text
    assert table.main([*args, "--check"]) == 0
    assert table.main([*args, "--write-readme"]) == 0  # unchanged: idempotent
    assert readme.read_text() == text
    readme.write_text(text.replace("| svm |", "| svm (edited) |", 1).replace("×", "x", 1))
    assert table.main([*args, "--check"]) == 1
    assert "differs" in capsys.readouterr().err


@pytest.mark.parametrize("script", ["scaling", "goals"])
def test_every_readme_block_is_written_and_checked_alike(script, tmp_path, capsys):
    block = load_benchmark(script).BLOCK
    readme = tmp_path / "README.md"
    readme.write_text("# project\n")
    args = ["--readme", str(readme), "--results", str(RESULTS)]
    assert block.main([*args, "--check"]) == 2
    assert block.start in capsys.readouterr().err
    readme.write_text(f"# project\n\n{block.start}\nold\n{block.end}\n\nmore\n")
    assert block.main([*args, "--check"]) == 1
    assert block.main([*args, "--write-readme"]) == 0
    text = readme.read_text()
    assert text.endswith(f"{block.render(RESULTS)}\n{block.end}\n\nmore\n")
    assert block.main([*args, "--check"]) == 0
    assert block.main([*args, "--write-readme"]) == 0 and readme.read_text() == text


# --- the scripts write their rows ------------------------------------------------------


def test_a_result_rebuilds_its_rows_at_each_save_and_keeps_a_failing_builders_error(
        tmp_path, capsys):
    def builder(record):
        return {"headline": [fmt.row(f"{len(record['done'])} done", fmt.seconds(0.5))],
                "scaling": []}

    result = common.Result(tmp_path, rows=builder)
    path = result.save("toy", {"done": ["a"]})
    assert json.loads(path.read_text())["table"]["headline"][0]["figure"] == "1 done"
    result.save("toy", {"done": ["a", "b"]})
    record = json.loads(path.read_text())
    assert record["table"]["headline"] == [fmt.row("2 done", "500 ms")]
    assert list(record)[-1] == "table" and record["done"] == ["a", "b"]
    result.rows = lambda record: record["missing"]
    result.save("toy", {"done": ["a", "b", "c"]})
    record = json.loads(path.read_text())
    assert record["table"] == {"error": "KeyError: 'missing'"}
    assert record["done"] == ["a", "b", "c"]  # the measurement is kept
    assert "its table rows failed: KeyError: 'missing'" in capsys.readouterr().err


def test_fusion_profile_names_the_kernels_of_evaluate_subsets(tmp_path):
    # A subprocess: the trace flag is read when JAX's backend starts.
    subprocess.run([sys.executable, str(BENCHMARKS / "fusion.py"), "--profile", "--max-n",
                    "3000", "--out", str(tmp_path)], check=True, capture_output=True,
                   timeout=300)
    (path,) = tmp_path.glob("fusion-profile-*.json")
    record = json.loads(path.read_text())
    assert record["benchmark"] == "fusion-profile" and record["n"] == 3000
    kernels = record["kernels"]
    assert sum(k["share"] for k in kernels) == pytest.approx(1.0)
    assert all(k["calls"] >= 1 and k["ms"] >= 0 for k in kernels)
    assert "exp" in {k["operation"] for k in kernels}
    # The script wrote its own row, and the table lays it out as it is.
    (row,) = record["table"]["headline"]
    assert row["figure"] == ("where `evaluate_subsets` spends its time, N=3,000 "
                             f"(chunk {record['chunk']:,})")
    assert f" in {len(kernels)} kernels; " in row["jaxintent"]
    assert record["table"] == rows.rebuilt(record)["table"]
    assert [r[2:4] for r in table.headline_rows(tmp_path)] == [[row["figure"],
                                                                row["jaxintent"]]]


# --- the row builders ------------------------------------------------------------------


def test_fusion_rows_and_scaling(tmp_path):
    measured = [{"n": n, "implementation": impl, "jax_examples_per_s": 3e6 * k,
                 "numpy_examples_per_s": 1e6, "ratio_vs_numpy": 3.0 * k,
                 "fraction_of_copy_bandwidth": 0.42}
                for k, n in enumerate((10**4, 10**5, 10**6), 1) for impl in ("default", "sums")]
    _write(tmp_path, "fusion", rows.rebuilt({
        "benchmark": "fusion", "created": "20261212T000000Z", "M": 4, "K": 9, "subsets": 15,
        "machine": CPU, "rows": measured}))
    (row,) = table.headline_rows(tmp_path)
    assert row == ["CPU 2 cores (Intel Xeon)", "fusion", "fuse 15 subsets (M=4, K=9), N=1e6",
                   "9M ex/s", "numpy: 1M ex/s", "9×", "42% of copy bandwidth"]
    (scaling,) = table.scaling_rows(tmp_path)
    assert scaling[1:] == ["fusion: examples/s (× numpy)",
                           "N=1e4: 3M ex/s (3×), 1e5: 6M ex/s (6×), 1e6: 9M ex/s (9×)"]


def test_nothing_to_compare_is_no_row_and_no_error(tmp_path):
    path, record = _copy_results(tmp_path, "svm-")
    full = table.headline_rows(tmp_path)
    # scikit-learn skipped at every size (--sklearn-budget): no row to compare with.
    for row in record["rows"]:
        for field in ("sklearn_fit_s", "sklearn_predict_s", "sklearn_accuracy", "mean_abs_dp",
                      "fit_speedup", "predict_speedup"):
            row.pop(field, None)  # rows past the budget have none already
        row["sklearn"] = "skipped: fit estimated at 900 s > --sklearn-budget"
    path.write_text(json.dumps(rows.rebuilt(record)))
    (tmp_path / "broken.json").write_text("{not json")
    (tmp_path / "run-x.json").write_text(json.dumps({"runs": []}))
    after = table.headline_rows(tmp_path)
    # The stripped record's svm rows are gone (another machine's svm record keeps its
    # own); every other row is unchanged.
    assert [r for r in after if r[1] != "svm"] == [r for r in full if r[1] != "svm"]
    kept, before = ([r for r in rows_ if r[1] == "svm"] for rows_ in (after, full))
    assert len(kept) < len(before) and all(r in before for r in kept)
    assert "svm: fit time" in table.render(tmp_path)  # the JAX times still scale


def test_distributed_rows_name_what_was_skipped_and_need_no_speedup_yet():
    build = rows.builder("distributed")

    def row(p, d, seconds):
        return {"processes": p, "devices_per_process": d,
                "handovers": {"batch": 1024, "env_steps_per_s": 1e6 / seconds,
                              "call_s": seconds},
                "subsets": {"examples": 10**7, "examples_per_s": 1e8 / seconds,
                            "call_s": seconds}}

    skipped = {"processes": 2, "devices_per_process": 1,
               "skipped": "needs 2 GPUs, this machine has 1"}
    lone = build({"rows": [row(1, 1, 2.0), skipped]})["headline"]
    assert [r["figure"].endswith("1 process × 1 device") for r in lone] == [True, True]
    assert all("needs 2 GPUs, this machine has 1" in r["peer"] for r in lone)
    assert all(r["ratio"] == "" for r in lone)
    # With a configuration beside it, the 1 x 1 row is the peer, not a row of its own; the
    # ratio comes from the call times (a record saved midway has no `speedup` yet).
    full = build({"rows": [row(1, 1, 2.0), row(2, 1, 0.5), skipped]})["headline"]
    assert len(full) == 2 and all("2 processes × 1 device" in r["figure"] for r in full)
    assert all(r["peer"] == "1 process × 1 device" for r in full)
    assert [r["ratio"] for r in full] == ["4×", "4×"]
    assert build({"rows": [skipped]}) == {"headline": [], "scaling": []}  # nothing measured


# --- the scaling estimate --------------------------------------------------------------


def test_the_scaling_estimate_follows_its_model(tmp_path):
    scaling = load_benchmark("scaling")
    machine = {"jax_backend": "gpu", "jax_devices": ["NVIDIA H100 80GB HBM3"],
               "cpu_count": 16, "cpu_model": "x"}
    handovers = {"benchmark": "robot-handovers", "created": "1", "machine": machine,
                 "episodes": 10**5, "steps": 2500, "env_steps_per_s": 1e7, "plan_s": 2.0,
                 "plan_compile_s": 3.0, "simulate_compile_s": 7.0}
    row = {"processes": 1, "devices_per_process": 1,
           "handovers": {"plan_bytes_per_episode": 1000.0,
                         "monitor_bytes_per_episode": 100.0}}
    distributed = {"benchmark": "distributed", "created": "1",
                   "machine": {"jax_backend": "cpu", "cpu_count": 2}, "rows": [row]}
    for name, record in (("h", handovers), ("d", distributed)):
        _write(tmp_path, name, record)
    text = scaling.render(tmp_path)
    # 8 GPUs: 1e7 x 2500 / (8 x 1e7) = 312.5 s simulating; planning 1e7 / 5e4 = 200 s
    # replicated; no network inside one host; 10 s compiling: 522.5 s in all.
    eight = next(line for line in text.splitlines() if line.startswith("| 8 (1 host)"))
    assert [c.strip() for c in eight.split("|")[2:7]] == [
        fmt.seconds(312.5), fmt.seconds(200.0), fmt.seconds(0.0), fmt.seconds(10.0),
        f"**{fmt.seconds(522.5)}**"]
    assert "11.0 GB" in eight  # 1e7 x 1,100 bytes in every process
    sixty_four = next(line for line in text.splitlines() if line.startswith("| 64"))
    # 8 hosts: each receives 7/8 of 1e7 x 100 bytes at 12.5 GB/s = 0.07 s.
    assert fmt.seconds(0.07) in sixty_four
    (tmp_path / "h.json").unlink()
    assert "No single-GPU `robot-handovers` result" in scaling.render(tmp_path)


def test_figures_are_formatted_alike():
    assert [fmt.rate(x, "ex") for x in (1.82e6, 354e3, 999.0, 7.35e8, 2.5e9)] == [
        "1.82M ex/s", "354k ex/s", "999 ex/s", "735M ex/s", "2.5G ex/s"]
    assert [fmt.seconds(t) for t in (467.0, 0.213, 16.4e-6)] == ["467 s", "213 ms", "16.4 µs"]
    assert [fmt.ratio(x) for x in (5.14, 850.2, 0.383)] == ["5.14×", "850×", "0.383×"]
    for bad in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="not a speed ratio"):
            fmt.ratio(bad)
    assert fmt.percent(0.17, "copy") == "17% of copy" and fmt.percent(0.042, "x") == "4.2% of x"
    assert [fmt.count(n) for n in (10**6, 9999, 100, 3000)] == ["1e6", "9,999", "100", "3,000"]
    assert fmt.scaling("w", [("1", "a")], "N") == []  # one size: nothing changes
    assert fmt.markdown(["a"], [["x|y"]]) == ["| a |", "| --- |", "| x\\|y |"]


def test_the_table_scripts_import_no_jax():
    code = (f"import sys; sys.path.insert(0, {str(BENCHMARKS)!r}); "
            "import table, goals, scaling, rows; "
            "bad = [m for m in ('jax', 'numpy', 'jaxintent') if m in sys.modules]; "
            "sys.exit(f'imported {bad}' if bad else 0)")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)

