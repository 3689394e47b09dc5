"""``jaxintent fuse FILE``: fuse your own classifiers' distributions from a CSV or JSON file."""

from __future__ import annotations

import argparse
import json
import re
import sys
from typing import Any

import numpy as np

from jaxintent.commands import _distribution
from jaxintent.data import tables
from jaxintent.data.outputs import OutputNames


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = ("Fuse per-modality intention distributions by the Independent "
                          "Opinion Pool and print the result." + "\n\n"
                          + _plain(tables.__doc__.split("\n\n", 1)[1]))
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("file", help="a .csv or .json file: one row per modality, one column "
                        "per intention (or a CSV of classifier outputs, with --episode)")
    parser.add_argument("--episode", default=None, metavar="ID",
                        help="the episode to fuse from a CSV of classifier outputs (one row "
                        "per episode and modality, as jaxintent evaluate reads)")
    parser.add_argument("--log", action="store_true",
                        help="the file holds log-probabilities, not probabilities")
    parser.add_argument("--weights", default=None, metavar="M=W,...",
                        help="reliability weights per modality, e.g. speech=0.5,gesture=1 "
                        "(unnamed modalities keep weight 1)")
    parser.add_argument("--params", default=None, metavar="PARAMS.json",
                        help="fuse with learned reliability parameters written by "
                        "'jaxintent reliability fit' instead of the Independent Opinion Pool "
                        "(the file's modalities must be among the parameters', its "
                        "intentions the same)")
    parser.add_argument("--quality", default=None, metavar="M.SIGNAL=V,...",
                        help="each modality's quality signals, for a context-conditioned "
                        "--params file, e.g. speech.snr_db=3,speech.keyword_margin=0.2 (every "
                        "signal the file names for the table's modalities)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def run(args: argparse.Namespace) -> int:
    import jax.numpy as jnp

    from jaxintent.fusion import fuse
    from jaxintent.validation import validate_weights

    try:
        modalities, intentions, values = tables.read_distribution_table(
            args.file, log=args.log, episode=args.episode)
        weights = parse_weights(args.weights, modalities)
        if weights is not None:
            validate_weights(weights, len(modalities), name="--weights")
        if args.params is not None and weights is not None:
            raise ValueError("--weights and --params exclude each other")
        if args.quality is not None and args.params is None:
            raise ValueError("--quality needs a context-conditioned --params file")
        with np.errstate(divide="ignore"):
            log_probs = values if args.log else np.log(values)
        if args.params is None:
            fused = fuse(jnp.asarray(log_probs, jnp.float32),
                         weights=None if weights is None else jnp.asarray(weights, jnp.float32))
            fusion = {"method": "iop" if weights is None else "weighted", "params": None,
                      "description": None, "weights": None if weights is None
                      else dict(zip(modalities, weights.tolist(), strict=True))}
        else:
            fused, fusion = _fuse_learned(args.params, modalities, intentions, log_probs,
                                          args.quality, table=args.file)
    except ValueError as e:
        print(f"jaxintent fuse: {e}", file=sys.stderr)
        return 1
    result = {"modalities": list(modalities), "fusion": fusion,
              **_distribution.summarise(intentions, fused, key="fused")}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"fused {len(modalities)} modalit{'y' if len(modalities) == 1 else 'ies'}: "
          f"{', '.join(modalities)}")
    if fusion["method"] != "iop":
        print(_describe(fusion))
    print("\n".join(_distribution.lines(result, key="fused")))
    return 0


def _plain(doc: str) -> str:
    """A docstring as terminal text: reST literals (double backquotes, a closing "::")
    without their markup."""
    return re.sub(r"::$", ":", re.sub(r"``(.+?)``", r"\1", doc), flags=re.MULTILINE)


def _describe(fusion: dict) -> str:
    """One line saying which reliability weighting was applied (the IOP needs none)."""
    weights = fusion["weights"]
    named = (", ".join(f"{m}={w:.4g}" for m, w in weights.items())
             if isinstance(weights, dict) else None)
    if fusion["params"] is None:
        return f"weights applied (--weights): {named}"
    line = (f"learned reliability applied (--params {fusion['params']}, "
            f"{fusion['description']})")
    if named is not None:
        line += f": weights {named}"
    if fusion["left_out"]:
        line += f"; not in the file, so left out: {', '.join(fusion['left_out'])}"
    if fusion.get("quality"):
        line += "; quality " + ", ".join(f"{m}.{s}={v:g}" for m, signals in
                                         fusion["quality"].items() for s, v in signals.items())
    return line


def _fuse_learned(path: str, modalities, intentions, log_probs: np.ndarray,
                  quality: str | None = None, *, table: str = "the table"):
    """Fuses the table with a parameter file of ``jaxintent reliability fit``: the table's
    rows go to their modalities' places, modalities the table lacks are masked; a model
    that reads quality signals takes each modality's signals from ``quality``
    (``--quality``; signals of modalities the table lacks are not needed, and unused).
    ``table`` names the table's file in messages.

    Returns:
      ``(fused, fusion)``: [K] fused log-probabilities and what was applied (method, the
      file, each of the table's modalities' effective weight where the model has one).
    """
    import jax.numpy as jnp

    from jaxintent import reliability

    try:
        loaded = reliability.load(path)
    except ValueError as e:
        raise ValueError(f"--params {e}") from None
    if loaded.names is None:  # save() always writes them; a hand-made file may not
        raise ValueError(f"--params {path}: names no modalities and intentions")
    known = list(loaded.names.modalities)
    unknown = [m for m in modalities if m not in known]
    if unknown:
        raise ValueError(f"{table} has rows for modalities that the parameters of --params "
                         f"{path} do not know: {unknown} (the table's modalities: "
                         f"{list(modalities)}; the parameters': {known})")
    if sorted(loaded.names.intentions) != sorted(intentions):
        theirs = list(loaded.names.intentions)
        raise ValueError(f"{table} and --params {path} disagree on the intentions: the table "
                         f"has {len(intentions)}, {list(intentions)}; the parameters "
                         f"{len(theirs)}, {theirs} (fuse with parameters fitted on outputs "
                         "over the table's intentions)")
    fusion = reliability.load(path, OutputNames(tuple(known), tuple(intentions)))
    full = np.zeros((len(known), len(intentions)), np.float32)
    mask = np.zeros(len(known), bool)
    for row, m in zip(log_probs, modalities, strict=True):
        full[known.index(m)], mask[known.index(m)] = row, True
    signals = None
    used: dict[str, dict[str, float]] = {}
    if fusion.model.needs_quality:
        per_modality = dict(zip(known, map(list, loaded.names.quality), strict=True))
        width = max(map(len, per_modality.values()), default=0)
        table_signals, used = parse_quality(quality, modalities, per_modality, width)
        signals = jnp.asarray(table_signals[[modalities.index(m) if m in modalities else 0
                                             for m in known]])
    elif quality is not None:
        raise ValueError(f"--quality: the {fusion.name!r} model of --params {path} reads no "
                         "quality signals")
    weights = fusion.weights(signals)
    applied: dict[str, Any] = {"method": fusion.name, "description": fusion.model.description,
               "params": str(path),
               "weights": None if weights is None else
               {m: float(np.asarray(weights)[known.index(m)]) for m in modalities},
               "left_out": [m for m in known if m not in modalities]}
    if fusion.model.needs_quality:
        applied["quality"] = used
    return fusion.fuse(jnp.asarray(full), jnp.asarray(mask), signals), applied


def parse_quality(text: str | None, modalities, names: dict[str, list[str]], width: int
                  ) -> tuple[np.ndarray, dict[str, dict[str, float]]]:
    """``--quality speech.snr_db=3,...`` as [M, Q] signals of the table's modalities in the
    file's column order (``names``: each modality of the parameters → its signals).

    Every signal of the table's modalities is needed; those of modalities the parameters
    know but the table lacks are accepted and unused (the modality is left out). Returns
    the signals and the values used, modality → signal → value.
    """
    if text is None:
        raise ValueError("--params holds a context-conditioned pool, whose weights come "
                         "from quality signals: pass them with --quality, e.g. "
                         + ",".join(f"{m}.{s}=..." for m in modalities for s in names.get(m, [])))
    out = np.full((len(modalities), width), np.nan)
    for item in text.split(","):
        key, sep, value = item.partition("=")
        modality, dot, signal = key.strip().partition(".")
        if not sep or not dot or signal not in names.get(modality, []):
            raise ValueError(f"--quality: {item!r} must be MODALITY.SIGNAL=VALUE with a "
                             f"signal the parameters know: {names}")
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"--quality: {item!r}: {value!r} is not a number") from None
        if modality in modalities:
            out[modalities.index(modality), names[modality].index(signal)] = number
    for i, m in enumerate(modalities):
        missing = [s for c, s in enumerate(names.get(m, [])) if not np.isfinite(out[i, c])]
        if missing:
            named = ", ".join(f"{m}.{s}" for s in missing)
            raise ValueError(f"--quality: no finite value for {named}")
    used = {m: {s: float(out[i, c]) for c, s in enumerate(names.get(m, []))}
            for i, m in enumerate(modalities) if names.get(m)}
    return np.nan_to_num(out, nan=0.0).astype(np.float32), used


def parse_weights(text: str | None, modalities: tuple[str, ...]) -> np.ndarray | None:
    if text is None:
        return None
    weights = np.ones(len(modalities))
    for item in text.split(","):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in modalities:
            raise ValueError(f"--weights: {item!r} must be MODALITY=WEIGHT with a modality of "
                             f"the file {list(modalities)}")
        try:
            weights[modalities.index(name)] = w = float(value)
        except ValueError:
            raise ValueError(f"--weights: {item!r}: {value!r} is not a number") from None
        if not (np.isfinite(w) and w >= 0):
            raise ValueError(f"--weights: weights must be finite and ≥ 0; {w:.4g} for "
                             f"{name!r}")
    return weights
