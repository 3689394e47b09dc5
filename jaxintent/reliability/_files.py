"""Fitted parameters on disk: JSON named by modality and intention."""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from jaxintent.reliability._config import METHODS
from jaxintent.reliability._params import ContextPoolParams, DirichletParams, WeightedPoolParams

Params = WeightedPoolParams | DirichletParams | ContextPoolParams


def params_to_dict(params: Params, modalities: Sequence[str], intentions: Sequence[str], *,
                   quality_names: Sequence[Sequence[str]] | None = None) -> dict:
    """The constrained parameters, named: the body of a parameter file (see ``save_params``).

    ``quality_names`` (the signal names of each modality, in column order) is required for
    ``ContextPoolParams`` and ignored otherwise; a modality's columns past its names are
    padding, left out, and must have a zero slope.
    """
    modalities, intentions = list(modalities), list(intentions)
    if isinstance(params, ContextPoolParams):
        return _context_to_dict(params, modalities, intentions, quality_names)
    if isinstance(params, WeightedPoolParams):
        w = np.asarray(params.weights, np.float64)
        weights = ({m: float(v) for m, v in zip(modalities, w, strict=True)} if w.ndim == 1
                   else {m: dict(zip(intentions, row.tolist(), strict=True))
                         for m, row in zip(modalities, w, strict=True)})
        return {"method": "weighted", "modalities": modalities, "intentions": intentions,
                "weights": weights, "temperature": float(params.temperature)}
    alpha = np.asarray(params.alpha, np.float64)
    return {"method": "dirichlet", "modalities": modalities, "intentions": intentions,
            "prior": dict(zip(intentions, np.exp(params.log_prior).tolist(), strict=True)),
            "alpha": {m: {y: dict(zip(intentions, row.tolist(), strict=True))
                          for y, row in zip(intentions, a, strict=True)}
                      for m, a in zip(modalities, alpha, strict=True)}}


def _context_to_dict(params: ContextPoolParams, modalities: list[str], intentions: list[str],
                     quality_names) -> dict:
    kernel, center, scale = (np.asarray(x, np.float64)
                             for x in (params.kernel, params.center, params.scale))
    m, q = kernel.shape
    if len(modalities) != m:
        raise ValueError(f"params_to_dict: {len(modalities)} modality names for {m} modalities")
    if quality_names is None or isinstance(quality_names, str) or len(quality_names) != m:
        raise ValueError("params_to_dict: context-conditioned parameters need quality_names, "
                         f"one list of signal names per modality ({m}), got {quality_names!r}")
    names = [[str(n) for n in row] for row in quality_names]
    if any(len(row) > q or len(set(row)) != len(row) for row in names):
        raise ValueError(f"params_to_dict: quality_names must name at most Q = {q} distinct "
                         f"signals per modality, got {names}")
    for i, row in enumerate(names):
        # Columns past a modality's names are padding, left out of the file: only a zero
        # slope (what a fit gives a column that is always 0) makes that lossless.
        if np.any(kernel[i, len(row):] != 0):
            raise ValueError(f"params_to_dict: modality {modalities[i]!r} has a non-zero "
                             f"slope in a column past its {len(row)} signal names {row}")

    def named(values):
        return {mod: dict(zip(row, values[i, :len(row)].tolist(), strict=True))
                for i, (mod, row) in enumerate(zip(modalities, names, strict=True))}

    return {"method": "context", "modalities": modalities, "intentions": intentions,
            "quality": dict(zip(modalities, names, strict=True)),
            "bias": dict(zip(modalities, np.asarray(params.raw_bias, np.float64).tolist(),
                             strict=True)),
            "kernel": named(kernel), "center": named(center), "scale": named(scale)}


def save_params(params: Params, path: str | Path, *, modalities: Sequence[str],
                intentions: Sequence[str], fit: Mapping | None = None,
                quality_names: Sequence[Sequence[str]] | None = None) -> Path:
    """Writes fitted parameters as JSON, named by modality and intention.

    Weighted pool: ``{"method": "weighted", "modalities", "intentions", "weights":
    {modality: w} (or {modality: {intention: w}}), "temperature"}``. Dirichlet model:
    ``{"method": "dirichlet", "modalities", "intentions", "prior": {intention: p},
    "alpha": {modality: {true intention: {intention: α}}}}``. Context-conditioned pool
    (``quality_names``: each modality's signal names in column order, required):
    ``{"method": "context", "modalities", "intentions", "quality": {modality: [signal]},
    "bias": {modality: b}, "kernel": {modality: {signal: a}}, "center": …, "scale": …}``
    (center and scale named like kernel), the weight being ``positive(b + Σ a (q −
    center) / scale)``. ``fit`` (optional) is stored under ``"fit"`` as a record of how the
    parameters came to be.
    """
    record = params_to_dict(params, modalities, intentions, quality_names=quality_names)
    if fit is not None:
        record["fit"] = dict(fit)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2) + "\n")
    return path


def load_params(path: str | Path, *, modalities: Sequence[str], intentions: Sequence[str],
                quality_names: Sequence[Sequence[str]] | None = None) -> Params:
    """Reads a parameter file of ``save_params`` in the caller's modality/intention order.

    >>> params = load_params("runs/x/reliability.json",          # doctest: +SKIP
    ...                      modalities=ji.MODALITIES, intentions=scenario.intention_names)
    >>> fused = fuse_learned(params, log_probs, mask)            # doctest: +SKIP

    Args:
      path: the JSON file.
      modalities, intentions: the order of the M and K axes of the arrays the parameters
        will be used with; the file must name the same sets (in any order).
      quality_names: for a context-conditioned pool, the signal names of each modality in
        the order of the Q axis of the caller's quality array; the file must name the same
        signals per modality (in any order), and the parameters are padded to the longest
        list. ``None``: the file's order, padded to its longest list. Ignored for the other
        models.

    Returns:
      ``WeightedPoolParams``, ``DirichletParams`` or ``ContextPoolParams``, as the file's
      ``"method"`` says.

    Raises:
      ValueError: naming the file and the entry at fault.
    """
    path = Path(path)
    try:
        record = json.loads(path.read_text())
    except OSError as e:
        raise ValueError(f"{path}: cannot read ({e.strerror})") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(record, dict) or record.get("method") not in METHODS:
        raise ValueError(f"{path}: expected an object with \"method\" one of {METHODS}")
    modalities, intentions = [str(m) for m in modalities], [str(i) for i in intentions]
    for field, wanted in (("modalities", modalities), ("intentions", intentions)):
        if sorted(map(str, record.get(field, []))) != sorted(wanted):
            raise ValueError(f"{path}: \"{field}\" must name {wanted} (in any order), got "
                             f"{record.get(field)}")
    table = functools.partial(_table, path)
    try:
        if record["method"] == "context":
            return _load_context(path, record, modalities, quality_names)
        if record["method"] == "weighted":
            raw = record["weights"]
            per_intention = isinstance(next(iter(raw.values()), None), dict)
            names = [modalities, intentions] if per_intention else [modalities]
            weights = table(raw, names, '"weights"')
            temperature = float(record.get("temperature", 1.0))
            if not (np.isfinite(weights).all() and (weights >= 0).all() and temperature > 0):
                raise ValueError(f"{path}: weights must be finite and ≥ 0 and the "
                                 "temperature > 0")
            return WeightedPoolParams.from_weights(weights, temperature)
        alpha = table(record["alpha"], [modalities, intentions, intentions], '"alpha"')
        prior = table(record["prior"], [intentions], '"prior"')
    except (KeyError, AttributeError, TypeError) as e:
        raise ValueError(f"{path}: malformed {record['method']} parameters ({e!r})") from None
    if not (np.isfinite(alpha).all() and (alpha > 0).all()):
        raise ValueError(f"{path}: \"alpha\" must be finite and > 0")
    if not (np.isfinite(prior).all() and (prior >= 0).all() and abs(prior.sum() - 1) < 1e-3):
        raise ValueError(f"{path}: \"prior\" must be a distribution over the intentions")
    return DirichletParams.from_alpha(alpha, prior)


def _table(path: Path, value, names: list[list[str]], entry: str):
    """Nested mappings name → … → number, as a float array in the order of ``names`` at
    every level."""
    if not names:
        try:
            return np.float64(value)
        except (TypeError, ValueError):
            raise ValueError(f"{path}: {entry}: expected a number, got {value!r}") from None
    if not isinstance(value, dict) or set(value) != set(names[0]):
        raise ValueError(f"{path}: {entry}: expected an object with keys {names[0]}, got "
                         f"{value!r}")
    return np.stack([_table(path, value[n], names[1:], f"{entry}[{n!r}]") for n in names[0]])


def _load_context(path: Path, record: dict, modalities: list[str], quality_names
                  ) -> ContextPoolParams:
    """The ``"context"`` entries of a parameter file, in the caller's orders."""
    signals = _signals(path, record["quality"], modalities, quality_names)
    q = max((len(row) for row in signals), default=0)
    bias = _table(path, record["bias"], [modalities], '"bias"')
    # Padded columns weigh nothing: kernel 0, and center 0 / scale 1 keep them so.
    fields = {"kernel": np.zeros((len(modalities), q)), "center": np.zeros((len(modalities), q)),
              "scale": np.ones((len(modalities), q))}
    for field, values in fields.items():
        entries = record[field]
        if not isinstance(entries, dict) or set(entries) != set(modalities):
            raise ValueError(f"{path}: \"{field}\": expected an object with keys "
                             f"{modalities}, got {entries!r}")
        for i, (m, row) in enumerate(zip(modalities, signals, strict=True)):
            if row:
                values[i, :len(row)] = _table(path, entries[m], [row], f'"{field}"[{m!r}]')
    for field, values in {"bias": bias[:, None], **fields}.items():
        bad = ~np.isfinite(values) | ((values <= 0) if field == "scale" else False)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            where = f"[{modalities[i]!r}]" + (f"[{signals[i][j]!r}]" if field != "bias" else "")
            raise ValueError(f"{path}: \"{field}\"{where} must be finite"
                             f"{' and > 0' if field == 'scale' else ''}, got {values[i, j]}")
    return ContextPoolParams(*(jnp.asarray(x, jnp.float32)
                               for x in (bias, fields["kernel"], fields["center"],
                                         fields["scale"])))


def _signals(path: Path, quality, modalities: list[str], quality_names) -> list[list[str]]:
    """Each modality's signal names: the caller's order when given, else the file's."""
    if not isinstance(quality, dict) or set(quality) != set(modalities):
        raise ValueError(f"{path}: \"quality\": expected an object with keys {modalities}, "
                         f"got {quality!r}")
    in_file = {}
    for m in modalities:
        row = quality[m]
        if not isinstance(row, list) or len(set(map(str, row))) != len(row):
            raise ValueError(f"{path}: \"quality\"[{m!r}]: expected a list of distinct "
                             f"signal names, got {row!r}")
        in_file[m] = [str(n) for n in row]
    if quality_names is None:
        return [in_file[m] for m in modalities]
    if isinstance(quality_names, str) or len(quality_names) != len(modalities):
        raise ValueError(f"{path}: quality_names must hold one list of signal names per "
                         f"modality ({len(modalities)}), got {quality_names!r}")
    wanted = [[str(n) for n in row] for row in quality_names]
    for m, row in zip(modalities, wanted, strict=True):
        if sorted(row) != sorted(in_file[m]) or len(set(row)) != len(row):
            raise ValueError(f"{path}: \"quality\"[{m!r}] must name {row} (in any order), "
                             f"got {in_file[m]}")
    return wanted
