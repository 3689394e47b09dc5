"""Figures and ``report.md`` of the main job, from its typed results.

Nothing here re-reads or re-fuses: :func:`write_report` takes the run's
:class:`~jaxintent.apps.reproduce.Results` and the fused distributions it measured.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from jaxintent.apps import paper
from jaxintent.pipeline import SubsetEvaluation

SHORT = {"speech": "Sp", "gesture": "Ge", "gaze": "Ga", "objects": "Ob"}


def label(modalities) -> str:
    """Short name of a modality subset: ``Sp+Ge`` (unknown modalities by full name)."""
    return "+".join(SHORT.get(m, m) for m in modalities)


KEY = {short: full for full, short in SHORT.items()}  # the figures' legend of the short names

# One line under each figure of report.md: what to look for in it.
CAPTIONS = {
    "subsets.png": "Accuracy (with 95 % bootstrap intervals; red: the paper's values), entropy "
                   "and score difference of every subset: look for the fused subsets' higher "
                   "accuracy and their entropy boxes pressed towards 0.",
    "entropy_per_example.png": "Entropy of every test episode per subset: adding modalities "
                               "should move the dots towards 0; dots that stay high are the "
                               "episodes the fusion is unsure about.",
    "reliability_diagram.png": "Accuracy against confidence in the ECE's 15 bins, with the "
                               "episodes per bin below: bars on the diagonal are calibrated; "
                               "ignore bars that rest on one or two episodes.",
    "risk_coverage.png": "Error rate of the episodes kept when the least confident are "
                         "dropped first: a curve lower and flatter for longer means a more "
                         "useful confidence; compare the singles with the black all-modality "
                         "fusion.",
    "confusion.png": "Confusion counts of the single modalities and of all four fused (one "
                     "colour scale): look for the off-diagonal cells, the intentions each "
                     "modality mixes up, and which of them the fusion resolves.",
    "fusion_methods.png": "The IOP against learned weighted and Dirichlet fusion under clean "
                          "and degraded conditions, and the learned weight of each modality "
                          "(dashed: the IOP's 1): a degraded modality should lose weight.",
    "context_weights.png": "The context-conditioned pool's weight of each modality on every "
                           "test episode of the mixed condition against the quality signals "
                           "it was computed from, coloured by the level the episode drew "
                           "for that modality (dashed: the IOP's 1): a signal that tracks "
                           "the degradation should separate the colours, and the weight "
                           "should fall where the modality is degraded.",
    "early_intention.png": "Accuracy and entropy of each modality and of the streaming "
                           "fusion against the time from the reach's onset, and accuracy "
                           "against the time left before the reach ends, one row per "
                           "timeline (band: 95 % bootstrap interval of the fused accuracy): "
                           "where the fused curve rises early, a robot could start before "
                           "the person moves.",
    "gesture_primitives.png": "The learned reach primitives and the robot's handover paths "
                              "conditioned on wrist end points: the paths end beyond the wrist "
                              "by design (the taught handover offset, 10 cm in the default "
                              "world); the figure's caption gives the measured gaps.",
}


def figures(results, evaluation: SubsetEvaluation, dataset, classifiers
            ) -> dict[str, Callable[[], Any]]:
    """File name -> a function drawing that figure of the report (a matplotlib Figure)."""
    from jaxintent import plots

    subsets = results.subsets
    labels = np.asarray(results.labels)
    fused = evaluation.by_name()
    headline = [s for s in subsets if s.size == 1] + [results.all_fused]
    key = {short: full for short, full in KEY.items() if full in results.modalities}

    def accuracy_intervals():
        found = [s.intervals.get("accuracy") for s in subsets]
        return None if any(i is None for i in found) else [(i.low, i.high) for i in found]

    made = {
        "subsets.png": lambda: plots.subsets(
            [label(s.modalities) for s in subsets], [s.accuracy for s in subsets],
            [s.entropy for s in subsets], [s.score_difference for s in subsets],
            num_intentions=len(results.intentions),
            paper_accuracy={label(m): a for m, a in paper.ACCURACY.items()},
            accuracy_interval=accuracy_intervals(), abbreviations=key),
        "entropy_per_example.png": lambda: plots.entropy_per_example(
            {anchor: [(label(s.modalities), s.entropy) for s in subsets
                      if anchor in s.modalities]
             for anchor in ("speech", "gesture") if anchor in results.modalities},
            labels, results.intentions, abbreviations=key),
        "reliability_diagram.png": lambda: plots.reliability_diagrams(
            [(label(s.modalities), np.asarray(fused[s.modalities]), s.ece) for s in headline],
            labels, num_bins=plots.ECE_BINS, abbreviations=key),
        "risk_coverage.png": lambda: plots.risk_coverage(
            [(label(s.modalities), np.asarray(fused[s.modalities]), s.aurc, s.size)
             for s in subsets], labels, abbreviations=key),
        "confusion.png": lambda: plots.confusions(
            [(label(s.modalities), s.confusion, s.accuracy) for s in headline],
            results.intentions, abbreviations=key),
        "fusion_methods.png": lambda: plots.fusion_methods(results.fusion_methods,
                                                           abbreviations=key),
    }
    context = results.fusion_methods.get("mixed", {}).get("context")
    if context is not None and any(context["quality"].values()):
        levels = context.get("levels", {})
        made["context_weights.png"] = lambda: plots.context_weights(
            context, {m: v for m, v in levels.items() if m != "names"} or None,
            levels.get("names", ()))
    if results.early_intention:
        made["early_intention.png"] = lambda: plots.early_intention(
            {name: c.to_json() for name, c in results.early_intention.items()})
    if "gesture" in classifiers.params:
        made["gesture_primitives.png"] = lambda: plots.gesture_primitives(
            classifiers.params["gesture"], dataset.gesture, dataset.scenario)
    return made


def write_report(results, evaluation: SubsetEvaluation, dataset, classifiers, out: Path):
    """Writes every figure and ``report.md`` into ``out``."""
    from jaxintent import plots

    out = Path(out)
    made = figures(results, evaluation, dataset, classifiers)
    for name, draw in made.items():
        plots.save(draw(), out / name)
    (out / "report.md").write_text(report_markdown(results, list(made)))


def _speech_line(speech: dict[str, Any], source: str) -> list[str]:
    """The keyword spotter's own accuracy (isolated words and sentence windows), beside
    its sentence accuracy, and where the gap between them was measured."""
    if "keyword_test_accuracy" not in speech:
        return []
    windows = speech.get("sentence_window_test_accuracy")
    pooling = speech.get("pool_temperature", 0.0)
    return [f"- keyword spotter {speech['model']}: accuracy on isolated words of "
            f"{speech['speakers']['test']} held-out speakers "
            f"{speech['keyword_test_accuracy']:.3f}"
            + (f", on windows cut from their sentences {windows:.3f}"
               if windows is not None else "")
            + f" (dev {speech['dev_accuracy']:.3f}, best epoch {speech['best_epoch'] + 1} of "
            f"{speech['epochs']}); the table's speech row is per command sentence, each "
            "intention scored by "
            + ("its keyword's best window" if not pooling
               else f"the soft maximum (τ = {pooling:g}) over its keyword's windows"),
            *([] if source == "recorded" else [
                "- where sentence accuracy is lost on the simulated kitchen (voices, carrier "
                "words, noise, window hop) is measured in jaxintent's source repository, not "
                "in the installed package: `results/diagnosis/speech` "
                "(`experiments/speech_diagnosis.py`), and each training lever on validation "
                "and test sentences in `results/diagnosis/speech/study` "
                "(`experiments/speech_study.py`)"])]


# Fewer test episodes per intention than this: a run that shows the pipeline works, no more.
SMALL_RUN = 5


def _header(results) -> list[str]:
    stages = {k: v for k, v in results.timing_s.items() if k not in ("total", "report")}
    data = results.data or {"source": "simulated kitchen"}
    if data["source"] == "recorded":
        about = (f"This run repeats their evaluation on **your recordings** (`{data['path']}`)"
                 ": every number below describes them.")
    else:
        about = ("This run repeats their evaluation on jaxintent's **simulated kitchen**: "
                 "the numbers below describe the simulation, not the original recordings, "
                 "and the world was not tuned towards the paper's figures.")
    return [
        "# jaxintent reproduce — report",
        "",
        *_small_run(results),
        "Trick et al. (IROS 2019) recognised nine intentions from speech, gestures, gaze and "
        "scene objects and fused them with the Independent Opinion Pool. " + about,
        "",
        f"- config seed {results.config.get('seed')}; {len(results.labels)} test "
        f"episodes, {len(results.intentions)} intentions",
        f"- wall time before this report: {sum(stages.values()):.0f} s ("
        + ", ".join(f"{k} {v:.1f} s" for k, v in stages.items()) + ")",
        f"- jax {results.versions.get('jax')} on {results.machine['jax_backend']}, "
        f"{results.machine['platform']}",
        *_speech_line(results.classifiers.get("speech") or {}, data["source"]),
        *([] if results.classifiers_from is None else [
            f"- classifiers reused from `{results.classifiers_from}` (trained there on this "
            "run's inputs), not trained in this run"]),
    ]


def _small_run(results) -> list[str]:
    """A warning first, where the test set is too small for its numbers to mean anything
    (the smoke config's 2 episodes per intention)."""
    n, k = len(results.labels), len(results.intentions)
    if n >= SMALL_RUN * k:
        return []
    ci = results.all_fused.intervals.get("accuracy")
    width = "" if ci is None else (
        f"; the fused accuracy's 95 % interval alone spans {ci.low:.2f} to {ci.high:.2f}")
    return [f"> **A run this small measures nothing.** {n} test episodes ({n / k:.2g} per "
            f"intention) and classifiers trained on this little data show that the pipeline "
            f"runs end to end, not how well any part of it works{width}. Claims that do not "
            "hold and low accuracies are expected here; run the default config (or more "
            "episodes of your own) for numbers that mean something.", ""]


def _subset_table(results) -> list[str]:
    k = len(results.intentions)
    lines = [
        f"## All {len(results.subsets)} modality subsets (test episodes)",
        "",
        f"Entropy in nats (max log {k} = {np.log(k):.3f}); variances over episodes; "
        "[brackets]: 95 % percentile-bootstrap interval over the test episodes. *Paper* is "
        "the accuracy Trick et al. report, where they report one.",
        "",
        "| subset | accuracy | 95 % interval | paper | entropy mean (var) | score diff. mean "
        "(var) | NLL | ECE | Brier | AURC |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for s in results.subsets:
        reported = paper.ACCURACY.get(s.modalities)
        ci = s.intervals.get("accuracy")
        lines.append(
            f"| {' + '.join(s.modalities)} | {s.accuracy:.3f} | "
            f"{'' if ci is None else f'[{ci.low:.3f}, {ci.high:.3f}]'} | "
            f"{'' if reported is None else f'{reported:.2f}'} | "
            f"{s.entropy_mean:.3f} ({s.entropy_var:.3f}) | "
            f"{s.score_difference_mean:.3f} ({s.score_difference_var:.3f}) | "
            f"{s.nll:.3f} | {s.ece:.3f} | {s.brier:.3f} | {s.aurc:.3f} |")
    return lines


def _claims(claims: paper.Claims) -> list[str]:
    def yes(b):
        return "**holds**" if b else "**does not hold**"

    violations = claims.less_uncertain_violations
    return [
        "## The paper's qualitative claims, in this run",
        "",
        "- (a) all modalities fused are at least as accurate as every single classifier: "
        f"{yes(claims.all_fused_at_least_as_accurate_as_every_single)}.",
        "- (b) all modalities fused have the lowest mean entropy and the highest mean score "
        f"difference of all subsets: {yes(claims.all_fused_least_uncertain)}.",
        "- (c) multi-modality combinations more accurate than every single classifier: "
        f"**{claims.combinations_more_accurate_than_every_single} of {claims.combinations}** "
        f"(paper: {paper.COMBINATIONS_BETTER_THAN_EVERY_SINGLE} of 11).",
        "- (d) every combination has a lower mean entropy than each of its members: "
        f"{yes(claims.every_combination_less_uncertain_than_its_members)}"
        + (f" (violated by {', '.join(violations)})." if violations else "."),
    ]


def _fusion_comparisons(comparisons: dict[str, dict[str, dict[str, Any]]]) -> list[str]:
    if not comparisons:
        return []
    lines = [
        "",
        "Learned fusion against the IOP on the same test episodes: mean per-episode "
        "difference (learned − IOP; for *context − weighted*, the context-conditioned pool "
        "against the static weighted pool) with a 95 % paired bootstrap interval; "
        "*excludes 0* says whether the interval lies on one side of zero.",
        "",
        "| condition | method | NLL change | relative NLL change | accuracy change |",
        "| --- | --- | ---: | ---: | ---: |",
    ]

    def cell(iv):
        return f"{iv.estimate:+.3f} [{iv.low:+.3f}, {iv.high:+.3f}]" + (
            " (excludes 0)" if iv.excludes_zero else "")

    for condition, methods in comparisons.items():
        for method, d in methods.items():
            method = "context − weighted" if method == "context_vs_weighted" else method
            lines.append(f"| {condition} | {method} | {cell(d['nll_difference'])} | "
                         f"{cell(d['nll_relative'])} | {cell(d['accuracy_difference'])} |")
    return lines


def _fusion_methods(fusion_methods: dict[str, dict[str, Any]]) -> list[str]:
    from jaxintent.reliability import registry

    methods = dict.fromkeys(m for by_method in fusion_methods.values() for m in by_method)
    described = "; ".join(f"{m}: {registry.get(m).description}" if m in registry.names()
                          else m for m in methods)
    lines = [
        "## Fixed against learned fusion",
        "",
        f"{described}. Every learned model is fitted on the calibration episodes, its "
        "prior's scale chosen by cross-validation there with the IOP as the tightest "
        "candidate (*prior* below; *IOP* where the IOP won, so the IOP was deployed); the "
        "context-conditioned pool's quality signals are the estimated SNR and keyword "
        "margin; missing gaze samples, ray spread and angle to the nearest target; the "
        "reach end point's likelihood; objects detected and in the area. Degraded "
        "conditions corrupt calibration and test episodes alike; in *mixed*, every episode "
        "draws clean, noisy or harsh for each modality on its own. *Calibration NLL* is "
        "in-sample, *held-out* the chosen candidate's cross-validated NLL: a gap between "
        "them is overfitting that the test NLL will show.",
        "",
        "| condition | method | accuracy | NLL | ECE | AURC | prior | calibration NLL | "
        "held-out NLL |",
        "| --- | --- | ---: | ---: | ---: | ---: | --- | ---: | ---: |",
    ]
    fallbacks = []
    for condition, by_method in fusion_methods.items():
        for method, r in by_method.items():
            selection = r.get("selection") or {}
            cells = ["", "", ""]
            if "held_out_nll" in selection:
                chosen = ("IOP" if selection["falls_back_to_iop"]
                          else f"{selection['parameter']} = {selection['chosen']:g}")
                cells = [chosen, f"{selection['calibration_nll']:.3f}",
                         f"{selection['held_out_nll_chosen']:.3f}"]
                if selection["falls_back_to_iop"]:
                    fallbacks.append(f"{method} ({condition})")
            lines.append(f"| {condition} | {method} | {r['accuracy']:.3f} | {r['nll']:.3f} | "
                         f"{r['ece']:.3f} | {r['aurc']:.3f} | " + " | ".join(cells) + " |")
    if fallbacks:
        lines += ["", "Fell back to the IOP (held-out calibration episodes said no learned "
                  "departure beats it, so the IOP's parameters were deployed and its test "
                  "figures are the IOP's): " + ", ".join(fallbacks) + "."]
    return lines


# The times from the reach's onset that the report's tables show (s).
EARLY_TABLE_ONSET_S = (-3.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0)


def early_table(curves: dict[str, Any], *, by: str = "by_fraction",
                align_right: bool = False) -> list[str]:
    """Markdown rows of the early-intention accuracy (one timeline's entry of
    ``results.json``'s ``early_intention``) per fraction of the reach observed
    (``by="by_fraction"``) or per second from the reach's onset (``"by_onset"``, at
    :data:`EARLY_TABLE_ONSET_S`): one row per modality, its share available at the first
    column in brackets, and the fusion; ``align_right`` right-aligns the numbers (the
    README's table)."""
    if by == "by_fraction":
        columns = list(range(len(curves["fractions"])))
        heads = [f"{100 * f:.0f} %" for f in curves["fractions"]]
    else:
        times = curves["from_onset_s"]
        columns = [times.index(t) for t in EARLY_TABLE_ONSET_S if t in times]
        heads = [f"{times[i]:+g} s" for i in columns]
    separator = " ---: |" if align_right else "---|"
    lines = ["| | " + " | ".join(heads) + " |",
             ("| --- |" if align_right else "|---|") + separator * len(columns)]
    for name, series in curves[by].items():
        lines.append(f"| {name} ({100 * series['available'][columns[0]]:.0f} %) | "
                     + " | ".join(_cell(series["accuracy"][i]) for i in columns) + " |")
    return lines


def _cell(x) -> str:
    return "–" if x is None else f"{x:.2f}"


def _early(timelines) -> list[str]:
    """The early-intention section: accuracy before and while the person reaches, on the
    run's timeline and beside it on the other one."""
    if not timelines:
        return []
    lines = ["## Early intention: before and while the person reaches", "",
             "Accuracy from what had been observed by each moment (test episodes; a "
             "modality over the episodes where it had spoken, its share in brackets at the "
             "first column; the fusion is the streaming posterior over all episodes), "
             "against the time from the reach's onset and the fraction of the reach "
             "observed. On the *human* timeline gaze and speech lead the hand as people's "
             "do (jaxintent.world.timeline); on the *synchronous* one every recording ends "
             "with the reach; *recorded*: your own episodes' clock."]
    for name, curves in timelines.items():
        d = curves.to_json()
        fused_end = d["at_end"]["fused"]["accuracy"][0]
        lines += ["", f"### {name} timeline", "", "Seconds from the reach's onset:", "",
                  *early_table(d, by="by_onset"), "", "Fraction of the reach observed:", "",
                  *early_table(d), "",
                  f"Once every stream has ended (the batch pipeline): fused accuracy "
                  f"{_cell(fused_end)}."]
        phase = d["phase"]["mean_abs_error"]
        lines += ["", "Gesture phase estimate, mean absolute error against the simulator's "
                  "true phase: " + ", ".join(f"{100 * f:.0f} %: {_cell(e)}"
                                            for f, e in zip(d["fractions"], phase, strict=True)
                                            if e is not None) + "."]
    return [*lines, ""]


def report_markdown(results, figure_files: list[str]) -> str:
    """The report: measured table beside the paper's figures, the claims, fusion methods."""
    lines = [*_header(results), "", *_subset_table(results), "", *_claims(results.claims),
             "", *_fusion_methods(results.fusion_methods),
             *_fusion_comparisons(results.fusion_comparisons), "",
             *_early(results.early_intention), *figure_section(figure_files)]
    return "\n".join(lines) + "\n"


def figure_section(figure_files: list[str]) -> list[str]:
    """The report's figures, each with its one-line caption (:data:`CAPTIONS`) under it."""
    lines = ["## Figures"]
    for f in figure_files:
        lines += ["", f"![{f}]({f})"]
        if f in CAPTIONS:
            lines += ["", f"*{CAPTIONS[f]}*"]
    return lines
