"""The committed reference results: the README renders them, and they agree with each other."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "results" / "reference"


def _script():
    spec = importlib.util.spec_from_file_location("reference", ROOT / "experiments"
                                                  / "reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


reference = _script()


def test_the_readme_shows_the_committed_reference_results():
    assert reference.main(["readme", "--check"]) == 0


def test_the_default_run_is_seed_0_of_the_multi_seed_summary():
    run = json.loads((REFERENCE / "default" / "results.json").read_text())
    summary = json.loads((REFERENCE / "default-seeds" / "summary.json").read_text())
    first = summary["seeds"].index(run["config"]["seed"])
    assert len(summary["seeds"]) >= 5
    for one, many in zip(run["subsets"], summary["subsets"], strict=True):
        assert one["modalities"] == many["modalities"]
        for measure, values in many["per_seed"].items():
            assert values[first] == pytest.approx(one[measure]), (one["modalities"], measure)


def test_the_stress_reference_chose_its_thresholds_on_held_out_episodes():
    stress = json.loads((REFERENCE / "stress" / "stress.json").read_text())
    gate = json.loads((REFERENCE / "stress" / "gate.json").read_text())
    assert "calibration episodes only" in stress["design"]["gate"]["thresholds"]
    deployed = next(r for r in stress["settings"] if r["kind"] == "deployed")
    assert gate["threshold"] == deployed["threshold"] and gate["deploy"] == "risk"
    for row in stress["risk_control"].values():
        assert row["replicates"] >= 5
        assert len(row["test_wrong_decision_rate"]) == row["replicates"]


def test_provenance_names_command_commit_and_machine():
    provenance = json.loads((REFERENCE / "provenance.json").read_text())
    for part in ("reproduce", "seeds", "stress", "large", "anticipation"):
        record = provenance[part]
        assert record["command"].startswith("jaxintent ") and len(record["commit"]) >= 40
        assert record["machine"]["cpus"] >= 1 and record["wall_time_s"] > 0


def test_the_anticipation_reference_chose_its_early_gates_on_calibration_episodes():
    stress = json.loads((REFERENCE / "anticipation" / "stress.json").read_text())
    a = stress["anticipation"]
    deployed = next(r for r in stress["settings"] if r["kind"] == "deployed")
    assert a["wait_for_the_end"]["wrong_decision_rate"] == pytest.approx(
        deployed["wrong_decision_rate"])
    for row in a["gates"].values():
        cal = row["calibration"]
        assert (cal["calibration_wrong_decision_rate"]
                <= cal["calibration_budget_wrong_decision_rate"] + 1e-12)
        assert sum(row["outcomes"].values()) == stress["episodes"]
    run = json.loads((REFERENCE / "default" / "results.json").read_text())
    curves = run["early_intention"]
    assert curves["by_fraction"]["fused"]["accuracy"][-1] == pytest.approx(
        run["subsets"][-1]["accuracy"])
