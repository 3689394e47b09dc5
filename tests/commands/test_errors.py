"""Error messages a user reads from the command line: each names the file, the row and
column (or the flag), and the first offending value at its own position; the rules of the
output folders; what each command says it applied."""

import json
import types

import numpy as np
import pytest

from jaxintent import cli, data, reliability
from jaxintent.apps import paper
from jaxintent.commands import reproduce as reproduce_command
from jaxintent.commands.world import check_out
from jaxintent.data.outputs import OutputNames
from tests.commands.test_cli import run


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


CSV = "modality,board,tomato,potato\nspeech,0.2,0.5,0.3\ngesture,0.1,0.8,0.1\n"


# --- the value quoted is the one at the position named --------------------------------

@pytest.mark.parametrize("text, extra, message", [
    # Probabilities read as log-probabilities: 0.2 is the first entry > 0.
    (CSV, ["--log"], "log-probabilities must be ≤ 0; 0.2 at row 'speech', column 'board'"),
    ("modality,a,b,c\nspeech,-1,-0.5,-2\ngaze,-1,0.6,-3\n", ["--log"],
     "log-probabilities must be ≤ 0; 0.6 at row 'gaze', column 'b'"),
    ("modality,a,b,c\nspeech,0.5,0.5,0\ngaze,0.5,-0.1,0.6\n", [],
     "probabilities must be ≥ 0; -0.1 at row 'gaze', column 'b'"),
    ("modality,a,b\nspeech,0.5,0.5\ngaze,0,1.5\n", [],
     "probabilities must be ≤ 1; 1.5 at row 'gaze', column 'b'"),
    ("modality,a,b\nspeech,0.5,0.5\ngaze,nan,1\n", [], "contains NaN at row 'gaze', column 'a'"),
    ("modality,a,b\nspeech,0.5,0.5\ngaze,0,inf\n", [],
     "probabilities contain inf at row 'gaze', column 'b'"),
    ("modality,a,b\nspeech,0.5,0.5\ngaze,0.2,0.3\n", [],
     "probabilities must sum to 1 (±0.001); row 'gaze' sums to 0.5"),
    # Just outside the tolerance, the sum is printed with the digits that show it: 0.999
    # or 1.001 beside ±0.001 would read as inside.
    ("modality,a,b,c\nspeech,0.2,0.5,0.299\n", [],
     "probabilities must sum to 1 (±0.001); row 'speech' sums to 0.9989999999999999"),
    ("modality,a,b\nspeech,0.4995,0.49949999\n", [],
     "probabilities must sum to 1 (±0.001); row 'speech' sums to 0.99899999"),
    ("modality,a,b\nspeech,0.50100001,0.5\n", [],
     "probabilities must sum to 1 (±0.001); row 'speech' sums to 1.00100001"),
    ("modality,a,b\nspeech,1.00101,0\n", [],
     "probabilities must be ≤ 1; 1.00101 at row 'speech', column 'a'"),
    ("modality,a,b\nspeech,0.5,0.5\ngaze,0.5,x\n", [],
     "expected a number; 'x' at row 'gaze', column 'b'"),
])
def test_fuse_names_the_row_and_column_of_the_value_it_quotes(tmp_path, capsys, text, extra,
                                                              message):
    path = write(tmp_path, "d.csv", text)
    code, _, err = run(capsys, "fuse", str(path), *extra)
    assert code == 1
    assert err == f"jaxintent fuse: {path}: {message}\n"


def test_json_tables_name_positions_the_same_way(tmp_path, capsys):
    path = write(tmp_path, "d.json", json.dumps({"speech": {"a": 0.5, "b": 0.5},
                                                 "gaze": {"b": 0.7, "a": -0.1}}))
    code, _, err = run(capsys, "fuse", str(path))
    assert code == 1
    assert err == (f"jaxintent fuse: {path}: probabilities must be ≥ 0; -0.1 at row 'gaze', "
                   "column 'a'\n")
    path = write(tmp_path, "d.json", json.dumps({"speech": {"a": 0.5, "b": True}}))
    code, _, err = run(capsys, "fuse", str(path))
    assert code == 1 and "expected a number; True at row 'speech', column 'b'" in err


def test_fuse_weights_name_the_modality(tmp_path, capsys):
    path = write(tmp_path, "d.csv", CSV)
    code, _, err = run(capsys, "fuse", str(path), "--weights", "gesture=-2")
    assert code == 1
    assert err == "jaxintent fuse: --weights: weights must be finite and ≥ 0; -2 for 'gesture'\n"


def test_a_byte_order_mark_is_read_past(tmp_path, capsys):
    for name, text in (("d.csv", CSV), ("d.json", json.dumps({"speech": {"a": 1, "b": 0}}))):
        path = tmp_path / name
        path.write_bytes(b"\xef\xbb\xbf" + text.encode())  # as spreadsheet programs write
        code, out, err = run(capsys, "fuse", str(path), "--json")
        assert code == 0, err
        assert json.loads(out)["modalities"][0] == "speech"


# --- a table against a parameter file: which side disagrees with which ------------------

def test_fuse_names_both_files_when_table_and_params_disagree(tmp_path, capsys):
    table = write(tmp_path, "my_opinions.csv", CSV)
    nine = tuple("abcdefghi")
    params = reliability.save(reliability.weighted(
        [1.0, 1.0], names=OutputNames(("speech", "gesture"), nine)), tmp_path / "nine.json")
    code, _, err = run(capsys, "fuse", str(table), "--params", str(params))
    assert code == 1
    assert err == (f"jaxintent fuse: {table} and --params {params} disagree on the "
                   "intentions: the table has 3, ['board', 'tomato', 'potato']; the "
                   f"parameters 9, {list(nine)} (fuse with parameters fitted on outputs over "
                   "the table's intentions)\n")
    params = reliability.save(reliability.weighted(
        [1.0], names=OutputNames(("speech",), ("board", "tomato", "potato"))),
        tmp_path / "speech.json")
    code, _, err = run(capsys, "fuse", str(table), "--params", str(params))
    assert err == (f"jaxintent fuse: {table} has rows for modalities that the parameters of "
                   f"--params {params} do not know: ['gesture'] (the table's modalities: "
                   "['speech', 'gesture']; the parameters': ['speech'])\n")


def test_quality_of_a_modality_the_table_lacks_is_accepted_and_unused(tmp_path, capsys):
    """The README's example passes every signal, objects.detected among them, for a table
    without an objects row: objects is left out, and so are its signals."""
    table = write(tmp_path, "my_opinions.csv", CSV)
    names = OutputNames(("speech", "gesture", "objects"), ("board", "tomato", "potato"),
                        (("snr_db",), (), ("detected",)))
    zeros = np.zeros((3, 1), np.float32)
    params = reliability.save(reliability.Fusion(
        reliability.registry.get("context"),
        reliability.ContextPoolParams(np.zeros(3, np.float32), zeros, zeros, zeros + 1), names),
        tmp_path / "ctx.json")
    quality = ["--params", str(params), "--quality", "speech.snr_db=3,objects.detected=8"]
    code, out, err = run(capsys, "fuse", str(table), *quality)
    assert code == 0, err
    assert out.splitlines()[1].endswith("; not in the file, so left out: objects; quality "
                                        "speech.snr_db=3")
    code, out, _ = run(capsys, "fuse", str(table), *quality, "--json")
    assert json.loads(out)["fusion"]["quality"] == {"speech": {"snr_db": 3.0}}
    code, _, err = run(capsys, "fuse", str(table), "--params", str(params), "--quality",
                       "objects.detected=8")
    assert err == "jaxintent fuse: --quality: no finite value for speech.snr_db\n"
    code, _, err = run(capsys, "fuse", str(table), "--params", str(params), "--quality",
                       "speech.snr_db=3,objects.colour=1")
    assert err == ("jaxintent fuse: --quality: 'objects.colour=1' must be "
                   "MODALITY.SIGNAL=VALUE with a signal the parameters know: {'speech': "
                   "['snr_db'], 'gesture': [], 'objects': ['detected']}\n")


# --- small diagnostics ------------------------------------------------------------------

def test_duplicated_csv_column_is_a_duplicate(tmp_path, capsys):
    path = write(tmp_path, "d.csv", "modality,board,tomato,board\nspeech,0.2,0.5,0.3\n")
    code, _, err = run(capsys, "fuse", str(path))
    assert code == 1
    assert err == (f"jaxintent fuse: {path}: column 'board' appears twice in the header "
                   "(columns 2 and 4); each intention needs exactly one column\n")


def test_duplicated_json_names_are_reported(tmp_path, capsys):
    path = write(tmp_path, "d.json", '{"speech": {"a": 0.5, "a": 0.5}}')
    code, _, err = run(capsys, "fuse", str(path))
    assert code == 1 and err == f"jaxintent fuse: {path}: names repeat within one object: ['a']\n"
    path = write(tmp_path, "d.json", '{"speech": {"a": 1}, "speech": {"a": 1}}')
    assert run(capsys, "fuse", str(path))[2].endswith("names repeat within one object: "
                                                       "['speech']\n")


def test_fuse_a_directory(tmp_path, capsys):
    code, _, err = run(capsys, "fuse", str(tmp_path))
    assert code == 1
    assert err == f"jaxintent fuse: {tmp_path}: is a directory; expected a .csv or .json file\n"


def test_missing_dataset_does_not_exist(tmp_path, capsys):
    missing = tmp_path / "missing"
    with pytest.raises(ValueError, match=f"^{missing}: does not exist$"):
        data.load(missing)
    code, _, err = run(capsys, "gesture", "evaluate", "--data", str(missing), "--config",
                       "smoke")
    assert code == 1 and err == f"jaxintent gesture evaluate: {missing}: does not exist\n"
    write(tmp_path, "file", "x")
    with pytest.raises(ValueError, match="is a file; a dataset is a directory"):
        data.load(tmp_path / "file")
    with pytest.raises(ValueError, match="not a jaxintent dataset"):
        data.load(tmp_path)


def test_fuse_says_which_weights_were_applied(tmp_path, capsys):
    path = write(tmp_path, "d.csv", CSV)
    _, out, _ = run(capsys, "fuse", str(path))
    assert "applied" not in out  # the plain Independent Opinion Pool
    _, out, _ = run(capsys, "fuse", str(path), "--weights", "speech=0.5")
    assert out.splitlines()[:2] == ["fused 2 modalities: speech, gesture",
                                    "weights applied (--weights): speech=0.5, gesture=1"]
    _, out, _ = run(capsys, "fuse", str(path), "--weights", "speech=0.5", "--json")
    assert json.loads(out)["fusion"] == {"method": "weighted", "params": None,
                                         "description": None,
                                         "weights": {"speech": 0.5, "gesture": 1.0}}
    _, out, _ = run(capsys, "fuse", str(path), "--json")
    assert json.loads(out)["fusion"] == {"method": "iop", "params": None, "description": None,
                                         "weights": None}


def test_fuse_says_which_learned_parameters_were_applied(tmp_path, capsys):
    path = write(tmp_path, "d.csv", CSV)
    modalities, intentions = ("speech", "gesture", "gaze"), ("board", "tomato", "potato")
    names = OutputNames(modalities, intentions)
    weighted = reliability.save(reliability.weighted([0.5, 2.0, 1.0], 2.0, names=names),
                                tmp_path / "w.json")
    _, out, _ = run(capsys, "fuse", str(path), "--params", str(weighted))
    # The weights applied are the effective ones, w / T.
    assert out.splitlines()[1] == (f"learned reliability applied (--params {weighted}, log "
                                   "opinion pool, a learned weight per modality): weights "
                                   "speech=0.25, gesture=1; not in the file, so left out: gaze")
    _, out, _ = run(capsys, "fuse", str(path), "--params", str(weighted), "--json")
    fusion = json.loads(out)["fusion"]
    assert fusion["method"] == "weighted" and fusion["params"] == str(weighted)
    assert fusion["weights"] == pytest.approx({"speech": 0.25, "gesture": 1.0})
    dirichlet = reliability.save(reliability.Fusion(
        reliability.registry.get("dirichlet"),
        reliability.DirichletParams.from_alpha(np.ones((3, 3, 3)) + np.eye(3)), names),
        tmp_path / "d.json")
    _, out, _ = run(capsys, "fuse", str(path), "--params", str(dirichlet))
    assert out.splitlines()[1] == (f"learned reliability applied (--params {dirichlet}, "
                                   "Dirichlet fusion model (MAP)); not in the file, so left "
                                   "out: gaze")


def test_reproduce_refuses_a_non_empty_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "results.json").write_text("{}")
    code, _, err = run(capsys, "reproduce", "--config", "smoke", "--out", str(out), "--quiet")
    assert code == 1
    assert err == (f"jaxintent reproduce: {out}: already exists and is not empty (use "
                   "--overwrite to replace its results)\n")
    assert (out / "results.json").read_text() == "{}"
    code, _, err = run(capsys, "reproduce", "--config", "smoke", "--out", str(out / "results.json"))
    assert code == 1 and "is a file; expected a directory" in err


def test_world_generate_follows_the_same_rule(tmp_path, capsys):
    out = tmp_path / "ds"
    out.mkdir()
    (out / "manifest.json").write_text("{}")
    code, _, err = run(capsys, "world", "generate", "--config", "smoke", "--out", str(out))
    assert code == 1
    assert err == (f"jaxintent world generate: {out}: already exists and is not empty (use "
                   "--overwrite to replace it)\n")


def test_the_output_folder_rule(tmp_path):
    check_out(tmp_path / "new", False, "x")  # does not exist yet
    check_out(tmp_path, False, "x")  # exists, empty
    (tmp_path / "f").write_text("x")
    with pytest.raises(ValueError, match="already exists and is not empty"):
        check_out(tmp_path, False, "x")
    check_out(tmp_path, True, "x")
    with pytest.raises(ValueError, match="is a file"):
        check_out(tmp_path / "f", True, "x")


def help_text(capsys, *argv) -> str:
    with pytest.raises(SystemExit):
        cli.main([*argv, "--help"])
    return capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (("world", "generate"), "Simulate the kitchen"),
    (("gesture", "plot"), "Fit the interaction-primitive mixture"),
    (("gesture", "evaluate"), "classify the test reaches"),
])
def test_subcommands_have_a_description(capsys, argv, words):
    text = help_text(capsys, *argv)
    assert words in " ".join(text.split())


def test_fuse_help_has_no_rest_markup(capsys):
    text = help_text(capsys, "fuse")
    assert "modality,board,tomato,potato" in text and "jaxintent fuse FILE" in text
    assert "``" not in text and "::" not in text and "`" not in text


def test_the_console_summary_names_the_claims(tmp_path):
    claims = paper.Claims(True, False, 9, 11, False, ("speech+gaze", "gesture+objects"))
    results = types.SimpleNamespace(
        all_fused=types.SimpleNamespace(size=4, accuracy=0.9, entropy_mean=0.25),
        claims=claims, labels=np.zeros(18), timing_s={"total": 61.0})
    text = reproduce_command.summary(results, tmp_path)
    assert "{" not in text and "True" not in text
    assert text.splitlines()[2:7] == [
        "  the paper's claims:",
        "    (a) all fused at least as accurate as every single classifier: holds",
        "    (b) all fused the least uncertain subset: does not hold",
        "    (c) 9 of 11 combinations more accurate than every single classifier",
        "    (d) every combination less uncertain than each of its members: does not hold "
        "(speech+gaze, gesture+objects)"]
