"""Fitted parameters on disk: JSON named by modality and intention."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from jaxintent.reliability._config import METHODS
from jaxintent.reliability._params import DirichletParams, WeightedPoolParams


def params_to_dict(params: WeightedPoolParams | DirichletParams, modalities: Sequence[str],
                   intentions: Sequence[str]) -> dict:
    """The constrained parameters, named: the body of a parameter file (see ``save_params``).
    """
    modalities, intentions = list(modalities), list(intentions)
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


def save_params(params: WeightedPoolParams | DirichletParams, path: str | Path, *,
                modalities: Sequence[str], intentions: Sequence[str],
                fit: Mapping | None = None) -> Path:
    """Writes fitted parameters as JSON, named by modality and intention.

    Weighted pool: ``{"method": "weighted", "modalities", "intentions", "weights":
    {modality: w} (or {modality: {intention: w}}), "temperature"}``. Dirichlet model:
    ``{"method": "dirichlet", "modalities", "intentions", "prior": {intention: p},
    "alpha": {modality: {true intention: {intention: α}}}}``. ``fit`` (optional) is
    stored under ``"fit"`` as a record of how the parameters came to be.
    """
    record = params_to_dict(params, modalities, intentions)
    if fit is not None:
        record["fit"] = dict(fit)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2) + "\n")
    return path


def load_params(path: str | Path, *, modalities: Sequence[str], intentions: Sequence[str]
                ) -> WeightedPoolParams | DirichletParams:
    """Reads a parameter file of ``save_params`` in the caller's modality/intention order.

    >>> params = load_params("runs/x/reliability.json",          # doctest: +SKIP
    ...                      modalities=ji.MODALITIES, intentions=scenario.intention_names)
    >>> fused = fuse_learned(params, log_probs, mask)            # doctest: +SKIP

    Args:
      path: the JSON file.
      modalities, intentions: the order of the M and K axes of the arrays the parameters
        will be used with; the file must name the same sets (in any order).

    Returns:
      ``WeightedPoolParams`` or ``DirichletParams``, as the file's ``"method"`` says.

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

    def table(value, names: list[str], entry: str):
        """Nested mappings name → … → number, as a float array in the order of ``names``
        at every level."""
        if not names:
            try:
                return np.float64(value)
            except (TypeError, ValueError):
                raise ValueError(f"{path}: {entry}: expected a number, got {value!r}") from None
        if not isinstance(value, dict) or set(value) != set(names[0]):
            raise ValueError(f"{path}: {entry}: expected an object with keys {names[0]}, got "
                             f"{value!r}")
        return np.stack([table(value[n], names[1:], f"{entry}[{n!r}]") for n in names[0]])

    try:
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
