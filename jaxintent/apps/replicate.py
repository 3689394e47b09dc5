"""The main job over several seeds: means with 95 % intervals, and how many seeds agree.

Each seed regenerates the simulated world (training data, calibration and test
episodes), retrains every classifier and retests (``jaxintent.apps.reproduce.run`` with
``config.seed`` set), so the spread across seeds is the spread a new lab would see. With
``data`` (your own recordings) only training is reseeded. Writes ``seed-<s>/`` (one
complete run each), ``summary.json`` and ``summary.md``.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ml_collections import config_dict

from jaxintent import intervals
from jaxintent.apps import paper
from jaxintent.timing import Timings
from jaxintent.world.cache import WorldCache

log = logging.getLogger("jaxintent")
MEASURES = ("accuracy", "nll", "ece", "brier", "aurc", "entropy_mean", "score_difference_mean")
FUSION_MEASURES = ("accuracy", "nll", "ece", "aurc")


def run_seeds(config: config_dict.ConfigDict, out: str | Path, seeds: Sequence[int], *,
              data: str | Path | None = None, progress: bool = True,
              cache: WorldCache | None = None) -> dict[str, Any]:
    """Runs the main job once per seed and summarises; returns ``summary.json``'s contents
    (``cache``: where generated world parts are taken from and kept, as for
    :func:`jaxintent.apps.reproduce.run`)."""
    from jaxintent.apps import reproduce

    if len(seeds) < 1 or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct and at least one, got {list(seeds)}")
    out = Path(out)
    timings = Timings()
    runs = []
    for seed in seeds:
        seeded = config.copy_and_resolve_references()
        seeded.seed = int(seed)
        log.info("seed %d of %s", seed, list(seeds))
        with timings.timed(f"seed_{seed}"):
            runs.append(reproduce.run(seeded, out / f"seed-{seed}", data=data,
                                      progress=progress, cache=cache))
    result = summarise(runs)
    result["timing_s"] = timings.rounded(total=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(result, indent=1) + "\n")
    (out / "summary.md").write_text(summary_markdown(result))
    log.info("wrote %s (%.0f s)", out / "summary.json", result["timing_s"]["total"])
    return result


def summarise(runs: Sequence) -> dict[str, Any]:
    """Across-seed intervals of every subset measure, claim, fusion method and comparison.

    Args:
      runs: ``reproduce.Results`` of the same config with different seeds.
    """
    first = runs[0]
    subsets = []
    for i, s in enumerate(first.subsets):
        values = {m: [getattr(r.subsets[i], m) for r in runs] for m in MEASURES}
        subsets.append({"modalities": list(s.modalities),
                        **{m: intervals.across_seeds(v).to_json() for m, v in values.items()},
                        "per_seed": values})
    return {
        "seeds": [int(r.config["seed"]) for r in runs],
        "test_episodes_per_seed": len(first.labels),
        "modalities": list(first.modalities),
        "subsets": subsets,
        "claims": _claims(runs),
        "fusion_methods": _fusion(runs),
        "classifiers": _classifiers(runs),
        "early_intention": _early(runs),
    }


def _early(runs) -> dict[str, Any]:
    """Per timeline, each series' accuracy at each cut over the seeds (Student t), where
    every seed had a value there."""
    first = runs[0].early_intention or {}
    out = {}
    for timeline, curves in first.items():
        if not all(timeline in (r.early_intention or {}) for r in runs):
            continue
        entry: dict[str, Any] = {"fractions": list(curves.fractions),
                                 "from_onset_s": list(curves.from_onset_s)}
        for by in ("by_fraction", "by_onset", "at_end"):
            entry[by] = {}
            for series in getattr(curves, by):
                values = [getattr(r.early_intention[timeline], by)[series]["accuracy"]
                          for r in runs]
                entry[by][series] = [
                    intervals.across_seeds(column).to_json()
                    if all(v is not None for v in column) else None
                    for column in zip(*values, strict=True)]
        out[timeline] = entry
    return out


def _claims(runs) -> dict[str, Any]:
    claims = [r.claims for r in runs]
    holding = {f: sum(bool(getattr(c, f)) for c in claims) for f in paper.Claims._fields
               if isinstance(getattr(claims[0], f), bool)}
    beating = [c.combinations_more_accurate_than_every_single for c in claims]
    return {"seeds": len(runs), "seeds_where_it_holds": holding,
            "combinations_more_accurate_than_every_single": {
                "per_seed": beating, "of": claims[0].combinations,
                "paper": paper.COMBINATIONS_BETTER_THAN_EVERY_SINGLE,
                **intervals.across_seeds(beating).to_json()}}


def _fusion(runs) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for condition, methods in runs[0].fusion_methods.items():
        out[condition] = {}
        for method in methods:
            row = {m: intervals.across_seeds([r.fusion_methods[condition][method][m]
                                              for r in runs]).to_json()
                   for m in FUSION_MEASURES}
            references = {"iop": method}
            if method == "context":  # also against the static pool it means to beat
                references["weighted"] = "context_vs_weighted"
            for reference, entry in references.items():
                comparisons = [r.fusion_comparisons[condition].get(entry) for r in runs]
                if all(c is not None for c in comparisons):
                    for key in comparisons[0]:
                        row[f"{key}_vs_{reference}"] = {
                            **intervals.across_seeds([c[key].estimate
                                                      for c in comparisons]).to_json(),
                            "seeds_whose_interval_excludes_zero": sum(
                                c[key].excludes_zero for c in comparisons)}
            out[condition][method] = row
    return out


def _classifiers(runs) -> dict[str, Any]:
    speech = [r.classifiers.get("speech", {}) for r in runs]
    if not all("keyword_test_accuracy" in s for s in speech):
        return {}
    return {"speech_keyword_test_accuracy": intervals.across_seeds(
        [s["keyword_test_accuracy"] for s in speech]).to_json()}


def _iv(d: dict[str, Any], digits: int = 3) -> str:
    return f"{d['estimate']:.{digits}f} [{d['low']:.{digits}f}, {d['high']:.{digits}f}]"


def summary_markdown(summary: dict[str, Any]) -> str:
    """``summary.md``: the subset table, the claims and the fusion comparison over seeds."""
    n = len(summary["seeds"])
    lines = [
        f"# jaxintent reproduce — {n} seeds",
        "",
        f"Seeds {summary['seeds']}; each regenerates the world, retrains and retests on "
        f"{summary['test_episodes_per_seed']} test episodes. Mean over seeds with a 95 % "
        "Student-t interval [low, high].",
        "",
        "| subset | accuracy | NLL | ECE | mean entropy (nats) | mean score difference |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for s in summary["subsets"]:
        lines.append(f"| {' + '.join(s['modalities'])} | {_iv(s['accuracy'])} | "
                     f"{_iv(s['nll'])} | {_iv(s['ece'])} | {_iv(s['entropy_mean'])} | "
                     f"{_iv(s['score_difference_mean'])} |")
    claims = summary["claims"]
    beat = claims["combinations_more_accurate_than_every_single"]
    lines += ["", "## The paper's claims", ""]
    lines += [f"- {name.replace('_', ' ')}: holds in {k} of {claims['seeds']} seeds"
              for name, k in claims["seeds_where_it_holds"].items()]
    lines += [f"- combinations more accurate than every single classifier: "
              f"{beat['per_seed']} of {beat['of']} per seed, mean {_iv(beat, 1)} "
              f"(paper: {beat['paper']})", "", "## Fixed against learned fusion", "",
              "Relative NLL change against the IOP (mean over seeds of each seed's paired "
              "estimate, and in how many seeds that seed's own paired bootstrap interval "
              "excludes zero).", "",
              "| condition | method | accuracy | NLL | ECE | relative NLL change vs IOP | "
              "seeds excluding 0 |", "| --- | --- | ---: | ---: | ---: | ---: | ---: |"]
    for condition, methods in summary["fusion_methods"].items():
        for method, row in methods.items():
            rel = row.get("nll_relative_vs_iop")
            lines.append(f"| {condition} | {method} | {_iv(row['accuracy'])} | "
                         f"{_iv(row['nll'])} | {_iv(row['ece'])} | "
                         f"{'' if rel is None else _iv(rel)} | "
                         f"{'' if rel is None else rel['seeds_whose_interval_excludes_zero']} |")
            rel = row.get("nll_relative_vs_weighted")
            if rel is not None:
                lines.append(f"| {condition} | context vs weighted | | | | {_iv(rel)} | "
                             f"{rel['seeds_whose_interval_excludes_zero']} |")
    speech = summary["classifiers"].get("speech_keyword_test_accuracy")
    if speech:
        lines += ["", f"Keyword spotter on isolated words of held-out speakers: "
                      f"{_iv(speech)}."]
    lines += _early_markdown(summary.get("early_intention") or {})
    return "\n".join(lines) + "\n"


# The cuts of summary.md's early-intention table: seconds from the reach's onset, then
# fractions of the reach.
EARLY_ONSET_S = (-2.0, -1.0, -0.5, 0.0)
EARLY_FRACTIONS = (0.3, 0.5, 1.0)


def _early_markdown(early: dict[str, Any]) -> list[str]:
    if not early:
        return []
    lines = ["", "## Early intention over seeds", "",
             "Accuracy from what had been observed by each moment (a modality over the "
             "episodes where it had spoken; the fusion the streaming posterior), mean over "
             "seeds with a 95 % Student-t interval.", ""]
    heads = ([f"{t:+g} s" for t in EARLY_ONSET_S] + [f"{100 * f:.0f} %" for f in EARLY_FRACTIONS]
             + ["end"])
    lines += ["| timeline | series | " + " | ".join(heads) + " |",
              "| --- | --- |" + " ---: |" * len(heads)]
    for timeline, entry in early.items():
        for series in entry["by_onset"]:
            cells = []
            for t in EARLY_ONSET_S:
                cells.append(_iv_or_dash(entry["by_onset"][series],
                                         entry["from_onset_s"], t))
            for f in EARLY_FRACTIONS:
                cells.append(_iv_or_dash(entry["by_fraction"][series], entry["fractions"], f))
            end = entry["at_end"][series][0]
            cells.append("–" if end is None else _iv(end, 2))
            lines.append(f"| {timeline} | {series} | " + " | ".join(cells) + " |")
    return lines


def _iv_or_dash(values, cuts, cut) -> str:
    if cut not in cuts or values[cuts.index(cut)] is None:
        return "–"
    return _iv(values[cuts.index(cut)], 2)
