"""Multimodal episodes from folders (``episodes/test/``, ``episodes/calibration/``) and the
inverse writer ``data.to_folders``: exact read-back, the episode clock from
``episode.json``, and an error naming the folder or file (and line) for every problem."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from jaxintent import cli, data
from jaxintent.config import load_config
from jaxintent.scenario import Scenario
from tests.data.test_import import _write_csv, write_recordings


@pytest.fixture(scope="module")
def scenario():
    return Scenario.from_dict(load_config("default").scenario)


def write_episodes(root, scenario, *, split="test", speaker="p1", timed=True, seed=0,
                   intentions=("tomato", "stand_up", "board")):
    """One episode per intention in ``root/episodes/<split>/``; returns what it wrote."""
    rng = np.random.default_rng(seed)
    written = {}
    for name in intentions:
        d = root / "episodes" / split / f"{name}_0"
        d.mkdir(parents=True)
        audio = rng.integers(-3000, 3000, int(rng.integers(12_000, 30_000))).astype(np.int16)
        data.write_wav(d / "sentence.wav", audio)
        reach = rng.normal(size=(int(rng.integers(20, 30)), 3))
        _write_csv(d / "reach.csv", reach, header="x,y,z")
        gaze = rng.normal(size=(int(rng.integers(30, 50)), 6))
        gaze[3:5] = np.nan  # a blink
        _write_csv(d / "gaze.csv", gaze)
        seen = {o: rng.normal(size=3) for o in scenario.objects[:2]}
        (d / "objects.csv").write_text("object,x,y,z\n" + "".join(
            f"{o},{','.join(repr(float(v)) for v in p)}\n" for o, p in seen.items()))
        start = {"speech": float(rng.uniform(0, 1)), "gesture": float(rng.uniform(1, 2)),
                 "gaze": 0.0}
        info = {"speaker": speaker, "text": f"the {name} please"}
        if timed:
            info["start"] = start
        (d / "episode.json").write_text(json.dumps(info))
        written[name] = {"audio": audio, "reach": reach, "gaze": gaze, "objects": seen,
                         "start": start}
    return written


def _import_error(root, scenario, match):
    with pytest.raises(ValueError, match=match):
        data.from_folders(root, scenario)


def test_reads_back_exactly_what_the_episode_folders_hold(tmp_path, scenario):
    written = write_episodes(tmp_path, scenario)
    write_episodes(tmp_path, scenario, split="calibration", speaker="p2", timed=False, seed=1)
    d = data.from_folders(tmp_path, scenario)
    e = d.episodes
    order = sorted(written)  # episode folders are read in name order
    names = np.asarray(scenario.intention_names)
    assert names[e.labels].tolist() == order
    width = max(len(w["gaze"]) for w in written.values())
    assert e.gaze.directions.shape == (3, width, 3)
    for i, name in enumerate(order):
        w = written[name]
        np.testing.assert_array_equal(e.speech.audio[i], w["audio"])
        np.testing.assert_array_equal(e.gesture.human[i], w["reach"])
        n = len(w["gaze"])
        np.testing.assert_array_equal(e.gaze.directions[i, :n], w["gaze"][:, :3])
        np.testing.assert_array_equal(e.gaze.eye[i, :n], w["gaze"][:, 3:])
        assert np.isnan(e.gaze.eye[i, n:]).all()  # shorter recordings end in dropouts
        for j, obj in enumerate(scenario.objects):
            assert e.objects.present[i, j] == (obj in w["objects"])
            if obj in w["objects"]:
                np.testing.assert_array_equal(e.objects.positions[i, j], w["objects"][obj])
        for stream in data.clock.STREAMS:
            assert getattr(e.clock, stream)[i] == w["start"][stream]
    assert e.speech.speakers.tolist() == ["p1"] * 3
    assert e.speech.texts[0] == f"the {order[0]} please"
    assert e.gesture.robot is None
    # The gaze recording ends at its own last sample on the clock, not at the padding.
    assert data.clock.lengths(e)["gaze"].tolist() == [len(written[n]["gaze"]) for n in order]
    assert d.calibration.clock is None  # no start times: the synchronous timeline
    assert len(d.calibration.labels) == 3


def test_the_folders_round_trip_through_to_folders(tmp_path, scenario):
    source = tmp_path / "mine"
    write_recordings(source, scenario, reps=2)
    write_episodes(source, scenario)
    write_episodes(source, scenario, split="calibration", speaker="p2", seed=1)
    first = data.from_folders(source, scenario)
    counts = data.to_folders(first, tmp_path / "again")
    assert counts["test episodes"] == 3 and counts["reaches"] == 18
    assert counts["clips cut from sentences left out"] == 0
    again = data.from_folders(tmp_path / "again", scenario)
    for part in ("keywords", "gesture", "gaze", "objects", "episodes", "calibration"):
        a, b = getattr(first, part), getattr(again, part)
        for field in a.__dataclass_fields__:
            x, y = getattr(a, field), getattr(b, field)
            if hasattr(x, "__dataclass_fields__"):  # an episode's parts
                for f in x.__dataclass_fields__:
                    _same(getattr(x, f), getattr(y, f), f"{part}.{field}.{f}")
            else:
                _same(x, y, f"{part}.{field}")
    with pytest.raises(ValueError, match="already exists; choose another folder"):
        data.to_folders(first, tmp_path / "again")


def _same(x, y, where):
    if isinstance(x, tuple):
        assert len(x) == len(y), where
        for a, b in zip(x, y, strict=True):
            np.testing.assert_array_equal(a, b, err_msg=where)
    elif x is None:
        assert y is None, where
    else:
        np.testing.assert_array_equal(x, y, err_msg=where)


def test_the_commands_export_and_import_the_layout(tmp_path, scenario, capsys):
    source = tmp_path / "mine"
    write_recordings(source, scenario, reps=2)
    write_episodes(source, scenario)
    assert cli.main(["data", "import", str(source), "--out", str(tmp_path / "d")]) == 0
    out = capsys.readouterr().out
    assert "test: 3 multimodal episodes (start times on the episode clock)" in out
    assert "no episodes/calibration/: `jaxintent reproduce --data" in out
    assert cli.main(["data", "export", str(tmp_path / "d"), "--out", str(tmp_path / "f")]) == 0
    assert "3 test episodes" in capsys.readouterr().out
    assert (tmp_path / "f" / "episodes" / "test" / "stand_up_0" / "sentence.wav").is_file()
    assert cli.main(["data", "export", str(tmp_path / "d"), "--out", str(tmp_path / "f")]) == 1
    assert "already exists" in capsys.readouterr().err


def test_an_episode_without_start_times_beside_timed_ones(tmp_path, scenario):
    write_episodes(tmp_path, scenario)
    info = tmp_path / "episodes" / "test" / "tomato_0" / "episode.json"
    info.write_text(json.dumps({"speaker": "p1"}))
    _import_error(tmp_path, scenario, r"tomato_0: gives no start times, but .*board_0/"
                  r"episode.json does; give every episode of a split its start times or none")


@pytest.mark.parametrize("info, message", [
    ({"start": {"speech": 0.1, "gesture": 1.0}},
     r"field 'start' must give the time of the first sample of each of \['speech', "
     r"'gesture', 'gaze'\] in seconds, got \['gesture', 'speech'\]"),
    ({"start": {"speech": "0.1", "gesture": 1.0, "gaze": 0}},
     r"start.speech must be a finite number of seconds, got '0.1'"),
    ({"start": {"speech": 0.1, "gesture": 1.0, "gaze": True}},
     "start.gaze must be a finite number of seconds, got True"),
    ({"speaker": 3}, "field 'speaker' must be a string, got 3"),
    ({"who": "p1"}, r"unknown field\(s\) \['who'\]; expected speaker, text, start"),
    ([1, 2], "expected an object .*, got list"),
])
def test_a_malformed_episode_json_names_the_file_and_field(tmp_path, scenario, info, message):
    write_episodes(tmp_path, scenario, intentions=("tomato",))
    path = tmp_path / "episodes" / "test" / "tomato_0" / "episode.json"
    path.write_text(json.dumps(info))
    _import_error(tmp_path, scenario, f"{path}: {message}")


def test_an_empty_episode_json(tmp_path, scenario):
    write_episodes(tmp_path, scenario, intentions=("tomato",))
    path = tmp_path / "episodes" / "test" / "tomato_0" / "episode.json"
    path.write_text("")
    _import_error(tmp_path, scenario, f"{path}: is empty; expected an object")


def test_a_missing_or_unknown_file_in_an_episode(tmp_path, scenario):
    write_episodes(tmp_path, scenario, intentions=("tomato",))
    d = tmp_path / "episodes" / "test" / "tomato_0"
    (d / "notes.txt").write_text("hi")
    _import_error(tmp_path, scenario, f"{d / 'notes.txt'}: unknown file; an episode holds "
                  "sentence.wav, reach.csv, gaze.csv, objects.csv and optionally episode.json")
    (d / "notes.txt").unlink()
    (d / "gaze.csv").unlink()
    _import_error(tmp_path, scenario, f"{d}: no gaze.csv; every episode holds")


def test_episode_folder_names(tmp_path, scenario):
    write_episodes(tmp_path, scenario, intentions=("tomato",))
    d = tmp_path / "episodes" / "test"
    (d / "tomato_0").rename(d / "tomato")
    _import_error(tmp_path, scenario, f"{d / 'tomato'}: expected an episode folder named "
                  r"<intention>_<n>")
    (d / "tomato").rename(d / "pizza_0")
    _import_error(tmp_path, scenario, f"{d / 'pizza_0'}: unknown intention 'pizza'; this "
                  r"scenario has \['board',")


def test_the_split_folders(tmp_path, scenario):
    write_episodes(tmp_path, scenario, split="calibration", intentions=("tomato",))
    _import_error(tmp_path, scenario, "episodes/test: no such folder; the test episodes")
    write_episodes(tmp_path, scenario, intentions=("tomato",), speaker="p2")
    (tmp_path / "episodes" / "validation").mkdir()
    _import_error(tmp_path, scenario, r"unknown folder\(s\) \['validation'\]; episodes/ holds "
                  "test/, calibration/")
    (tmp_path / "episodes" / "validation").rmdir()
    (tmp_path / "episodes" / "test" / "readme.txt").write_text("x")
    _import_error(tmp_path, scenario, "readme.txt: test/ holds one folder per episode")
    (tmp_path / "episodes" / "test" / "readme.txt").unlink()
    shutil.rmtree(tmp_path / "episodes" / "test" / "tomato_0")
    _import_error(tmp_path, scenario, "episodes/test: the folder holds no episode folders")


def test_calibration_and_test_share_no_speaker(tmp_path, scenario):
    write_episodes(tmp_path, scenario, speaker="p1")
    write_episodes(tmp_path, scenario, split="calibration", speaker="p1", seed=1)
    _import_error(tmp_path, scenario, r"speaker\(s\) \['p1'\] appear in both test/ and "
                  "calibration/; the splits must not share speakers")


def test_a_bad_row_in_an_episode_file_names_the_file_line_and_column(tmp_path, scenario):
    write_episodes(tmp_path, scenario, intentions=("tomato",))
    path = tmp_path / "episodes" / "test" / "tomato_0" / "reach.csv"
    lines = path.read_text().splitlines()
    lines[2] = "0.1,x,0.3"
    path.write_text("\n".join(lines) + "\n")
    _import_error(tmp_path, scenario, f"{path}, line 3, column y: 'x' is not a number")


def test_csv_files_with_a_byte_order_mark_are_read(tmp_path, scenario):
    written = write_episodes(tmp_path, scenario, intentions=("tomato",))
    d = tmp_path / "episodes" / "test" / "tomato_0"
    for name in ("reach.csv", "objects.csv"):
        (d / name).write_bytes(b"\xef\xbb\xbf" + (d / name).read_bytes())
    e = data.from_folders(tmp_path, scenario).episodes
    np.testing.assert_array_equal(e.gesture.human[0], written["tomato"]["reach"])
    assert e.objects.present[0].sum() == 2


def test_an_empty_objects_file_is_refused_and_a_header_alone_is_an_empty_scene(
        tmp_path, scenario):
    write_episodes(tmp_path, scenario, intentions=("tomato",))
    path = tmp_path / "episodes" / "test" / "tomato_0" / "objects.csv"
    path.write_text("")
    _import_error(tmp_path, scenario, f"{path}: the file is empty; a scene in which no object "
                  "was detected is a file with only the header line object,x,y,z")
    path.write_text("object,x,y,z\n")
    assert not data.from_folders(tmp_path, scenario).episodes.objects.present.any()


def test_a_non_utf8_csv(tmp_path, scenario):
    write_episodes(tmp_path, scenario, intentions=("tomato",))
    path = tmp_path / "episodes" / "test" / "tomato_0" / "reach.csv"
    path.write_bytes(b"x,y,z\n0.1,0.2,\xff\n")
    _import_error(tmp_path, scenario, f"{path}: not UTF-8 text")


def test_the_import_command_names_intentions_the_recordings_lack(tmp_path, scenario, capsys):
    source = tmp_path / "mine"
    write_recordings(source, scenario, reps=2)
    for folder in ("reach", "robot"):
        for p in (source / folder).glob("board_*.csv"):
            p.unlink()
    args = ["data", "import", str(source), "--out", str(tmp_path / "d"), "--scenario",
            "kitchen"]
    assert cli.main(args) == 0
    out = capsys.readouterr().out
    assert ("gesture: no examples of ['board']; training needs every intention of the "
            "scenario") in out
    assert "keywords: no examples" not in out
