"""benchmarks/goals.py: the performance goals of benchmarks/README.md, judged from the
committed JSON."""

import json

from tests.helpers import load_benchmark

goals = load_benchmark("goals")
GPU = {"jax_backend": "gpu", "gpus": ["NVIDIA H100 80GB HBM3, 81559 MiB, 580"],
       "cpu_count": 16}
CPU = {"jax_backend": "cpu", "gpus": [], "cpu_count": 2,
       "cpu_model": "Intel(R) Xeon(R) Processor"}


def test_the_benchmarks_readme_goals_match_the_committed_json():
    assert goals.main(["--check"]) == 0, "run: python benchmarks/goals.py --write-readme"


def test_a_field_a_goal_reads_missing_is_an_error_naming_the_file(tmp_path, capsys):
    _write(tmp_path, "robot-gpu", {"benchmark": "robot", "created": "1", "machine": GPU,
                                   "best_env_steps_per_s": {"rollout": 1e6}})
    readme = tmp_path / "README.md"
    readme.write_text(f"{goals.START}\n{goals.END}\n")
    assert goals.main(["--readme", str(readme), "--results", str(tmp_path), "--check"]) == 2
    err = capsys.readouterr().err
    assert "robot-gpu.json (robot result): no field 'mjx'" in err


def test_verdicts_state_how_far_a_goal_is_missed():
    at_least = goals.Goal("x", "b", True, 10.0, str, lambda r: [])
    at_most = at_least._replace(target=60.0, at_most=True)
    assert goals.verdict(at_least, 10.0) == "met"
    assert goals.verdict(at_least, 2.5) == "missed (4× short)"
    assert goals.verdict(at_most, 60.0) == "met"
    assert goals.verdict(at_most, 90.0) == "missed (1.5× short)"


def _write(folder, name, record):
    (folder / f"{name}.json").write_text(json.dumps(record))


def test_goals_read_the_newest_record_of_the_device_they_name(tmp_path):
    speech = {"benchmark": "speech", "machine": GPU, "inference": [
        {"model": "res8-narrow", "batch": b, "ratio_vs_best_torch": r}
        for b, r in ((1, 2.0), (16, 0.1), (256, 0.5))]}
    _write(tmp_path, "old", {**speech, "created": "1", "inference": []})
    _write(tmp_path, "new", {**speech, "created": "2"})
    # A CPU record of the same benchmark is not what a GPU goal reads.
    _write(tmp_path, "cpu", {**speech, "created": "3", "machine": CPU, "inference": [
        {"model": "res8-narrow", "batch": 1, "ratio_vs_best_torch": 9.0}], "training": [
        {"model": "res8-narrow", "batch": 64, "ratio_vs_best_torch": 0.8}]})
    _write(tmp_path, "workflow", {"benchmark": "workflow", "created": "1", "machine": CPU,
                                  "runs": [{"name": "first", "command": "jaxintent reproduce",
                                            "wall_s": 200.0, "exit_code": 0},
                                           {"name": "stress", "command": "jaxintent stress",
                                            "wall_s": 80.0, "exit_code": 0}]})
    _write(tmp_path, "handovers", {"benchmark": "robot-handovers", "created": "1",
                                   "machine": GPU, "episodes": 100000, "simulate_s": 120.0})
    _write(tmp_path, "fusion", {"benchmark": "fusion", "created": "1", "machine": CPU,
                                "evaluate_rows": [{"n": 10**5, "ratio_vs_numpy": 4.0}]})
    rows = {(r[0], r[2]): r for r in goals.rows(tmp_path)}
    kws = "keyword-spotting inference over PyTorch's best (eager or `torch.compile`)"
    assert rows[kws, "`res8-narrow`, batch 1"][3:] == ["2×", "≥ 1×", "met"]
    assert rows[kws, "`res8-narrow`, batch 256"][3:] == ["0.5×", "≥ 1×", "missed (2× short)"]
    assert (kws, "`res8-narrow`, batch 16") not in rows       # not a goal's batch
    assert rows[kws, "`res8-narrow`, batch 1"][1] == "NVIDIA H100 80GB HBM3"
    handovers = rows["10^5 handovers simulated (compilation apart)", "100,000 episodes"]
    assert handovers[3:] == ["120 s", "≤ 60 s", "missed (2× short)"]
    # The CPU fusion record has no N = 10^6 row; nothing measured the GPU ones at all.
    cpu = rows["`evaluate_subsets` over its numpy peer, on a CPU", ""]
    assert cpu[1:4] == ["CPU", "", "not measured yet"]
    assert rows["MJX env-steps/s on one GPU", ""][5] == "no `robot` result measures it"
    training = rows["keyword-spotter training step over PyTorch's best, on a CPU",
                    "`res8-narrow`, batch 64"]
    assert training[3:] == ["0.8×", "≥ 1×", "missed (1.25× short)"]
    first = rows["`jaxintent reproduce`, first run, on a CPU", "`jaxintent reproduce`"]
    assert first[3:] == ["200 s", "≤ 180 s", "missed (1.11× short)"]
    after = "`jaxintent stress` (1,000 episodes, MuJoCo C) after a `reproduce`, on a CPU"
    assert rows[after, "`jaxintent stress`"][3:] == ["80 s", "≤ 90 s", "met"]
    assert rows["`jaxintent reproduce` reusing the world and classifiers, on a CPU", ""][
        3] == "not measured yet"


def test_the_gpu_evaluate_goal_shows_the_default_chunk_and_the_sweeps_best(tmp_path):
    def large(chunk, share):
        return {"n": 10**8, "chunk": chunk, "fraction_of_copy_bandwidth": share}

    _write(tmp_path, "fusion", {
        "benchmark": "fusion", "created": "1", "machine": GPU,
        "evaluate_large": large(65536, 0.02),
        "evaluate_chunk_sweep": [large(65536, 0.021), large(1048576, 0.6),
                                 {"n": 10**8, "chunk": 4194304, "error": "OOM"}]})
    what = "`evaluate_subsets`, share of the GPU's copy bandwidth"
    rows = {r[2]: r for r in goals.rows(tmp_path) if r[0] == what}
    assert rows["N=1e8, chunk 65,536 (the default)"][3:] == [
        "2.0% of copy bandwidth", "≥ 50% of copy bandwidth", "missed (25× short)"]
    assert rows["N=1e8, chunk 1,048,576 (the sweep's best)"][5] == "met"
    assert len(rows) == 2
    # Where the sweep finds nothing better than the default, the default stands alone.
    _write(tmp_path, "fusion", {"benchmark": "fusion", "created": "1", "machine": GPU,
                                "evaluate_large": large(65536, 0.02),
                                "evaluate_chunk_sweep": [large(16384, 0.01)]})
    assert [r[2] for r in goals.rows(tmp_path) if r[0] == what] == [
        "N=1e8, chunk 65,536 (the default)"]
    # Nor where its best is the default's chunk; a sweep alone is its best.
    _write(tmp_path, "fusion", {"benchmark": "fusion", "created": "1", "machine": GPU,
                                "evaluate_large": large(65536, 0.02),
                                "evaluate_chunk_sweep": [large(65536, 0.03)]})
    assert [r[2] for r in goals.rows(tmp_path) if r[0] == what] == [
        "N=1e8, chunk 65,536 (the default)"]
    _write(tmp_path, "fusion", {"benchmark": "fusion", "created": "1", "machine": GPU,
                                "evaluate_chunk_sweep": [large(16384, 0.01)]})
    assert [r[2] for r in goals.rows(tmp_path) if r[0] == what] == [
        "N=1e8, chunk 16,384 (the sweep's best)"]
