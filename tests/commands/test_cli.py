"""The jaxintent command: `fuse` on good and bad files; unbuilt subcommands say so."""

import json
import re

import jax.numpy as jnp
import numpy as np
import pytest

from jaxintent import cli, intervals, metrics
from jaxintent.commands import evaluate
from jaxintent.fusion import fuse, fuse_subsets


def run(capsys, *argv):
    code = cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


CSV = "modality,board,tomato,potato\nspeech,0.2,0.5,0.3\ngesture,0.1,0.8,0.1\n"


def test_fuse_csv_and_json_agree_with_the_library(tmp_path, capsys):
    csv_path = write(tmp_path, "d.csv", CSV)
    json_path = write(tmp_path, "d.json", json.dumps({
        "speech": {"board": 0.2, "tomato": 0.5, "potato": 0.3},
        "gesture": {"potato": 0.1, "board": 0.1, "tomato": 0.8}}))  # column order free
    results = []
    for path in (csv_path, json_path):
        code, out, _ = run(capsys, "fuse", path, "--json")
        assert code == 0
        results.append(json.loads(out))
    assert results[0]["fused"] == pytest.approx(results[1]["fused"], abs=1e-6)
    expected = np.exp(np.asarray(fuse(np.log(np.array([[0.2, 0.5, 0.3], [0.1, 0.8, 0.1]])))))
    assert list(results[0]["fused"].values()) == pytest.approx(expected.tolist(), abs=1e-5)
    assert results[0]["most_probable"] == "tomato"
    h = -(expected * np.log(expected)).sum()
    assert results[0]["entropy_nats"] == pytest.approx(h, rel=1e-4)


def test_fuse_human_readable_output_and_weights(tmp_path, capsys):
    path = write(tmp_path, "d.csv", CSV)
    code, out, _ = run(capsys, "fuse", path)
    assert code == 0 and "most probable:    tomato" in out and "entropy" in out
    code, out, _ = run(capsys, "fuse", path, "--weights", "gesture=0", "--json")
    # With gesture weighted out only speech remains.
    assert json.loads(out)["fused"] == pytest.approx({"board": 0.2, "tomato": 0.5,
                                                     "potato": 0.3}, abs=1e-5)


def test_fuse_json_prints_every_digit_so_the_floor_is_not_zero(tmp_path, capsys):
    code, out, _ = run(capsys, "fuse", write(tmp_path, "d.csv", "modality,a,b\nspeech,1,0\n"),
                       "--json")
    fused = json.loads(out)["fused"]
    assert fused == {"a": 0.99999994, "b": 1.0000002e-07}  # the float32 values, in full
    expected = np.exp(np.asarray(fuse(np.log(np.float32([[1.0, 1e-7]])))))
    assert np.float32(list(fused.values())).tolist() == expected.tolist()


@pytest.mark.parametrize("text, top", [
    ("modality,a,b\nspeech,1,0\ngaze,0,1\n", ["a", "b"]),   # total conflict: uniform
    ("modality,a,b,c\nspeech,0.4,0.4,0.2\n", ["a", "b"]),
    ("modality,a,b,c\nspeech,0.2,0.4,0.4\ngaze,0.4,0.3,0.3\n", ["b", "c"]),
    ("modality,a,b,c\nspeech,0.33,0.34,0.33\n", ["b"]),       # close is not a tie
])
def test_fuse_reports_a_tie_for_the_most_probable_intention(tmp_path, capsys, text, top):
    path = write(tmp_path, "d.csv", text)
    result = json.loads(run(capsys, "fuse", path, "--json")[1])
    assert result["top"] == top
    assert result["most_probable"] == (top[0] if len(top) == 1 else None)
    out = run(capsys, "fuse", path)[1]
    line = (f"most probable:    {top[0]}" if len(top) == 1 else
            f"no single most probable intention: tie between {', '.join(top)}")
    assert line in out.splitlines() and ("most probable:" in out) == (len(top) == 1)


def test_speech_predict_prints_like_fuse_and_as_json(tmp_path, capsys, monkeypatch):
    """The classifier is replaced (training one takes minutes): what is tested is what the
    command does with its distribution."""
    from jaxintent import data, speech

    wav = tmp_path / "s.wav"
    data.write_wav(wav, np.zeros(1600, np.int16))
    model = type("Model", (), {"name": "res8", "intentions": ("board", "tomato", "potato")})
    distributions = iter([np.log([0.2, 0.7, 0.1]), np.log([0.2, 0.7, 0.1]),
                          np.log([0.4, 0.2, 0.4])])
    monkeypatch.setattr(speech, "load", lambda path: model)
    monkeypatch.setattr(speech, "predict_log_proba", lambda m, audio: next(distributions))
    code, out, _ = run(capsys, "speech", "predict", str(wav), "--model", "m.msgpack")
    assert code == 0
    assert out.splitlines() == [
        f"{wav}: intentions by the res8 keyword spotter of m.msgpack",
        "  tomato    0.7000  ############################",
        "  board     0.2000  ########",
        "  potato    0.1000  ####",
        "most probable:    tomato",
        "entropy:          0.8018 nats (max 1.0986)",
        "score difference: 0.5000"]
    result = json.loads(run(capsys, "speech", "predict", str(wav), "--model", "m.msgpack",
                            "--json")[1])
    assert result == {"file": str(wav), "model": "m.msgpack",
                      "distribution": pytest.approx({"board": 0.2, "tomato": 0.7,
                                                     "potato": 0.1}, abs=1e-7),
                      "most_probable": "tomato", "top": ["tomato"],
                      "entropy_nats": pytest.approx(0.8018, abs=1e-4),
                      "score_difference": pytest.approx(0.5, abs=1e-6)}
    out = run(capsys, "speech", "predict", str(wav), "--model", "m.msgpack")[1]
    assert "no single most probable intention: tie between board, potato" in out


@pytest.mark.parametrize("name, text, extra, match", [
    ("d.csv", "modality,a,b\nspeech,0.2,0.5\n", [], "sum to 1.*row 'speech' sums to 0.7"),
    ("d.csv", "modality,a,b\nspeech,0.5,x\n", [], "expected a number; 'x' at row 'speech', "
     "column 'b'"),
    ("d.csv", "name,a,b\nspeech,0.5,0.5\n", [], "header must be"),
    ("d.csv", "modality,a,b\nspeech,0.5\n", [], "line 2 has 2 fields"),
    ("d.csv", "", [], "empty file"),
    ("d.json", '{"speech": {"a": 0.5, "b": 0.5}, "gaze": {"a": 1.0}}', [], "missing \\['b'\\]"),
    ("d.json", "[1, 2]", [], "expected an object"),
    ("d.json", "{", [], "not valid JSON"),
    ("d.txt", "x", [], "expected a .csv or .json"),
    ("d.csv", CSV, ["--weights", "speech=-1"], "≥ 0"),
    ("d.csv", CSV, ["--weights", "voice=1"], "MODALITY=WEIGHT"),
    ("d.csv", "modality,a,b\nspeech,0.5,0.5\nspeech,0.5,0.5\n", [], "repeat"),
])
def test_fuse_bad_files(tmp_path, capsys, name, text, extra, match):
    path = write(tmp_path, name, text)
    code, _, err = run(capsys, "fuse", path, *extra)
    assert code == 1
    assert err.startswith("jaxintent fuse: ")
    assert re.search(match, err), err


def test_missing_file(capsys, tmp_path):
    code, _, err = run(capsys, "fuse", str(tmp_path / "nope.csv"))
    assert code == 1 and "no such file" in err


def test_unbuilt_subcommand_says_so(capsys, monkeypatch):
    monkeypatch.setitem(cli.SUBCOMMANDS, "teleport", ("jaxintent.commands.teleport", "x"))
    code, _, err = run(capsys, "teleport", "--anything", "1")
    assert code == cli.NOT_AVAILABLE and "not available" in err


def test_evaluate_prints_every_subset_and_rejects_bad_input(tmp_path, capsys):
    from jaxintent.data.outputs import ClassifierOutputs, save_outputs

    lp = np.log(np.array([[[0.7, 0.3], [0.4, 0.6]], [[0.2, 0.8], [0.9, 0.1]],
                          [[0.6, 0.4], [0.5, 0.5]]]))
    path = save_outputs(ClassifierOutputs(lp, np.ones((3, 2), bool), np.array([0, 1, 0]),
                                          ("speech", "gaze"), ("board", "towel")),
                        tmp_path / "o.npz")
    code, out, _ = run(capsys, "evaluate", str(path), "--resamples", "0")
    assert code == 0
    table = {line.split()[0]: [float(x) for x in line.split()[1:]]
             for line in out.splitlines()[2:-1]}
    assert list(table) == ["speech", "gaze", "speech+gaze"]
    assert table["speech"][0] == pytest.approx(1.0)
    assert table["gaze"][0] == pytest.approx(1 / 3, abs=1e-4)
    code, _, err = run(capsys, "evaluate", str(tmp_path / "missing.npz"))
    assert code == 1 and "missing.npz: no such file" in err
    code, _, err = run(capsys, "evaluate", str(path), "--weights", "speech=-1")
    assert code == 1 and "--weights" in err
    code, _, err = run(capsys, "evaluate", str(path), "--processes", "0")
    assert code == 2 and "--processes must be ≥ 1" in err


# Your own classifiers' outputs as CSV (docs/own-classifiers.md): three episodes, two
# modalities, two intentions, the shapes of the test above, so that the compiled functions
# are shared. Episode e3 has no gaze.
OUTPUTS = ("episode,modality,label,board,towel\n"
           "e1,speech,board,0.7,0.3\ne1,gaze,board,0.4,0.6\n"
           "e2,speech,towel,0.2,0.8\ne2,gaze,towel,0.9,0.1\n"
           "e3,speech,board,0.6,0.4\n")
P = np.array([[[0.7, 0.3], [0.4, 0.6]], [[0.2, 0.8], [0.9, 0.1]], [[0.6, 0.4], [0.5, 0.5]]])
MASK = np.array([[True, True], [True, True], [True, False]])
LABELS = np.array([0, 1, 0])


def test_evaluate_a_csv_with_bootstrap_intervals_and_aurc(tmp_path, capsys):
    path = write(tmp_path, "mine.csv", OUTPUTS)
    code, out, err = run(capsys, "evaluate", path, "--json", "--seed", "3")
    assert code == 0, err
    result = json.loads(out)
    assert result["bootstrap"] == {"level": 0.95, "resamples": 2000, "seed": 3,
                                   "method": "percentile bootstrap, 2000 resamples, over "
                                   "the examples"}
    fused = np.asarray(fuse_subsets(jnp.log(P), MASK), np.float64)  # [S, N, K]
    assert [s["subset"] for s in result["subsets"]] == ["speech", "gaze", "speech+gaze"]
    for row, lp in zip(result["subsets"], fused, strict=True):
        assert row["aurc"] == pytest.approx(float(metrics.aurc(lp, LABELS)), abs=1e-6)
        p, top = np.exp(lp), np.sort(np.exp(lp), axis=-1)
        per_example = {"accuracy": (lp.argmax(-1) == LABELS).astype(float),
                       "nll": -lp[np.arange(3), LABELS], "entropy_mean": -(p * lp).sum(-1),
                       "score_difference_mean": top[:, -1] - top[:, -2]}
        for measure, values in per_example.items():
            expected = intervals.bootstrap(values, seed=3).to_json()
            got = row["intervals"][measure]
            assert got == pytest.approx(expected, abs=1e-6), measure
    lines = evaluate.table(result)  # as the command prints it without --json
    assert lines[1].split() == ["subset", "accuracy", "95", "%", "interval", "NLL", "95", "%",
                                "interval", "entropy", "score-d", "Brier", "ECE", "AURC"]
    speech = result["subsets"][0]["intervals"]
    assert lines[2].split()[:5] == [
        "speech", "1.0000", f"[{speech['accuracy']['low']:.3f},",
        f"{speech['accuracy']['high']:.3f}]", f"{result['subsets'][0]['nll']:.4f}"]
    assert lines[-2] == ("[brackets]: 95 % percentile-bootstrap interval over the 3 examples "
                         "(2000 resamples, seed 3; --json has the intervals of the mean "
                         "entropy and score difference too)")
    code, out, _ = run(capsys, "evaluate", path, "--json", "--resamples", "0")
    result = json.loads(out)
    assert result["bootstrap"] is None and "intervals" not in result["subsets"][0]
    assert run(capsys, "evaluate", path, "--resamples", "-1")[2] == (
        "jaxintent evaluate: --resamples must be ≥ 0, got -1\n")


def test_reliability_fit_context_and_fuse_with_quality(tmp_path, capsys):
    """A speech output that is right where its SNR is high and random where it is low:
    the fitted context file weights it by the SNR passed on the command line."""
    from jaxintent import reliability
    from jaxintent.data.outputs import ClassifierOutputs, save_outputs

    rng = np.random.default_rng(0)
    n, k = 400, 3
    labels = rng.integers(k, size=n)
    snr = rng.uniform(-5, 25, n)
    said = np.where(snr > 10, labels, rng.integers(k, size=n))
    lp = np.full((n, 2, k), np.log(0.1))
    lp[np.arange(n), 0, said] = np.log(0.8)
    lp[:, 1] = np.log(1 / 3)
    lp[np.arange(n), 1, labels] = np.log(0.4)
    lp[:, 1] -= np.log(np.exp(lp[:, 1]).sum(-1, keepdims=True))
    quality = np.zeros((n, 2, 1), np.float32)
    quality[:, 0, 0] = snr
    path = save_outputs(ClassifierOutputs(lp.astype(np.float32), np.ones((n, 2), bool), labels,
                                          ("speech", "gaze"), ("board", "tomato", "towel"),
                                          quality, (("snr_db",), ())), tmp_path / "cal.npz")
    params = tmp_path / "ctx.json"
    code, out, err = run(capsys, "reliability", "fit", str(path), "--method", "context",
                         "--out", str(params))
    assert code == 0, err
    assert "--quality" in out and "snr_db" in out
    table = write(tmp_path, "d.csv", "modality,board,tomato,towel\nspeech,0.8,0.1,0.1\n"
                                     "gaze,0.2,0.4,0.4\n")
    weights = {}
    for value in (-5, 25):
        code, out, err = run(capsys, "fuse", table, "--params", str(params), "--quality",
                             f"speech.snr_db={value}", "--json")
        assert code == 0, err
        result = json.loads(out)
        weights[value] = result["fusion"]["weights"]["speech"]
    assert weights[25] > 1 > weights[-5]
    loaded = reliability.load(params)
    assert loaded.name == "context" and loaded.names.quality == (("snr_db",), ())
    code, _, err = run(capsys, "fuse", table, "--params", str(params))
    assert code == 1 and "--quality" in err and "speech.snr_db" in err
    code, _, err = run(capsys, "fuse", table, "--params", str(params), "--quality",
                       "speech.volume=3")
    assert code == 1 and "MODALITY.SIGNAL=VALUE" in err
    no_quality = save_outputs(ClassifierOutputs(lp.astype(np.float32), np.ones((n, 2), bool),
                                                labels, ("speech", "gaze"),
                                                ("board", "tomato", "towel")),
                              tmp_path / "plain.npz")
    code, _, err = run(capsys, "reliability", "fit", str(no_quality), "--method", "context")
    assert code == 1 and "no quality signals" in err
