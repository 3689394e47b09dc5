"""Multi-process runs on this machine: 2 local CPU processes with 2 virtual devices each
(``jaxintent.distributed``), against the single-process results.

Marked ``multiprocess``: each test starts processes of its own (a few seconds each).
"""

import io
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from jaxintent import distributed, evaluate_subsets
from jaxintent.distributed import _launch as _launch_module
from tests.helpers import assert_close

pytestmark = pytest.mark.multiprocess
ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 10


def _launch(*args, processes=2, cpu_devices=2, timeout_s=TIMEOUT_S):
    """Runs ``python -m tests._multiprocess ARGS`` as a run of ``processes`` processes;
    returns (exit status, stdout, stderr, seconds)."""
    out, err = io.StringIO(), io.StringIO()
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=str(ROOT))
    start = time.monotonic()
    code = distributed.launch([sys.executable, "-m", "tests._multiprocess", *map(str, args)],
                              processes, cpu_devices=cpu_devices, timeout_s=timeout_s,
                              environ=env, stdout=out, stderr=err)
    return code, out.getvalue(), err.getvalue(), time.monotonic() - start


def test_subset_metrics_across_processes_equal_one_process(tmp_path):
    rng = np.random.default_rng(0)
    n, m, k = 1001, 4, 9  # 4 devices: 3 rows of padding; chunk 64: an uneven last chunk
    x = rng.normal(size=(n, m, k)).astype(np.float32) * 2
    log_probs = x - np.log(np.exp(x).sum(-1, keepdims=True))
    labels = rng.integers(k, size=n).astype(np.int32)
    mask = rng.random((n, m)) < 0.7
    weights = rng.uniform(0.2, 1.5, size=(2**m - 1, m)).astype(np.float32)
    source, target = tmp_path / "in.npz", tmp_path / "out.npz"
    np.savez(source, log_probs=log_probs, labels=labels, mask=mask, weights=weights,
             chunk=64)
    code, _, err, _ = _launch("subsets", source, target)
    assert code == 0, err
    out = np.load(target)
    assert int(out["devices"]) == 4 and int(out["processes"]) == 2
    expected = evaluate_subsets(log_probs, labels, mask, weights, chunk=64)
    for field, value in expected._asdict().items():
        if value.dtype.kind in "biu":
            np.testing.assert_array_equal(out[field], value, err_msg=field)
        else:
            assert_close(out[field], value, rtol=1e-5, atol=1e-6, err_msg=field)


def test_a_failed_process_stops_the_run_with_its_rank():
    code, _, err, seconds = _launch("die")
    assert code == 3, err
    assert "process 1 of 2 failed (exit status 3); the others were stopped" in err
    assert seconds < 60


def test_a_process_arriving_late_at_a_collective_is_waited_for():
    code, out, err, _ = _launch("late", 35)
    assert code == 0, err
    assert out.split() == ["4"]  # [0, 1] + [1, 2], printed by rank 0 only


def _fed_to_process_0(stream: bytes, cut: int):
    """What process 0's standard output ``stream``, arriving in ``cut``-byte chunks, leaves
    on the launcher's stdout and stderr."""
    out, err = io.StringIO(), io.StringIO()
    sink = _launch_module._Stream(0, True, out, err)
    for i in range(0, len(stream), cut):
        sink.write(stream[i:i + cut])
    sink.write(b"")
    return out, err


@pytest.mark.parametrize("cut", [1, 3, 9, 200])
def test_a_gloo_message_inside_a_line_of_process_0_goes_to_stderr(cut):
    # Seen in a run: print() wrote "4", gloo its line, then print() the newline.
    stream = ("4" + _launch_module._GLOO + "Rank 0 is connected to 1 peer ranks.\n\n"
              + "done\n" + _launch_module._GLOO + "unfinished").encode()
    out, err = _fed_to_process_0(stream, cut)
    assert out.getvalue() == "4\ndone\n"
    assert err.getvalue() == ("[rank 0] [Gloo] Rank 0 is connected to 1 peer ranks.\n"
                              "[rank 0] [Gloo] unfinished\n")


@pytest.mark.parametrize("cut", [1, 3, 9, 200])
def test_a_line_of_process_0_inside_a_gloo_message_leaves_none_of_it_in_stdout(cut):
    # gloo's message in two writes, print()'s newline between them.
    stream = ("4" + _launch_module._GLOO + "Rank 0 is connected to 1 peer ranks. " + "\n"
              + "Expected number of connected peer ranks is : 1\n" + "done\n"
              + "Expected number of connected peer ranks is : 1").encode()
    out, err = _fed_to_process_0(stream, cut)
    assert out.getvalue() == "4\ndone\n"
    assert err.getvalue() == (
        "[rank 0] [Gloo] Rank 0 is connected to 1 peer ranks. \n"
        "[rank 0] Expected number of connected peer ranks is : 1\n"
        "[rank 0] Expected number of connected peer ranks is : 1\n")


def _by_hand(rank, count, port, mode="die", timeout_s=5):
    """One process started with the variables a cluster manager would set."""
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=str(ROOT),
               JAXINTENT_COORDINATOR=f"localhost:{port}", JAXINTENT_NUM_PROCESSES=str(count),
               JAXINTENT_PROCESS_ID=str(rank), JAXINTENT_DISTRIBUTED_TIMEOUT=str(timeout_s))
    return subprocess.Popen([sys.executable, "-m", "tests._multiprocess", mode], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_a_process_waiting_for_one_that_never_starts_fails_at_the_timeout():
    start = time.monotonic()
    port = distributed.free_port()
    coordinator, other = _by_hand(0, 2, port), _by_hand(1, 2, distributed.free_port())
    _, err = coordinator.communicate(timeout=120)
    assert coordinator.returncode != 0  # ended by JAX after the timeout
    assert "process 0 of 2 joining the run" in err and "DEADLINE_EXCEEDED" in err
    _, err = other.communicate(timeout=120)  # its coordinator's port: nobody listens
    assert other.returncode != 0
    assert "process 1 of 2 could not reach the coordinator" in err and "within 5 s" in err
    assert time.monotonic() - start < 60


def test_without_the_launcher_a_dead_process_ends_the_others_instead_of_hanging():
    port = distributed.free_port()
    start = time.monotonic()
    children = [_by_hand(rank, 2, port) for rank in range(2)]
    for child in children:
        child.communicate(timeout=120)
    assert children[1].returncode == 3
    assert children[0].returncode != 0  # ended by JAX's coordination service
    assert time.monotonic() - start < 90


def test_environment_errors_name_the_variable():
    with pytest.raises(ValueError, match="JAXINTENT_NUM_PROCESSES='two'"):
        distributed.initialize_from_env({"JAXINTENT_NUM_PROCESSES": "two"})
    with pytest.raises(ValueError, match="needs JAXINTENT_COORDINATOR"):
        distributed.initialize_from_env({"JAXINTENT_NUM_PROCESSES": "2",
                                         "JAXINTENT_PROCESS_ID": "0"})
    with pytest.raises(ValueError, match="JAXINTENT_PROCESS_ID=2: expected 0 … 1"):
        distributed.initialize_from_env({"JAXINTENT_NUM_PROCESSES": "2",
                                         "JAXINTENT_PROCESS_ID": "2",
                                         "JAXINTENT_COORDINATOR": "localhost:1"})
    with pytest.raises(ValueError, match="JAXINTENT_LOCAL_DEVICE_IDS='0;1'"):
        distributed.initialize_from_env({"JAXINTENT_LOCAL_DEVICE_IDS": "0;1"})
    assert distributed.initialize_from_env({}) is None
    assert distributed.initialize_from_env({"JAXINTENT_NUM_PROCESSES": "1"}) is None
    with pytest.raises(ValueError, match="processes: expected ≥ 1"):
        distributed.launch(["true"], 0)


def test_rows_of_a_single_process_run_cover_the_padded_rows():
    assert distributed.rows_of_process(10, 4) == slice(0, 12)
    assert distributed.rows_of_process(8) == slice(0, 8)


def test_the_evaluate_command_prints_the_same_metrics_from_two_processes(tmp_path):
    from jaxintent.data.outputs import ClassifierOutputs, save_outputs

    rng = np.random.default_rng(1)
    n, m, k = 203, 3, 4
    x = rng.normal(size=(n, m, k)) * 2
    outputs = ClassifierOutputs(x - np.log(np.exp(x).sum(-1, keepdims=True)),
                                rng.random((n, m)) < 0.8, rng.integers(k, size=n),
                                ("speech", "gesture", "gaze"), ("a", "b", "c", "d"))
    path = save_outputs(outputs, tmp_path / "outputs.npz")
    env = dict(os.environ, JAX_PLATFORMS="cpu")

    def run(*extra):
        done = subprocess.run([sys.executable, "-m", "jaxintent.cli", "evaluate", str(path),
                               "--json", "--weights", "gaze=0.5", *extra], env=env,
                              capture_output=True, text=True, timeout=120, check=True)
        return json.loads(done.stdout)

    one, two = run(), run("--processes", "2", "--devices-per-process", "2")
    assert (one["processes"], two["processes"], two["devices"]) == (1, 2, 4)
    assert [r["subset"] for r in two["subsets"]] == [r["subset"] for r in one["subsets"]]
    expected = evaluate_subsets(np.float32(outputs.log_probs), outputs.labels, outputs.mask,
                                np.float32([1, 1, 0.5]))
    for s, (a, b) in enumerate(zip(one["subsets"], two["subsets"], strict=True)):
        assert a["accuracy"] == pytest.approx(float(expected.accuracy[s]), abs=1e-6)
        for metric in ("accuracy", "nll", "entropy_mean", "brier", "ece"):
            assert b[metric] == pytest.approx(a[metric], rel=1e-5, abs=1e-6), metric
