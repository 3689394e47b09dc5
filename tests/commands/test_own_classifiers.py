"""Your own classifiers' outputs in a CSV file, one row per episode and modality:
`jaxintent evaluate` (with bootstrap intervals and AURC: tests/commands/test_cli.py, beside
the other evaluate test, whose compiled functions it shares), `reliability fit` and
`fuse --episode` read it."""

import inspect
import json

import numpy as np
import pytest

from jaxintent import intervals
from jaxintent.commands import evaluate
from tests.commands.test_cli import OUTPUTS, run, write


def test_the_defaults_are_the_main_jobs():
    """The main job's intervals are intervals.bootstrap's with its defaults."""
    defaults = inspect.signature(intervals.bootstrap).parameters
    assert (evaluate.RESAMPLES, evaluate.SEED) == (defaults["resamples"].default,
                                                   defaults["seed"].default)


@pytest.mark.parametrize("n", [1, 7, 300])
def test_bootstrap_rows_is_the_projects_bootstrap_of_each_row(n):
    rng = np.random.default_rng(n)
    values = np.stack([rng.random(n), (rng.random(n) < 0.6).astype(float), rng.normal(size=n)])
    for row, got in zip(values, intervals.bootstrap_rows(values, seed=5, resamples=300),
                        strict=True):
        expected = intervals.bootstrap(row, seed=5, resamples=300)
        assert got[3:] == expected[3:]  # level, n, method
        np.testing.assert_allclose(got[:3], expected[:3], rtol=1e-12, atol=1e-15)


def test_evaluate_and_fit_name_the_line_and_column_of_a_bad_csv(tmp_path, capsys):
    path = write(tmp_path, "mine.csv", OUTPUTS.replace("e2,gaze,towel,0.9,0.1",
                                                       "e2,gaze,towel,0.9,O.1"))
    for command in (("evaluate",), ("reliability", "fit")):
        code, _, err = run(capsys, *command, path)
        assert code == 1
        assert err == (f"jaxintent {' '.join(command)}: {path}: expected a number; 'O.1' at "
                       "line 5, column 'towel'\n")


def test_fuse_one_episode_of_an_outputs_csv(tmp_path, capsys):
    path = write(tmp_path, "mine.csv", OUTPUTS)
    code, out, _ = run(capsys, "fuse", path, "--episode", "e3", "--json")
    assert code == 0
    result = json.loads(out)
    assert result["modalities"] == ["speech"]  # e3 has no gaze row
    assert result["fused"] == pytest.approx({"board": 0.6, "towel": 0.4}, abs=1e-6)
    table = write(tmp_path, "table.csv", "modality,board,towel\nspeech,0.7,0.3\n"
                                         "gaze,0.4,0.6\n")
    assert json.loads(run(capsys, "fuse", path, "--episode", "e1", "--json")[1])["fused"] \
        == json.loads(run(capsys, "fuse", table, "--json")[1])["fused"]
    for extra, message in [
        ((), f"{path}: holds 3 episodes ('e1', 'e2', 'e3'); name the one to fuse (jaxintent "
         "fuse --episode)"),
        (("--episode", "e9"), f"{path}: no episode 'e9' in the file's 3 episodes"),
        (("--episode", "e1", "--log"), f"{path}: a CSV of classifier outputs holds "
         "probabilities, not log-probabilities"),
    ]:
        code, _, err = run(capsys, "fuse", path, *extra)
        assert code == 1 and err == f"jaxintent fuse: {message}\n"
    code, _, err = run(capsys, "fuse", table, "--episode", "e1")
    assert err == (f"jaxintent fuse: {table}: an episode is named ('e1'), but the file is one "
                   "table, not a CSV of classifier outputs with an 'episode' column\n")
