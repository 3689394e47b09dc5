"""The folder importer (``data.from_folders``, ``jaxintent data import``): it reads back
exactly what a folder of WAVs and CSVs holds, and names the file (and line) of every
problem."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from jaxintent import cli, data
from jaxintent.config import load_config
from jaxintent.scenario import Scenario


@pytest.fixture(scope="module")
def scenario():
    return Scenario.from_dict(load_config("default").scenario)


def _write_csv(path, rows, header=None):
    path.parent.mkdir(parents=True, exist_ok=True)
    # repr() round-trips a float64 exactly, so the importer can be checked for equality.
    lines = [header] if header else []
    lines += [",".join("" if np.isnan(v) else repr(float(v)) for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def write_recordings(root, scenario, seed=0, reps=2):
    """A small folder tree in the importer's layout, every intention (stand_up too) ``reps``
    times; returns what it wrote, for comparison."""
    rng = np.random.default_rng(seed)
    clips = {}
    for speaker in ("f1", "m1"):
        for word in (*scenario.keywords, "please"):
            for n in range(reps):
                audio = rng.integers(-3000, 3000, data.SAMPLE_RATE).astype(np.int16)
                (root / "keywords" / speaker).mkdir(parents=True, exist_ok=True)
                data.write_wav(root / "keywords" / speaker / f"{word}_{n}.wav", audio)
                clips[(speaker, word, n)] = audio
    (root / "noise").mkdir()
    noise = {"kitchen_0": 24_000, "kitchen_1": 32_000, "fan": 16_000}
    for stem, length in noise.items():
        data.write_wav(root / "noise" / f"{stem}.wav",
                       rng.integers(-500, 500, length).astype(np.int16))
    reach, robot, gaze, objects = {}, {}, {}, {}
    for name in scenario.intention_names:
        for n in range(reps):
            stem = f"{name}_{n}"
            reach[stem] = rng.normal(size=(int(rng.integers(20, 30)), 3))
            robot[stem] = rng.normal(size=(25, 7))
            _write_csv(root / "reach" / f"{stem}.csv", reach[stem],
                       header="x,y,z" if n == 0 else None)
            _write_csv(root / "robot" / f"{stem}.csv", robot[stem])
            g = rng.normal(size=(40, 6))
            g[5:7] = np.nan  # a blink: empty cells
            gaze[stem] = g
            _write_csv(root / "gaze" / f"{stem}.csv", g)
            seen = [o for o in scenario.objects if rng.random() < 0.6]
            objects[stem] = {o: rng.normal(size=3) for o in seen}
            (root / "objects" / f"{stem}.csv").parent.mkdir(exist_ok=True)
            (root / "objects" / f"{stem}.csv").write_text("object,x,y,z\n" + "".join(
                f"{o},{','.join(repr(float(v)) for v in p)}\n" for o, p in objects[stem].items()))
    return {"clips": clips, "noise": noise, "reach": reach, "robot": robot, "gaze": gaze,
            "objects": objects}


@pytest.fixture(scope="module")
def recordings(tmp_path_factory, scenario):
    root = tmp_path_factory.mktemp("import") / "my_recordings"
    return root, write_recordings(root, scenario)


def _stems(scenario, reps=2):
    return [f"{name}_{n}" for name in sorted(scenario.intention_names) for n in range(reps)]


def test_reads_back_exactly_what_the_folders_hold(recordings, scenario):
    root, written = recordings
    d = data.from_folders(root, scenario, provenance={"recorded": "test"})
    stems = _stems(scenario)
    names = np.asarray(scenario.intention_names)
    expected_labels = [s.rsplit("_", 1)[0] for s in stems]
    assert "stand_up" in expected_labels
    # Reaches and their robot demonstrations, paired by file name.
    assert names[d.gesture.labels].tolist() == expected_labels
    for human, robot, stem in zip(d.gesture.human, d.gesture.robot, stems, strict=True):
        np.testing.assert_array_equal(human, written["reach"][stem])
        np.testing.assert_array_equal(robot, written["robot"][stem])
    assert d.gesture.sample_rate == data.TRACKER_RATE
    # Gaze: direction then eye position; empty cells are NaN dropouts.
    assert names[d.gaze.labels].tolist() == expected_labels
    stacked = np.stack([written["gaze"][s] for s in stems])
    np.testing.assert_array_equal(d.gaze.directions, stacked[..., :3])
    np.testing.assert_array_equal(d.gaze.eye, stacked[..., 3:])
    # Objects: listed ones present at their positions, the others absent.
    assert names[d.objects.labels].tolist() == expected_labels
    for i, stem in enumerate(stems):
        for j, o in enumerate(scenario.objects):
            assert d.objects.present[i, j] == (o in written["objects"][stem])
            if o in written["objects"][stem]:
                np.testing.assert_array_equal(d.objects.positions[i, j],
                                              written["objects"][stem][o])
    # Keyword clips: word from the file name, speaker from the folder.
    k = d.keywords
    order = sorted(written["clips"])  # speaker folder, then word, then repetition
    assert list(zip(k.speakers.tolist(), k.words.tolist(), strict=True)) == [
        (speaker, word) for speaker, word, _ in order]
    np.testing.assert_array_equal(k.audio, np.stack([written["clips"][c] for c in order]))
    # Noise kinds from the file names, never a fixed list; cut to the shortest (1 s).
    assert sorted(k.noise_kinds.tolist()) == ["fan", "kitchen", "kitchen"]
    assert k.noise.shape == (3, data.SAMPLE_RATE)
    assert d.provenance == {"imported_from": str(root), "recorded": "test"}
    assert d.episodes is None and d.calibration is None


def test_the_imported_dataset_saves_and_loads(recordings, scenario, tmp_path):
    root, _ = recordings
    d = data.from_folders(root, scenario)
    data.save(d, tmp_path / "mine")
    back = data.load(tmp_path / "mine")
    np.testing.assert_array_equal(back.gesture.labels, d.gesture.labels)
    np.testing.assert_array_equal(back.keywords.audio, d.keywords.audio)
    np.testing.assert_array_equal(back.objects.present, d.objects.present)


def test_only_the_folders_that_exist(tmp_path, scenario, recordings):
    root, _ = recordings
    shutil.copytree(root / "reach", tmp_path / "r" / "reach")
    shutil.copytree(root / "robot", tmp_path / "r" / "robot")
    d = data.from_folders(tmp_path / "r", scenario, tracker_rate=100.0)
    assert d.keywords is None and d.gaze is None and d.objects is None
    assert d.gesture.sample_rate == 100.0


def test_the_command_writes_the_dataset_and_prints_a_summary(recordings, tmp_path, capsys):
    root, _ = recordings
    out = tmp_path / "mine"
    assert cli.main(["data", "import", str(root), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out}" in printed
    assert "gesture: 18 reaches with robot demonstrations" in printed
    assert "speech: 40 keyword clips from 2 speakers, 3 noise recordings" in printed
    assert data.load(out).provenance["scenario"] == "default"
    # Like `world generate`: an existing dataset is replaced only with --overwrite.
    assert cli.main(["data", "import", str(root), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "already exists" in err and "--overwrite" in err
    assert cli.main(["data", "import", str(root), "--out", str(out), "--overwrite"]) == 0
    # An empty folder is no dataset to lose: written without --overwrite.
    (tmp_path / "empty").mkdir()
    assert cli.main(["data", "import", str(root), "--out", str(tmp_path / "empty")]) == 0
    assert data.load(tmp_path / "empty").gesture is not None


@pytest.mark.parametrize("out", [".", "sub", ".."])
def test_the_command_never_writes_over_the_recordings(recordings, tmp_path, out, capsys):
    root, _ = recordings
    tree = tmp_path / "rec"
    shutil.copytree(root / "reach", tree / "reach")
    shutil.copytree(root / "robot", tree / "robot")
    target = (tree / out).resolve()
    assert cli.main(["data", "import", str(tree), "--out", str(target), "--overwrite"]) == 1
    assert "must lie outside" in capsys.readouterr().err
    assert len(list((tree / "reach").iterdir())) == 18


def test_the_command_reports_a_bad_folder(tmp_path, capsys):
    assert cli.main(["data", "import", str(tmp_path / "nope"), "--out",
                     str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("jaxintent data import: ") and "nope: no such folder" in err
    assert not (tmp_path / "out").exists()


# --- one clear error per kind of bad input --------------------------------------------

def _reach_tree(root, rows=None, stem="tomato_0", robot_rows=None):
    rng = np.random.default_rng(0)
    _write_csv(root / "reach" / f"{stem}.csv", rng.normal(size=(5, 3)) if rows is None
               else rows)
    _write_csv(root / "robot" / f"{stem}.csv", rng.normal(size=(5, 7)) if robot_rows is None
               else robot_rows)
    return root


def test_a_missing_folder(tmp_path, scenario):
    with pytest.raises(ValueError, match="nope: no such folder"):
        data.from_folders(tmp_path / "nope", scenario)


def test_an_empty_folder(tmp_path, scenario):
    with pytest.raises(ValueError, match=r"holds none of keywords/, noise/, reach/"):
        data.from_folders(tmp_path, scenario)


def test_an_empty_part_folder(tmp_path, scenario):
    (tmp_path / "reach").mkdir()
    (tmp_path / "robot").mkdir()
    with pytest.raises(ValueError, match=r"reach: the folder holds no \.csv files"):
        data.from_folders(tmp_path, scenario)


def test_an_unknown_folder(tmp_path, scenario):
    (tmp_path / "reaches").mkdir()
    with pytest.raises(ValueError, match=r"unknown folder\(s\) \['reaches'\]"):
        data.from_folders(tmp_path, scenario)


def test_an_unknown_intention_names_the_file_and_the_intentions(tmp_path, scenario):
    _reach_tree(tmp_path, stem="stand_0")
    with pytest.raises(ValueError) as e:
        data.from_folders(tmp_path, scenario)
    message = str(e.value)
    assert str(tmp_path / "reach" / "stand_0.csv") in message
    assert "unknown intention 'stand'" in message
    assert str(list(scenario.intention_names)) in message


def test_a_file_name_without_a_repetition_number(tmp_path, scenario):
    _reach_tree(tmp_path, stem="stand_up")
    with pytest.raises(ValueError, match=r"stand_up\.csv: expected a file name "
                       r"<intention>_<n>\.csv"):
        data.from_folders(tmp_path, scenario)


def test_a_row_with_the_wrong_number_of_columns_names_the_file_and_line(tmp_path, scenario):
    root = _reach_tree(tmp_path)
    path = root / "reach" / "tomato_0.csv"
    path.write_text("x,y,z\n0,0,0\n1,1,1\n2,2\n3,3,3\n")
    with pytest.raises(ValueError, match=r"tomato_0\.csv, line 4: expected 3 values "
                       r"\(x, y, z\), got 2"):
        data.from_folders(root, scenario)


def test_a_robot_row_with_the_wrong_number_of_columns(tmp_path, scenario):
    root = _reach_tree(tmp_path, robot_rows=np.zeros((4, 6)))
    with pytest.raises(ValueError, match=r"robot.tomato_0\.csv, line 1: expected 7 values"):
        data.from_folders(root, scenario)


def test_a_cell_that_is_no_number(tmp_path, scenario):
    root = _reach_tree(tmp_path)
    (root / "reach" / "tomato_0.csv").write_text("0,0,0\n1,oops,1\n")
    with pytest.raises(ValueError, match=r"tomato_0\.csv, line 2, column y: 'oops' is not "
                       "a number"):
        data.from_folders(root, scenario)


def test_a_tracker_dropout_in_a_reach(tmp_path, scenario):
    rows = np.zeros((4, 3))
    rows[2, 0] = np.nan
    root = _reach_tree(tmp_path, rows=rows)
    with pytest.raises(ValueError, match=r"tomato_0\.csv, line 3, column x: an empty cell "
                       r"is not finite; trajectories must be finite"):
        data.from_folders(root, scenario)


def test_a_reach_without_its_robot_demonstration(tmp_path, scenario):
    root = _reach_tree(tmp_path)
    _write_csv(root / "reach" / "roll_0.csv", np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"roll_0\.csv: no robot/roll_0\.csv"):
        data.from_folders(root, scenario)


def test_reaches_without_a_robot_folder(tmp_path, scenario):
    _write_csv(tmp_path / "reach" / "roll_0.csv", np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"robot: no such folder; every training reach"):
        data.from_folders(tmp_path, scenario)


def test_a_robot_demonstration_without_its_reach(tmp_path, scenario):
    root = _reach_tree(tmp_path)
    _write_csv(root / "robot" / "roll_0.csv", np.zeros((3, 7)))
    with pytest.raises(ValueError, match=r"roll_0\.csv: no reach/roll_0\.csv"):
        data.from_folders(root, scenario)


def test_a_stray_file(tmp_path, scenario):
    root = _reach_tree(tmp_path)
    (root / "reach" / "notes.txt").write_text("hi")
    (root / "reach" / ".DS_Store").write_text("")  # hidden files are ignored
    with pytest.raises(ValueError, match=r"notes\.txt: reach/ holds only \.csv files"):
        data.from_folders(root, scenario)


def _clip(path, seconds=1.0):
    path.parent.mkdir(parents=True, exist_ok=True)
    data.write_wav(path, np.zeros(int(seconds * data.SAMPLE_RATE), np.int16))


def test_a_keyword_clip_that_is_not_one_second(tmp_path, scenario):
    _clip(tmp_path / "keywords" / "f1" / "roll_0.wav", seconds=0.5)
    with pytest.raises(ValueError, match=r"roll_0\.wav: keyword clips must be exactly 1 s"):
        data.from_folders(tmp_path, scenario)


def test_a_keyword_clip_named_by_its_intention(tmp_path, scenario):
    _clip(tmp_path / "keywords" / "f1" / "stand_up_0.wav")
    with pytest.raises(ValueError, match=r"'stand_up' is an intention; name keyword clips by "
                       r"the word spoken, here 'stand'"):
        data.from_folders(tmp_path, scenario)


def test_a_keyword_clip_outside_a_speaker_folder(tmp_path, scenario):
    _clip(tmp_path / "keywords" / "roll_0.wav")
    with pytest.raises(ValueError, match=r"keyword clips go in keywords/<speaker>/"):
        data.from_folders(tmp_path, scenario)


def test_a_stereo_keyword_clip_is_refused_by_the_wav_reader(tmp_path, scenario):
    import wave

    path = tmp_path / "keywords" / "f1" / "roll_0.wav"
    path.parent.mkdir(parents=True)
    with wave.open(str(path), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(data.SAMPLE_RATE)
        w.writeframes(np.zeros(2 * data.SAMPLE_RATE, "<i2").tobytes())
    with pytest.raises(ValueError, match=r"roll_0\.wav: expected mono audio"):
        data.from_folders(tmp_path, scenario)


def test_noise_without_keywords(tmp_path, scenario):
    _clip(tmp_path / "noise" / "fan.wav")
    with pytest.raises(ValueError, match=r"noise: found, but no .*keywords"):
        data.from_folders(tmp_path, scenario)


def test_noise_shorter_than_a_second(tmp_path, scenario):
    _clip(tmp_path / "keywords" / "f1" / "roll_0.wav")
    _clip(tmp_path / "noise" / "fan.wav", seconds=0.5)
    with pytest.raises(ValueError, match=r"fan\.wav: noise recordings must last at least 1 s"):
        data.from_folders(tmp_path, scenario)


def test_gaze_recordings_of_different_lengths(tmp_path, scenario):
    _write_csv(tmp_path / "gaze" / "roll_0.csv", np.zeros((10, 6)))
    _write_csv(tmp_path / "gaze" / "roll_1.csv", np.zeros((12, 6)))
    with pytest.raises(ValueError, match=r"roll_1\.csv: 12 rows, but .*roll_0\.csv has 10"):
        data.from_folders(tmp_path, scenario)


def test_an_unknown_object(tmp_path, scenario):
    (tmp_path / "objects").mkdir()
    (tmp_path / "objects" / "roll_0.csv").write_text("object,x,y,z\nknife,0,0,0\nfork,0,0,0\n")
    with pytest.raises(ValueError, match=r"roll_0\.csv, line 3: unknown object 'fork'; this "
                       r"scenario has \['cutting_board'"):
        data.from_folders(tmp_path, scenario)


def test_an_object_listed_twice(tmp_path, scenario):
    (tmp_path / "objects").mkdir()
    (tmp_path / "objects" / "roll_0.csv").write_text("knife,0,0,0\nknife,1,0,0\n")
    with pytest.raises(ValueError, match=r"roll_0\.csv, line 2: object 'knife' is listed twice"):
        data.from_folders(tmp_path, scenario)


def test_a_first_line_with_numbers_is_data_not_a_header(tmp_path, scenario):
    root = _reach_tree(tmp_path)
    (root / "reach" / "tomato_0.csv").write_text("0,oops,1\n1,1,1\n2,2,2\n")
    with pytest.raises(ValueError, match=r"tomato_0\.csv, line 1, column y: 'oops'"):
        data.from_folders(root, scenario)
