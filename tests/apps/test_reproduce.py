"""The main job end to end on the smoke config: files, schema, internal consistency."""

import json
import math

import numpy as np
import pytest

from jaxintent import cli, pipeline
from jaxintent.apps import paper
from jaxintent.fusion import subset_masks
from jaxintent.pipeline.registry import MODALITIES

pytestmark = pytest.mark.slow

SUBSET_KEYS = {"modalities", "accuracy", "entropy_mean", "entropy_var", "score_difference_mean",
               "score_difference_var", "nll", "ece", "brier", "aurc", "confusion", "per_example",
               "intervals"}
FIGURES = ("subsets.png", "entropy_per_example.png", "reliability_diagram.png",
           "risk_coverage.png", "confusion.png", "fusion_methods.png", "early_intention.png",
           "context_weights.png")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    # Through the command line, as a user runs it.
    assert cli.main(["reproduce", "--config", "smoke", "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "results.json").read_text())


def test_writes_results_report_and_figures(run):
    out, results = run
    report = (out / "report.md").read_text()
    for figure in FIGURES:
        assert (out / figure).stat().st_size > 1000, figure
        assert figure in report
    # The paper's figures stand beside ours.
    for reported in paper.ACCURACY.values():
        assert f"{reported:.2f}" in report
    assert {"jaxintent", "jax", "numpy"} <= set(results["versions"])
    assert results["timing_s"]["total"] > 0


def test_schema(run):
    _, results = run
    k = len(results["intentions"])
    n = len(results["labels"])
    assert results["modalities"] == list(MODALITIES)
    assert k == 9 and n == 2 * k  # smoke: 2 test episodes per intention
    names, _ = subset_masks(MODALITIES)
    assert [tuple(s["modalities"]) for s in results["subsets"]] == list(names)
    assert len(results["subsets"]) == 15
    for s in results["subsets"]:
        assert set(s) == SUBSET_KEYS
        assert np.shape(s["confusion"]) == (k, k)
        for field in ("entropy", "score_difference", "prediction"):
            assert len(s["per_example"][field]) == n
    assert set(results["claims"]) == set(paper.Claims._fields)
    assert set(results["fusion_methods"]) == {"clean", "speech_noise", "gaze_offset", "mixed"}
    for condition in results["fusion_methods"].values():
        assert set(condition) == {"iop", "weighted", "dirichlet", "context"}
        for scores in condition.values():
            assert {"accuracy", "nll", "ece", "aurc"} <= set(scores)
    for comparisons in results["fusion_comparisons"].values():
        assert set(comparisons) == {"weighted", "dirichlet", "context", "context_vs_weighted"}
    context = results["fusion_methods"]["mixed"]["context"]
    assert set(context["weights"]) == set(MODALITIES) == set(context["quality"])
    assert sorted(context["levels"]["names"]) == ["clean", "harsh", "noisy"]


def test_mixed_condition_takes_each_modality_from_its_own_level(run):
    """A modality that drew the clean level has its clean prediction; the objects, which no
    level degrades, always do; the degradable ones drew every level somewhere."""
    from jaxintent.data import load_outputs

    out, results = run
    clean = load_outputs(out / "outputs" / "clean-episodes.npz")
    mixed = load_outputs(out / "outputs" / "mixed-episodes.npz")
    levels = np.load(out / "outputs" / "mixed-episodes-levels.npz")["levels"]
    assert levels.shape == clean.mask.shape
    names = list(clean.modalities)
    assert (levels[:, names.index("objects")] == 0).all()
    at_clean = levels == 0
    np.testing.assert_array_equal(mixed.log_probs[at_clean], clean.log_probs[at_clean])
    np.testing.assert_array_equal(mixed.quality[at_clean], clean.quality[at_clean])
    speech = names.index("speech")
    assert not np.allclose(mixed.log_probs[~at_clean[:, speech], speech],
                           clean.log_probs[~at_clean[:, speech], speech])
    assert results["fusion_methods"]["mixed"]["context"]["levels"]["speech"] == \
        levels[:, speech].tolist()


def test_numbers_are_internally_consistent(run):
    _, results = run
    labels = np.asarray(results["labels"])
    k = len(results["intentions"])
    for s in results["subsets"]:
        name = "+".join(s["modalities"])
        ex = s["per_example"]
        correct = np.asarray(ex["prediction"]) == labels
        assert s["accuracy"] == pytest.approx(correct.mean(), abs=1e-6), name
        confusion = np.asarray(s["confusion"])
        assert confusion.sum() == len(labels)
        assert np.trace(confusion) / len(labels) == pytest.approx(s["accuracy"], abs=1e-6)
        np.testing.assert_array_equal(confusion.sum(axis=1), np.bincount(labels, minlength=k))
        h, sd = np.asarray(ex["entropy"]), np.asarray(ex["score_difference"])
        assert np.all(h >= -1e-5) and np.all(h <= math.log(k) + 1e-5), name
        assert np.all(sd >= -1e-6) and np.all(sd <= 1 + 1e-6), name
        assert s["entropy_mean"] == pytest.approx(h.mean(), rel=1e-5, abs=1e-6)
        assert s["entropy_var"] == pytest.approx(h.var(), rel=1e-4, abs=1e-6)
        assert s["score_difference_mean"] == pytest.approx(sd.mean(), rel=1e-5, abs=1e-6)
        for field in ("nll", "ece", "brier", "aurc"):
            assert np.isfinite(s[field]) and s[field] >= 0, (name, field)
        assert s["ece"] <= 1 and s["brier"] <= 2 and s["aurc"] <= 1
    # The claims are what the subset table says, not computed elsewhere.
    table = [pipeline.SubsetMetrics(
        modalities=tuple(s["modalities"]), **{f: s[f] for f in pipeline.SubsetMetrics._fields
                                               if f in s and f not in ("modalities", "intervals")},
        entropy=np.asarray(s["per_example"]["entropy"]),
        score_difference=np.asarray(s["per_example"]["score_difference"]),
        prediction=np.asarray(s["per_example"]["prediction"]),
        nll_per_example=np.asarray(s["per_example"]["nll"]), intervals={})
        for s in results["subsets"]]
    assert results["claims"] == paper.check_claims(table).to_json()
    # The fixed pool of the comparison is the all-four subset of the table.
    full = results["subsets"][-1]
    assert results["fusion_methods"]["clean"]["iop"]["accuracy"] == pytest.approx(
        full["accuracy"], abs=1e-6)


def test_the_stream_ends_where_the_batch_pipeline_does(run):
    from jaxintent.apps import early

    out, results = run
    assert list(results["early_intention"]) == ["human", "synchronous"]
    curves = results["early_intention"]["human"]
    fused = curves["by_fraction"]["fused"]
    assert curves["fractions"][-1] == 1.0 and len(fused["accuracy"]) == len(curves["fractions"])
    assert set(curves["by_fraction"]) == set(curves["by_onset"]) == {*MODALITIES, "fused"}
    # Replayed event by event, the stream's last posterior (the episode's end) is the
    # all-four fusion.
    saved = early.load_stream(out / "outputs" / "stream-episodes.npz")
    final = early.fused(saved.stream)[:, -1]
    np.testing.assert_array_equal(final.argmax(-1),
                                  results["subsets"][-1]["per_example"]["prediction"])
    for timeline in ("human", "synchronous"):
        at_end = results["early_intention"][timeline]["at_end"]
        if timeline == "human":
            assert at_end["fused"]["accuracy"][0] == pytest.approx(
                results["subsets"][-1]["accuracy"])
        for name in MODALITIES:   # and each modality's last cut is its batch prediction
            single = next(s for s in results["subsets"] if s["modalities"] == [name])
            if timeline == "human" and at_end[name]["available"][0] == 1.0:
                assert at_end[name]["accuracy"][0] == pytest.approx(single["accuracy"])
        # Three seconds before the reach began, gesture had not spoken; the scene had.
        by_onset = results["early_intention"][timeline]["by_onset"]
        assert by_onset["gesture"]["available"][0] == 0.0
        assert by_onset["objects"]["available"][0] == 1.0
    # On the synchronous timeline every stream ends with the reach: its end is the
    # episode's.
    sync = results["early_intention"]["synchronous"]
    assert sync["by_fraction"]["fused"]["accuracy"][-1] == pytest.approx(
        sync["at_end"]["fused"]["accuracy"][0])
    assert all(e is None or 0 <= e < 0.2 for e in curves["phase"]["mean_abs_error"])
    assert "## Early intention" in (out / "report.md").read_text()
    assert cli.main(["online", "replay", "--run", str(out), "--episode", "0"]) == 0


@pytest.fixture(scope="module")
def reused(run, tmp_path_factory):
    """The same job on the first run's classifiers, without learned fusion or degraded
    conditions (no classifier's input, so they do not stand in the way of the reuse)."""
    first, _ = run
    out = tmp_path_factory.mktemp("reused")
    less = ["reliability.methods=()", "reliability_conditions={}", "reliability_mixed={}"]
    assert cli.main(["reproduce", "--config", "smoke", *[a for o in less for a in ("--set", o)],
                     "--classifiers", str(first), "--out", str(out), "--overwrite",
                     "--quiet"]) == 0
    return out, json.loads((out / "results.json").read_text())


def test_reused_classifiers_give_the_results_of_training(run, reused):
    (first, trained), (again, loaded) = run, reused
    for field in ("subsets", "claims", "classifiers", "early_intention", "labels"):
        assert loaded[field] == trained[field], field
    assert loaded["fusion_methods"]["clean"]["iop"] == trained["fusion_methods"]["clean"]["iop"]
    assert trained["classifiers_from"] is None
    assert loaded["classifiers_from"] == str(first / "classifiers")
    assert f"classifiers reused from `{first / 'classifiers'}`" in \
        (again / "report.md").read_text()
    assert "load_classifiers" in loaded["timing_s"]
    assert not any(stage.startswith("fit_") for stage in loaded["timing_s"])
    assert any(stage.startswith("fit_") for stage in trained["timing_s"])
    # The reused run saved the same classifiers, the ablation's too.
    for name in ("speech.msgpack", "gesture.npz", "gaze.npz", "objects.npz",
                 "ablation-synchronous/gaze.npz"):
        assert (again / "classifiers" / name).read_bytes() == \
            (first / "classifiers" / name).read_bytes(), name


def test_the_speech_command_takes_a_run_s_keyword_spotter(run, tmp_path, capsys):
    from jaxintent import data, speech

    first, results = run
    wav = tmp_path / "s.wav"
    data.write_wav(wav, (np.random.default_rng(0).normal(0, 300, 24000)).astype(np.int16))
    assert cli.main(["speech", "predict", "--classifiers", str(first), "--json",
                     str(wav)]) == 0
    result = json.loads(capsys.readouterr().out)
    checkpoint = first / "classifiers" / "speech.msgpack"
    assert result["model"] == str(checkpoint)
    expected = np.exp(speech.predict_log_proba(speech.load(checkpoint), data.read_wav(wav)))
    assert list(result["distribution"]) == results["intentions"]
    np.testing.assert_allclose(list(result["distribution"].values()), expected, rtol=1e-6)
    assert cli.main(["speech", "predict", "--classifiers", str(tmp_path), str(wav)]) == 1
    assert "holds no saved classifiers (classifiers/classifiers.json)" in \
        capsys.readouterr().err


@pytest.mark.parametrize("argv, fields", [
    (["reproduce", "--config", "smoke", "--set", "speech.epochs=1"],
     ["modalities.speech.config.epochs: 2 → 1"]),
    (["reproduce", "--config", "smoke", "--set", "seed=3", "--set",
      "world.gaze.tracker_noise_deg=0.4"],
     ["seed: 0 → 3", "data.seed: 0 → 3", "data.world.gaze.tracker_noise_deg: 0.3 → 0.4"]),
    (["stress", "--config", "stress", "--episodes", "10"],
     ["data.world.speech.female_speakers: 2 → 9", "modalities.gesture.config.time_samples"]),
])
def test_classifiers_of_other_inputs_are_refused_by_name(run, tmp_path, capsys, argv, fields):
    first, _ = run
    code = cli.main([*argv, "--classifiers", str(first), "--out", str(tmp_path / "o"),
                     "--quiet"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "these classifiers were trained on other inputs than this run's" in err
    for field in fields:
        assert field in err, err
    assert "Leave out --classifiers" in err
