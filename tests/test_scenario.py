"""Custom scenarios: validation naming the field, the error for recordings that do not cover
the scenario, the `world scenario` listing, and the smoke job on the four-intention
scenario of docs/scenarios.md."""

import json
import re
import time
from pathlib import Path

import numpy as np
import pytest

from jaxintent import cli, data, gesture, pipeline
from jaxintent.config import load_config, load_scenario
from jaxintent.configs import kitchen
from jaxintent.data.coverage import check_coverage, coverage
from jaxintent.pipeline import registry
from jaxintent.scenario import COVERAGE_FIX, Scenario
from tests.helpers import SMALLEST
from tests.test_modality import POINTING

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "scenarios.md"
SCENARIO_FILE = next(b for b in re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
                     if "def get_scenario" in b)
FOUR = ("cup", "apple", "spoon", "stand_up")


@pytest.fixture
def my_scenario(tmp_path):
    """The docs' ``my_scenario.py``, written as a user would save it."""
    path = tmp_path / "my_scenario.py"
    path.write_text(SCENARIO_FILE)
    return path


def kitchen_dict():
    """The kitchen as a manifest holds it (JSON: lists, not tuples)."""
    return json.loads(json.dumps(Scenario.from_dict(kitchen.get_scenario()).to_dict()))


def test_the_kitchen_round_trips():
    s = Scenario.from_dict(kitchen.get_scenario())
    assert Scenario.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    assert s.intention_names[-1] == "stand_up" and s.keywords[-1] == "stand"


def set_(path, value):
    def change(d):
        node = d
        *parents, leaf = path
        for p in parents:
            node = node[p]
        node[leaf] = value
    return change


def drop(path):
    def change(d):
        node = d
        *parents, leaf = path
        for p in parents:
            node = node[p]
        del node[leaf]
    return change


@pytest.mark.parametrize("change, message", [
    (set_(("intentions", 2, "location"), [0.1, 0.2]),
     r"scenario\.intentions\[2\]\.location: must be 3 finite numbers \(x, y, z in metres\), "
     r"got \(0\.1, 0\.2\)"),
    (set_(("intentions", 0, "location"), "0 0 1"), r"intentions\[0\]\.location: must be 3"),
    (set_(("intentions", 1, "location"), [0.0, float("nan"), 0.8]),
     r"intentions\[1\]\.location: must be 3 finite numbers"),
    (set_(("intentions", 1, "keyword"), ""),
     r"scenario\.intentions\[1\]\.keyword: must be a spoken word, a non-empty string, got ''"),
    (set_(("intentions", 1, "keyword"), "ice cream"),
     r"intentions\[1\]\.keyword: 'ice cream' must be one word"),
    (set_(("intentions", 3, "name"), "bread roll"),
     r"scenario\.intentions\[3\]\.name: 'bread roll' holds \[' '\]; intention names"),
    (set_(("intentions", 3, "name"), 7), r"intentions\[3\]\.name: must be a non-empty"),
    (set_(("intentions", 3, "name"), "tomato"),
     r"scenario\.intentions: names must be unique; \['tomato'\] appear more than once"),
    (set_(("intentions", 3, "keyword"), "tomato"), r"keywords must be unique; \['tomato'\]"),
    (set_(("intentions", 0, "keywords"), "board"),
     r"scenario\.intentions\[0\]: has unknown fields \['keywords'\]"),
    (drop(("intentions", 0, "location")),
     r"scenario\.intentions\[0\]: is missing fields \['location'\]"),
    (set_(("intentions", 8, "templates"), "help me {keyword} up"),
     r"intentions\[8\]\.templates: must be a list of sentences"),
    (set_(("intentions", 8, "templates"), ["help me up"]),
     r"intentions\[8\]\.templates\[0\]: sentence template 'help me up' must hold exactly one"),
    (set_(("intentions",), [{"name": "a", "keyword": "a", "location": [0, 0, 1]}]),
     r"scenario\.intentions: needs at least 2 intentions, got 1"),
    (set_(("habits",), [[0.5] * 8] * 8),
     r"scenario\.habits: must be \[9, 8\] \(a row per intention, a column per object, in the "
     r"order of scenario\.objects\), got shape \(8, 8\)"),
    (set_(("habits",), [[0.5] * 8] * 8 + [[0.5] * 7]),
     r"scenario\.habits: must be \[9, 8\].*got rows of different lengths"),
    (set_(("habits", 4, 2), 1.5),
     r"scenario\.habits\[4\]\[2\]: is a probability and must lie in \[0, 1\], got 1\.5"),
    (set_(("objects",), "bowl"), r"scenario\.objects: must be a list of object names"),
    (set_(("objects", 2), "salad bowl"), r"scenario\.objects\[2\]: 'salad bowl' holds"),
    (set_(("objects", 2), "tomato"), r"scenario\.objects: names must be unique; \['tomato'\]"),
    (set_(("unknown_words", 0), "roll"),
     r"scenario\.unknown_words: must not hold keywords, found \['roll'\]"),
    (set_(("unknown_words", 0), ""), r"scenario\.unknown_words\[0\]: must be a spoken word"),
    (set_(("sentence_templates",), []),
     r"scenario\.sentence_templates: empty, and intentions \['board', .*\] have no templates"),
    (set_(("eye_position",), [0.0, 1.2]),
     r"scenario\.eye_position: must be 3 finite numbers \(x, y, z in metres\)"),
    (set_(("working_area_center",), [0.0, 0.0, 0.0]),
     r"scenario\.working_area_center: must be 2 finite numbers \(x, y in metres\)"),
    (set_(("working_area_radius",), -0.1),
     r"scenario\.working_area_radius: must be positive \(metres\), got -0\.1"),
    (set_(("robot_yaw",), "pi"),
     r"scenario\.robot_yaw: must be a finite number \(radians\), got 'pi'"),
    (drop(("habits",)), r"scenario is missing fields \['habits'\]"),
    (set_(("robot_pose",), [0, 0, 0]), r"scenario has unknown fields \['robot_pose'\]"),
])
def test_validation_names_the_field(change, message):
    d = kitchen_dict()
    change(d)
    with pytest.raises(ValueError, match=message):
        Scenario.from_dict(d)


def test_a_config_with_a_bad_scenario_fails_to_load_naming_it():
    with pytest.raises(ValueError, match=r"config 'smoke': scenario\.habits: must be \[9, 1\]"):
        load_config("smoke", ['scenario.objects=["plate"]'])


def test_a_subset_of_the_kitchen():
    s = Scenario.from_dict(kitchen.get_scenario(intentions=["coke", "tomato"]))
    assert s.intention_names == ("coke", "tomato")
    full = Scenario.from_dict(kitchen.get_scenario())
    assert s.habits == (full.habits[6], full.habits[1]) and s.objects == full.objects
    with pytest.raises(ValueError, match=r"unknown intentions \['bread'\]; the kitchen has"):
        kitchen.get_scenario(intentions=["bread", "tomato"])


def test_scenario_files_replace_a_configs_scenario(my_scenario, tmp_path):
    config = load_config("smoke", ["scenario.table_height=0.8"], scenario=my_scenario)
    assert [i["name"] for i in config.scenario.intentions] == list(FOUR)
    assert config.scenario.table_height == 0.8  # overrides apply to the new scenario
    assert config.world.gesture.demos_per_intention == 6  # the rest is the smoke config's
    assert load_config(my_scenario).scenario.to_dict() == config.scenario.to_dict() | {
        "table_height": 0.75}
    assert len(load_scenario("kitchen").intentions) == 9
    empty = tmp_path / "empty.py"
    empty.write_text("X = 1\n")
    with pytest.raises(ValueError, match="defines neither get_scenario"):
        load_scenario(empty)
    with pytest.raises(ValueError, match="scenario 'nowhere' is neither a file nor a shipped"):
        load_scenario("nowhere")


def test_world_scenario_lists_the_names(my_scenario, capsys):
    assert cli.main(["world", "scenario", "--scenario", str(my_scenario)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"scenario of {my_scenario}: 4 intentions, 4 objects")
    assert "  plate, kettle, napkin, jam" in out
    assert re.search(r"3  stand_up\s+stand\s+-0\.40\s+0\.30\s+0\.95\s+could you help me", out)
    assert cli.main(["world", "scenario", "--config", str(my_scenario), "--json"]) == 0
    listed = Scenario.from_dict(json.loads(capsys.readouterr().out))
    assert listed.intention_names == FOUR
    assert cli.main(["world", "scenario"]) == 0  # the default config's: the kitchen
    assert "cutting_board, tomato, bowl, coke, water, sponge, glass, knife" in \
        capsys.readouterr().out


def test_world_scenario_reports_a_bad_scenario(capsys):
    assert cli.main(["world", "scenario", "--set", "scenario.working_area_radius=0.0"]) == 1
    assert capsys.readouterr().err == (
        "jaxintent world scenario: config 'default': scenario.working_area_radius: must be "
        "positive (metres), got 0.0\n")


def test_reproduce_refuses_a_scenario_beside_a_dataset(my_scenario, tmp_path, capsys):
    assert cli.main(["reproduce", "--scenario", str(my_scenario), "--data", str(tmp_path),
                     "--out", str(tmp_path / "run")]) == 1
    assert "a dataset (--data) carries its own scenario" in capsys.readouterr().err


# --- recordings that do not cover the scenario ---------------------------------------

def recorded(scenario, intentions, per_intention=5, seed=0):
    """A hand-made training set of every part for the named intentions only."""
    rng = np.random.default_rng(seed)
    labels = np.repeat([scenario.intention_index(n) for n in intentions],
                       per_intention).astype(np.int32)
    n, o = len(labels), len(scenario.objects)
    words = [scenario.keywords[i] for i in labels]
    directions = rng.normal(size=(n, 300, 3))  # more than gaze.min_valid_samples
    return data.Dataset(
        scenario=scenario,
        keywords=data.KeywordClips(
            audio=rng.integers(-3000, 3000, (n, 16000)).astype(np.int16),
            words=np.asarray(words), speakers=np.asarray([f"s{i % 3}" for i in range(n)]),
            noise=np.zeros((0, 16000), np.int16), noise_kinds=np.asarray([], str)),
        gesture=data.Reaches(human=tuple(rng.normal(size=(30, 3)) for _ in range(n)),
                             robot=tuple(rng.normal(size=(30, 7)) for _ in range(n)),
                             labels=labels),
        gaze=data.GazeRecordings(directions=directions / np.linalg.norm(
            directions, axis=-1, keepdims=True), eye=rng.normal(size=(n, 300, 3)),
            labels=labels),
        objects=data.ObjectPlacements(positions=rng.normal(size=(n, o, 3)),
                                      present=np.ones((n, o), bool), labels=labels))


KITCHEN = Scenario.from_dict(kitchen.get_scenario())
RECORDED = ("tomato", "bowl", "coke", "stand_up")
MISSING = ["board", "potato", "roll", "dressing", "towel"]


def test_the_pipeline_names_every_part_and_intention_missing_before_training():
    dataset = recorded(KITCHEN, RECORDED)
    counts = coverage(dataset)
    assert set(counts) == {"keywords", "gesture", "gaze", "objects"}
    assert counts["gesture"].tolist() == [0, 5, 0, 0, 5, 0, 5, 0, 5]
    config = load_config("smoke")
    t0 = time.perf_counter()
    with pytest.raises(ValueError) as e:
        pipeline.train(dataset, config, key=np.zeros(2, np.uint32))
    assert time.perf_counter() - t0 < 5  # raised before the keyword spotter trains
    message = str(e.value)
    assert message == (
        f"dataset: the recordings do not cover the scenario: no keyword clips "
        f"(keywords/<speaker>/<keyword>_<n>.wav) of {MISSING}; no gesture demonstrations "
        f"(reach/ and robot/ files) of {MISSING}; no gaze recordings (gaze/ files) of "
        f"{MISSING}; no object scenes (objects/ files) of {MISSING}. Every intention of the "
        f"scenario needs training examples of each modality. {COVERAGE_FIX}")
    assert "jaxintent data import DIR --scenario my_scenario.py" in COVERAGE_FIX


def test_keyword_clips_name_the_word_said():
    dataset = recorded(KITCHEN, [n for n in KITCHEN.intention_names if n != "stand_up"])
    with pytest.raises(ValueError,
                       match=r"no keyword clips .* of \[\"stand_up \(said 'stand'\)\"\]"):
        check_coverage(dataset, ["keywords"])


def test_recordings_of_the_scenarios_intentions_are_covered():
    four = Scenario.from_dict(kitchen.get_scenario(intentions=list(RECORDED)))
    check_coverage(recorded(four, RECORDED))  # no error


def test_each_fit_says_so_too():
    """The reported failure: gesture.fit on demonstrations of some intentions only."""
    dataset = recorded(KITCHEN, RECORDED)
    config = load_config("smoke")
    with pytest.raises(ValueError, match=re.escape(
            f"gesture.fit: the recordings do not cover the scenario: no gesture demonstrations "
            f"(reach/ and robot/ files) of {MISSING}.")):
        gesture.fit(dataset.gesture, KITCHEN, config.gesture)
    from jaxintent import gaze, objects, speech

    for fit, part, what in ((gaze.fit, dataset.gaze, "gaze.fit"),
                            (objects.fit, dataset.objects, "objects.fit")):
        with pytest.raises(ValueError, match=rf"{what}: the recordings do not cover the "
                           rf"scenario: no .* of \['board', 'potato'"):
            fit(part, KITCHEN, config[what.split(".")[0]], key=np.zeros(2, np.uint32))
    with pytest.raises(ValueError, match=r"keyword clips: the recordings do not cover"):
        speech.fit(dataset.keywords, KITCHEN, config.speech, key=np.zeros(2, np.uint32))


def test_one_demonstration_is_too_few():
    reaches = recorded(KITCHEN, KITCHEN.intention_names, per_intention=2).gesture
    labels = np.asarray(reaches.labels)
    first = {int(np.flatnonzero(labels == k)[0]) for k in (3, 8)}  # roll, stand_up
    keep = [i for i in range(len(labels)) if i not in first]
    reaches = data.Reaches(human=tuple(reaches.human[i] for i in keep),
                           robot=tuple(reaches.robot[i] for i in keep), labels=labels[keep])
    with pytest.raises(ValueError, match=r"at least 2 demonstrations per intention to estimate "
                       r"a covariance; only 1 of \['roll', 'stand_up'\]: record another"):
        gesture.fit(reaches, KITCHEN, load_config("smoke").gesture)


# --- the smoke job on four intentions --------------------------------------------------

@pytest.mark.slow
def test_the_smoke_job_on_four_intentions_with_a_fifth_modality(my_scenario, tmp_path):
    """What a researcher extends, both at once (one end-to-end run, for CI's time): a
    scenario of four intentions, and the fifth modality of tests/test_modality.py, which
    nothing in the library knows."""
    out = tmp_path / "run"
    args = ["reproduce", "--config", "smoke", "--scenario", str(my_scenario), "--out", str(out),
            "--quiet"]
    with registry.registered(POINTING):
        assert cli.main(args + [a for s in SMALLEST for a in ("--set", s)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["intentions"] == list(FOUR)
    assert [i["name"] for i in results["config"]["scenario"]["intentions"]] == list(FOUR)
    assert sorted(set(results["labels"])) == [0, 1, 2, 3]
    assert results["modalities"] == ["speech", "gesture", "gaze", "objects", "pointing"]
    assert len(results["subsets"]) == 31 and results["subsets"][4]["modalities"] == [
        "pointing"]
    assert results["claims"]["combinations"] == 26
    for s in results["subsets"]:
        assert np.shape(s["confusion"]) == (4, 4)
        assert np.sum(s["confusion"]) == len(results["labels"]) == 4 * 2
    assert results["subsets"][4]["accuracy"] > 1.5 / 4  # a real cue: better than chance
    outputs = data.load_outputs(out / "outputs" / "clean-episodes.npz")
    assert outputs.log_probs.shape == (8, 5, 4)  # episodes, modalities, intentions
    assert (out / "confusion.png").stat().st_size > 1000
    assert "pointing" in (out / "report.md").read_text()
