"""The main job's report: every figure keeps its text on the canvas, legible and apart, and
every figure has its caption.

The figures are drawn by ``jaxintent.apps.report.figures``, the function ``jaxintent
reproduce`` uses, on a synthetic evaluation of the kitchen's shape (four modalities, nine
intentions, all 15 subsets, three fusion conditions) and a gesture mixture fitted at the
smoke config's sizes; no reproduce run is needed. The checks are
``tests/plots/legibility.py``'s.
"""

from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.figure import Figure
from scipy.special import log_softmax

from jaxintent import plots
from jaxintent.apps import report
from jaxintent.pipeline import evaluate_all_subsets
from tests.plots.legibility import overlapping_labels, texts_outside

MODALITIES = ("speech", "gesture", "gaze", "objects")
INTENTIONS = ("board", "tomato", "potato", "roll", "bowl", "dressing", "coke", "towel",
              "stand_up")
FIGURES = ("subsets.png", "entropy_per_example.png", "reliability_diagram.png",
           "risk_coverage.png", "confusion.png", "fusion_methods.png", "context_weights.png",
           "early_intention.png", "gesture_primitives.png")


def _evaluation(n_per_intention: int):
    """A synthetic evaluation of all 15 subsets: speech weak, gesture strong."""
    rng = np.random.default_rng(0)
    k = len(INTENTIONS)
    labels = np.repeat(np.arange(k), n_per_intention)
    strength = np.array([0.3, 3.0, 1.0, 1.2])[None, :, None]  # per modality
    logits = rng.normal(size=(len(labels), len(MODALITIES), k)) + strength * np.eye(k)[
        labels][:, None, :]
    log_probs = log_softmax(logits, axis=-1).astype(np.float32)
    mask = np.ones((len(labels), len(MODALITIES)), bool)
    return labels, evaluate_all_subsets(log_probs, mask, labels, MODALITIES)


def _fusion_methods(rng):
    def method(weights=None):
        r = {"accuracy": float(rng.uniform(0.7, 1.0)), "nll": float(rng.uniform(0.1, 2.5)),
             "ece": float(rng.uniform(0.0, 0.2)), "aurc": float(rng.uniform(0.0, 0.05))}
        return r if weights is None else {**r, "weights": weights}

    def context(n=40):
        signals = {"speech": ("snr_db", "keyword_margin"), "gesture": ("log_likelihood",),
                   "gaze": ("missing_fraction", "spread_deg", "nearest_deg"),
                   "objects": ("detected", "in_area")}
        available = {m: rng.random(n) < 0.9 for m in MODALITIES}
        return {**method(),
                "weights": {m: [float(w) if ok else None for w, ok in
                                zip(rng.uniform(0.1, 2.0, n), available[m], strict=True)]
                            for m in MODALITIES},
                "quality": {m: {s: [float(v) if ok else None for v, ok in
                                    zip(rng.normal(size=n), available[m], strict=True)]
                                for s in signals[m]} for m in MODALITIES},
                "levels": {"names": ["clean", "harsh", "noisy"],
                           **{m: rng.integers(3, size=n).tolist() for m in MODALITIES}}}

    return {c: {"iop": method(),
                "weighted": method({m: float(rng.uniform(0.2, 1.5)) for m in MODALITIES}),
                "dirichlet": method(), "context": context()}
            for c in ("clean", "gaze_offset", "speech_noise", "mixed")}


def _early_curves(rng, timeline="human"):
    """Early-intention curves: gesture rising along the reach, the others flat."""
    from jaxintent.apps.early import BEFORE_END_S, FROM_ONSET_S, EarlyCurves
    from jaxintent.pipeline import FRACTIONS

    def series(accuracy, available=1.0):
        n = len(accuracy)
        return {"accuracy": list(accuracy), "mean_entropy": list(rng.uniform(0.2, 2.0, n)),
                "ece": list(rng.uniform(0.0, 0.2, n)), "available": [available] * n,
                "accuracy_interval": [[a - 0.05, a + 0.05] for a in accuracy]}

    def by(n):
        rise = np.linspace(0.1, 0.9, n)
        return {"speech": series(np.full(n, 0.3), 0.6), "gesture": series(rise),
                "gaze": series(np.full(n, 0.45)), "objects": series(np.full(n, 0.5)),
                "fused": series(np.maximum(rise, 0.6))}

    return EarlyCurves(timeline, FRACTIONS, FROM_ONSET_S, BEFORE_END_S, by(len(FRACTIONS)),
                       by(len(FROM_ONSET_S)), by(len(BEFORE_END_S)), by(1),
                       {"mean_abs_error": [0.02] * len(FRACTIONS)})


@pytest.fixture(scope="module")
def gesture_inputs():
    # The smoke config's gesture sizes (6 demonstrations per intention, 40 time samples),
    # built without the config loader; about 10 s.
    from jaxintent import gesture
    from jaxintent.configs import kitchen
    from jaxintent.scenario import Scenario
    from jaxintent.world import reaching

    scenario = Scenario.from_dict(kitchen.get_scenario().to_dict())
    world = reaching.default_config()
    world.demos_per_intention, world.ik_iterations = 6, 60
    model = gesture.default_config()
    model.time_samples = 40
    demos = reaching.generate_demonstrations(scenario, world, np.random.default_rng(0))
    return gesture.fit(demos, scenario, model), demos, scenario


@pytest.fixture(scope="module", params=[2, 10], ids=["smoke_size", "default_size"])
def made(request, gesture_inputs):
    """File name → drawing function, as ``report.figures`` gives them to reproduce."""
    labels, evaluation = _evaluation(request.param)
    params, demos, scenario = gesture_inputs
    results = SimpleNamespace(subsets=evaluation.metrics, all_fused=evaluation.metrics[-1],
                              labels=labels, intentions=INTENTIONS, modalities=MODALITIES,
                              fusion_methods=_fusion_methods(np.random.default_rng(1)),
                              early_intention={
                                  t: _early_curves(np.random.default_rng(2), t)
                                  for t in ("human", "synchronous")})
    return report.figures(results, evaluation, SimpleNamespace(gesture=demos,
                                                               scenario=scenario),
                          SimpleNamespace(params={"gesture": params}))


def test_report_draws_every_figure(made):
    assert tuple(made) == FIGURES
    assert set(report.CAPTIONS) == set(FIGURES)


@pytest.mark.parametrize("name", FIGURES)
def test_text_stays_inside_the_figure(made, name):
    fig = made[name]()
    assert isinstance(fig, Figure)
    assert texts_outside(fig) == []


@pytest.mark.parametrize("name", FIGURES)
def test_titles_labels_and_legends_do_not_overlap(made, name):
    assert overlapping_labels(made[name]()) == []


def test_reliability_diagram_uses_the_ece_bins_and_shows_counts(made):
    fig = made["reliability_diagram.png"]()
    assert plots.ECE_BINS == 15
    assert f"{plots.ECE_BINS} equal-width" in fig.get_suptitle()
    top, bottom = fig.axes[0], fig.axes[len(fig.axes) // 2]
    assert bottom.get_ylabel() == "episodes"
    assert all(abs(p.get_width() - 1 / plots.ECE_BINS) < 1e-9 for p in top.patches)


def test_subsets_figure_explains_its_abbreviations(made):
    fig = made["subsets.png"]()
    assert "Sp speech" in fig.axes[2].get_xlabel() and "Ob objects" in fig.axes[2].get_xlabel()
    low = [ax.get_ylim()[0] for ax in fig.axes[1:]]
    assert all(-0.1 < v <= 0 for v in low)  # the support starts at 0


def test_report_markdown_captions_every_figure():
    lines = report.figure_section(list(FIGURES))
    for f in FIGURES:
        image = lines.index(f"![{f}]({f})")
        assert lines[image + 2] == f"*{report.CAPTIONS[f]}*"


def _header_of(n_per_intention, data, reused=None):
    labels, evaluation = _evaluation(n_per_intention)
    speech = {"model": "res8-narrow", "speakers": {"test": 1}, "keyword_test_accuracy": 0.1,
              "dev_accuracy": 0.1, "best_epoch": 0, "epochs": 2}
    results = SimpleNamespace(
        labels=labels, intentions=INTENTIONS, all_fused=evaluation.metrics[-1], data=data,
        timing_s={"data": 1.0, "total": 3.0}, config={"seed": 0}, versions={"jax": "x"},
        machine={"jax_backend": "cpu", "platform": "p"}, classifiers={"speech": speech},
        classifiers_from=reused)
    return report._header(results)


def test_a_smoke_sized_report_says_first_that_its_numbers_mean_nothing():
    small = _header_of(2, {"source": "simulated kitchen"})
    assert small[2].startswith("> **A run this small measures nothing.** 18 test episodes "
                               "(2 per intention)")
    assert "the fused accuracy's 95 % interval alone spans" in small[2]
    assert not any("measures nothing" in line for line in _header_of(10, None))
    assert any("jaxintent's source repository, not in the installed package" in line
               for line in small)


def test_a_report_on_recordings_names_them_and_not_the_simulation():
    mine = _header_of(10, {"source": "recorded", "path": "data/mine"})
    text = "\n".join(mine)
    assert "on **your recordings** (`data/mine`)" in text
    assert "simulated kitchen" not in text and "results/diagnosis" not in text


def test_a_report_on_reused_classifiers_says_where_they_were_trained():
    assert not any("reused" in line for line in _header_of(10, None))
    lines = _header_of(10, None, reused="runs/default/classifiers")
    assert ("- classifiers reused from `runs/default/classifiers` (trained there on this "
            "run's inputs), not trained in this run") in lines
