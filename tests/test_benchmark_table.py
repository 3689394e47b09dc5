"""benchmarks/table.py: the README's performance table from the committed benchmark JSON."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import load_benchmark

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"


table = load_benchmark("table")


def _benchmarks(results):
    names = set()
    for path in results.glob("*.json"):
        record = json.loads(path.read_text())
        if isinstance(record, dict) and "benchmark" in record:
            names.add(record["benchmark"])
    return names


def _readme(tmp_path):
    path = tmp_path / "README.md"
    path.write_text(f"# project\n\nintro\n\n{table.START}\nold table\n{table.END}\n\nmore\n")
    return path


def test_every_committed_benchmark_has_a_row():
    rows = table.headline_rows(RESULTS)
    names = _benchmarks(RESULTS)
    assert names, "no benchmark JSON committed"
    assert names <= {r[1] for r in rows}
    text = table.render(RESULTS)
    assert "python benchmarks/table.py --write-readme" in text
    assert "benchmarks/results/" in text
    header = next(line for line in text.splitlines() if line.startswith("| Device"))
    assert header == "| Device | Benchmark | Figure | jaxintent | Peer | Ratio | Floor |"
    assert all(len(r) == 7 for r in rows)


def test_the_readme_table_matches_the_committed_json():
    assert table.main(["--check"]) == 0, "run: python benchmarks/table.py --write-readme"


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


def test_missing_markers_are_an_error(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text("# project\n")
    for action in ("--write-readme", "--check"):
        assert table.main(["--readme", str(readme), "--results", str(RESULTS), action]) == 2
        assert table.START in capsys.readouterr().err
    assert readme.read_text() == "# project\n"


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


def test_newest_per_benchmark_and_device(tmp_path):
    robot = sorted(RESULTS.glob("robot-*.json"))
    if not robot:
        pytest.skip("no robot JSON committed")
    record = json.loads(robot[0].read_text())
    older = {**record, "created": "20000101T000000Z", "mjx_over_rollout": 99.0}
    (tmp_path / "robot-a.json").write_text(json.dumps(older))
    (tmp_path / "robot-b.json").write_text(json.dumps({**record, "created": "20300101T000000Z",
                                                       "mjx_over_rollout": 2.5}))
    gpu = {**record, "created": "19990101T000000Z", "mjx_over_rollout": 7.0,
           "machine": {"jax_backend": "gpu", "gpus": ["NVIDIA H100 80GB HBM3, 81559 MiB, 550"]}}
    (tmp_path / "robot-c.json").write_text(json.dumps(gpu))
    rows = table.headline_rows(tmp_path)
    assert [(r[0], r[5]) for r in rows] == [(table.device_name(record["machine"]), "2.5×"),
                                            ("NVIDIA H100 80GB HBM3", "7×")]


def _copy_results(tmp_path, prefix):
    """The committed JSON in ``tmp_path``, and the newest record of ``prefix`` read back."""
    for path in RESULTS.glob("*.json"):
        shutil.copy(path, tmp_path)
    paths = sorted(tmp_path.glob(f"{prefix}*.json"))
    if not paths:
        pytest.skip(f"no {prefix} JSON committed")
    return paths[-1], json.loads(paths[-1].read_text())


def test_a_renamed_field_is_an_error_naming_the_file_and_the_key(tmp_path, capsys):
    path, record = _copy_results(tmp_path, "speech-cpu")
    row = record["inference"][0]
    # The field the table reads: the best PyTorch form where the row holds one.
    key = "torch_s" if row.get("torch_best") is None else "torch_best_s"
    row["torch_seconds"] = row.pop(key)
    path.write_text(json.dumps(record))
    for render in (table.headline_rows, table.render):
        with pytest.raises(table.BadResult, match=rf"^{re.escape(path.name)} .*'{key}'"):
            render(tmp_path)
    readme = _readme(tmp_path)
    table.write_readme(readme, RESULTS)
    args = ["--readme", str(readme), "--results", str(tmp_path)]
    assert table.main([*args, "--check"]) == 2
    err = capsys.readouterr().err
    assert path.name in err and f"'{key}'" in err
    assert table.main([*args, "--write-readme"]) == 2
    assert table.render(RESULTS) in readme.read_text()  # left as it was


def test_a_field_of_the_wrong_shape_is_an_error_naming_the_file(tmp_path):
    path, record = _copy_results(tmp_path, "gesture-")
    record["fit_s"]["jaxintent"] = "fast"
    path.write_text(json.dumps(record))
    with pytest.raises(table.BadResult, match=rf"^{re.escape(path.name)} .*wrong shape"):
        table.headline_rows(tmp_path)


def test_nothing_to_compare_is_no_row_and_no_error(tmp_path):
    path, record = _copy_results(tmp_path, "svm-")
    full = table.headline_rows(tmp_path)
    # scikit-learn skipped at every size (--sklearn-budget): no row to compare with.
    for row in record["rows"]:
        for field in ("sklearn_fit_s", "sklearn_predict_s", "sklearn_accuracy", "mean_abs_dp",
                      "fit_speedup", "predict_speedup"):
            row.pop(field)
        row["sklearn"] = "skipped: fit estimated at 900 s > --sklearn-budget"
    path.write_text(json.dumps(record))
    (tmp_path / "broken.json").write_text("{not json")
    (tmp_path / "run-x.json").write_text(json.dumps({"runs": []}))
    rows = table.headline_rows(tmp_path)
    assert rows == [r for r in full if r[1] != "svm"]
    assert "svm: fit time" in table.render(tmp_path)  # the JAX times still scale


def test_fusion_rows_and_scaling(tmp_path):
    rows = [{"n": n, "implementation": impl, "jax_examples_per_s": 3e6 * k,
             "numpy_examples_per_s": 1e6, "ratio_vs_numpy": 3.0 * k,
             "fraction_of_copy_bandwidth": 0.42}
            for k, n in enumerate((10**4, 10**5, 10**6), 1) for impl in ("default", "sums")]
    (tmp_path / "fusion.json").write_text(json.dumps({
        "benchmark": "fusion", "created": "20261212T000000Z", "M": 4, "K": 9, "subsets": 15,
        "machine": {"cpu_count": 2, "cpu_model": "Intel(R) Xeon(R) Processor",
                    "jax_backend": "cpu", "gpus": []}, "rows": rows}))
    (row,) = table.headline_rows(tmp_path)
    assert row == ["CPU 2 cores (Intel Xeon)", "fusion", "fuse 15 subsets (M=4, K=9), N=1e6",
                   "9M ex/s", "numpy: 1M ex/s", "9×", "42% of copy bandwidth"]
    (scaling,) = table.scaling_rows(tmp_path)
    assert scaling[2] == "N=1e4: 3M ex/s (3×), 1e5: 6M ex/s (6×), 1e6: 9M ex/s (9×)"


def test_the_readme_scaling_estimate_matches_the_committed_json():
    assert load_benchmark("scaling").main(["--check"]) == 0, \
        "run: python benchmarks/scaling.py --write-readme"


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
        (tmp_path / f"{name}.json").write_text(json.dumps(record))
    text = scaling.render(tmp_path)
    # 8 GPUs: 1e7 x 2500 / (8 x 1e7) = 312.5 s simulating; planning 1e7 / 5e4 = 200 s
    # replicated; no network inside one host; 10 s compiling: 522.5 s in all.
    eight = next(line for line in text.splitlines() if line.startswith("| 8 (1 host)"))
    assert [c.strip() for c in eight.split("|")[2:7]] == [
        scaling.table._seconds(312.5), scaling.table._seconds(200.0),
        scaling.table._seconds(0.0), scaling.table._seconds(10.0),
        f"**{scaling.table._seconds(522.5)}**"]
    assert "11.0 GB" in eight  # 1e7 x 1,100 bytes in every process
    sixty_four = next(line for line in text.splitlines() if line.startswith("| 64"))
    # 8 hosts: each receives 7/8 of 1e7 x 100 bytes at 12.5 GB/s = 0.07 s.
    assert scaling.table._seconds(0.07) in sixty_four
    (tmp_path / "h.json").unlink()
    assert "No single-GPU `robot-handovers` result" in scaling.render(tmp_path)


def test_fusion_profile_names_the_kernels_of_evaluate_subsets(tmp_path):
    # A subprocess: the trace flag is read when JAX's backend starts.
    script = Path(__file__).resolve().parent.parent / "benchmarks" / "fusion.py"
    subprocess.run([sys.executable, str(script), "--profile", "--max-n", "3000", "--out",
                    str(tmp_path)], check=True, capture_output=True, timeout=300)
    (path,) = tmp_path.glob("fusion-profile-*.json")
    record = json.loads(path.read_text())
    assert record["benchmark"] == "fusion-profile" and record["n"] == 3000
    kernels = record["kernels"]
    assert sum(k["share"] for k in kernels) == pytest.approx(1.0)
    assert all(k["calls"] >= 1 and k["ms"] >= 0 for k in kernels)
    assert "exp" in {k["operation"] for k in kernels}


def test_distributed_rows_name_what_was_skipped():
    def row(p, d, seconds):
        return {"processes": p, "devices_per_process": d,
                "handovers": {"batch": 1024, "env_steps_per_s": 1e6 / seconds,
                              "speedup": 2.0 / seconds},
                "subsets": {"examples": 10**7, "examples_per_s": 1e8 / seconds,
                            "speedup": 2.0 / seconds}}

    rows = [row(1, 1, 2.0), {"processes": 2, "devices_per_process": 1,
                             "skipped": "needs 2 GPUs, this machine has 1"}]
    lone = table.HEADLINES["distributed"]({"rows": rows})
    assert [r.figure.endswith("1 process × 1 device") for r in lone] == [True, True]
    assert all("needs 2 GPUs, this machine has 1" in r.peer for r in lone)
    assert all(r.ratio == "" for r in lone)
    # With a configuration beside it, the 1 x 1 row is the peer, not a row of its own.
    full = table.HEADLINES["distributed"]({"rows": [row(1, 1, 2.0), row(2, 1, 1.0)] + rows[1:]})
    assert len(full) == 2 and all("2 processes × 1 device" in r.figure for r in full)
    assert all(r.peer == "1 process × 1 device" for r in full)
