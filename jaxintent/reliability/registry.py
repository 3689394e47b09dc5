"""The registry of fusion models: the one place that lists them, and their files.

``reliability fit``, ``fuse --params``, the main job's comparison of fusion methods, the
online state, the gate and the stress test find a method here by its name and never look
at its parameters' type. The built-in models: the Independent Opinion Pool (``iop``),
the weighted log opinion pool (``weighted``), the Dirichlet fusion model
(``dirichlet``) and the context-conditioned pool (``context``). :func:`register` adds one
of your own (a :class:`~jaxintent.reliability.FusionModel`), :func:`registered` for the
duration of a ``with`` block.

A parameter file (:func:`save`, :func:`load`) is JSON named by modality and intention:
``{"method", "modalities", "intentions"[, "quality": {modality: [signal, ...]}],
<the model's to_dict>[, "fit": how it was fitted]}``.

>>> names()
('iop', 'weighted', 'dirichlet', 'context')
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np

from jaxintent.data._json import read_json
from jaxintent.data.outputs import ClassifierOutputs, OutputNames
from jaxintent.reliability import _context, _dirichlet, _iop, _weighted
from jaxintent.reliability._interface import Fusion, FusionModel
from jaxintent.reliability._params import WeightedPoolParams
from jaxintent.validation import first_index, index_text

BUILTIN: tuple[FusionModel, ...] = (_iop.MODEL, _weighted.MODEL, _dirichlet.MODEL,
                                    _context.MODEL)
IOP_NAME = "iop"

_registry: dict[str, FusionModel] = {m.name: m for m in BUILTIN}


def models() -> tuple[FusionModel, ...]:
    """The registered fusion models, in order (the IOP first)."""
    return tuple(_registry.values())


def names() -> tuple[str, ...]:
    """The registered fusion models' names, in order."""
    return tuple(_registry)


def learned() -> tuple[str, ...]:
    """The names of the models that learn from a calibration split (all but the IOP)."""
    return tuple(n for n in _registry if n != IOP_NAME)


def get(name: str) -> FusionModel:
    """The registered model called ``name``; ``ValueError`` naming the known ones."""
    try:
        return _registry[name]
    except KeyError:
        raise ValueError(f"no fusion model {name!r} is registered; registered: "
                         f"{list(names())}") from None


def register(model: FusionModel) -> FusionModel:
    """Adds ``model`` to the registry and returns it.

    Raises:
      TypeError: if it is not a ``FusionModel``.
      ValueError: if its name is taken or is not a Python identifier.
    """
    if not isinstance(model, FusionModel):
        raise TypeError(f"register expects a jaxintent.reliability.FusionModel, got "
                        f"{type(model).__name__}")
    if not model.name.isidentifier():
        raise ValueError(f"fusion model name {model.name!r} must be a Python identifier (it "
                         "names the method in configs and files)")
    if model.name in _registry:
        raise ValueError(f"a fusion model named {model.name!r} is already registered")
    _registry[model.name] = model
    return model


def unregister(name: str) -> FusionModel:
    """Removes the model called ``name`` and returns it (``ValueError`` if absent or
    built in)."""
    model = get(name)
    if model in BUILTIN:
        raise ValueError(f"{name!r} is a built-in fusion model; it cannot be unregistered")
    return _registry.pop(name)


@contextlib.contextmanager
def registered(model: FusionModel) -> Iterator[FusionModel]:
    """Registers ``model`` for the duration of a ``with`` block."""
    register(model)
    try:
        yield model
    finally:
        unregister(model.name)


def iop(names: OutputNames | None = None) -> Fusion:
    """The Independent Opinion Pool, as a ``Fusion``."""
    return Fusion(_iop.MODEL, (), names)


def weighted(weights, temperature: float = 1.0, names: OutputNames | None = None) -> Fusion:
    """The weighted log opinion pool with the given weights [M] (or [M, K]) ≥ 0.

    Raises:
      ValueError: for weights of another rank, or negative or non-finite ones (naming the
        first), or a temperature that is not > 0.
    """
    w = np.asarray(weights, np.float64)
    if w.ndim not in (1, 2) or w.size == 0:
        raise ValueError(f"weights: expected shape [M] or [M, K], got {w.shape}")
    bad = ~np.isfinite(w) | (w < 0)
    if bad.any():
        i = first_index(bad)
        raise ValueError(f"weights: must be finite and ≥ 0; {w[i]:.4g} at {index_text(i)}")
    if not float(temperature) > 0:
        raise ValueError(f"temperature: must be > 0, got {temperature}")
    return Fusion(_weighted.MODEL, WeightedPoolParams.from_weights(w, temperature), names)


def fit(method: str, outputs: ClassifierOutputs, *, config, key: jax.Array | None = None
        ) -> tuple[Fusion, dict[str, Any]]:
    """Fits the model ``method`` on a calibration split.

    Args:
      method: a registered model's name.
      outputs: the calibration split's classifier outputs [N, M, K].
      config: the ``reliability`` section.
      key: for models that draw random numbers (the built-in ones do not).

    Returns:
      ``(fusion, record)``: the fitted ``Fusion`` (named by ``outputs.names``) and how it
      was fitted (JSON-ready).
    """
    model = get(method)
    if model.needs_quality and (outputs.quality is None or not any(outputs.quality_names)):
        raise ValueError(f"the {method!r} fusion model learns from quality signals; the "
                         "calibration outputs hold no quality signals (keys 'quality', "
                         "'quality_names')")
    key = jax.random.PRNGKey(0) if key is None else key
    params, record = model.fit(outputs, config=config, key=key)
    return Fusion(model, params, outputs.names), record


def save(fusion: Fusion, path: str | Path, *, record: dict | None = None) -> Path:
    """Writes ``fusion``'s parameters as JSON named by modality and intention (see the
    module's docstring); ``record`` (how they were fitted) goes under ``"fit"``."""
    names = fusion.names
    if names is None:
        raise ValueError("save: the fusion has no names (modalities, intentions) to write "
                         "its parameters by")
    named = fusion.to_dict()  # first: it checks the names against the parameters
    body: dict[str, Any] = {"method": fusion.name, "modalities": list(names.modalities),
            "intentions": list(names.intentions)}
    if fusion.model.needs_quality:
        body["quality"] = {m: list(row) for m, row in zip(names.modalities, names.quality,
                                                          strict=True)}
    body.update(named)
    if record is not None:
        body["fit"] = dict(record)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(body, indent=2) + "\n")
    return path


def load(path: str | Path, names: OutputNames | None = None) -> Fusion:
    """Reads a parameter file of :func:`save` (``jaxintent reliability fit``).

    >>> import tempfile
    >>> import jax.numpy as jnp
    >>> names = OutputNames(("speech", "gesture"), ("cup", "plate"))
    >>> path = save(weighted([1.0, 0.0], names=names), Path(tempfile.mkdtemp()) / "w.json")
    >>> fusion = load(path)
    >>> lp = jnp.log(jnp.array([[0.6, 0.4], [0.1, 0.9]]))    # [M=2, K=2]
    >>> jnp.exp(fusion.fuse(lp)).round(3)                    # the second still ignored
    Array([0.6, 0.4], dtype=float32)

    Args:
      path: the JSON file.
      names: the order of the M, K (and, for a model that reads quality signals, Q) axes
        of the arrays the parameters will be used with; the file must name the same
        modalities, intentions and signals (in any order). ``None``: the file's own order.

    Returns:
      The ``Fusion`` of the file's ``"method"``, named by ``names`` (or the file's).

    Raises:
      ValueError: naming the file and the entry at fault.
    """
    path = Path(path)
    record = read_json(path, what="a parameter file of `jaxintent reliability fit`")
    method = record.get("method") if isinstance(record, dict) else None
    if not isinstance(method, str) or method not in _registry:
        raise ValueError(f"{path}: expected an object with \"method\" one of "
                         f"{list(_registry)}, got {method!r}")
    model = _registry[record["method"]]
    file_names = _names_in_file(path, record, model)
    wanted = file_names if names is None else _same_names(path, file_names, names, model)
    try:
        params = model.from_dict(record, wanted)
    except (KeyError, AttributeError, TypeError) as e:
        raise ValueError(f"{path}: malformed {model.name} parameters ({e!r})") from None
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    return Fusion(model, params, wanted)


def _names_in_file(path: Path, record: dict, model: FusionModel) -> OutputNames:
    """The file's modalities, intentions and (for a quality-reading model) signals."""
    found = {}
    for field in ("modalities", "intentions"):
        value = record.get(field)
        if (not isinstance(value, list) or not value or len(set(map(str, value))) != len(value)):
            raise ValueError(f"{path}: \"{field}\" must be a non-empty list of distinct names, "
                             f"got {value!r}")
        found[field] = tuple(str(v) for v in value)
    quality: tuple[tuple[str, ...], ...] = ()
    if model.needs_quality:
        entry = record.get("quality")
        if not isinstance(entry, dict) or set(entry) != set(found["modalities"]):
            raise ValueError(f"{path}: \"quality\": expected an object with keys "
                             f"{list(found['modalities'])}, got {entry!r}")
        for m in found["modalities"]:
            row = entry[m]
            if not isinstance(row, list) or len(set(map(str, row))) != len(row):
                raise ValueError(f"{path}: \"quality\"[{m!r}]: expected a list of distinct "
                                 f"signal names, got {row!r}")
        quality = tuple(tuple(str(s) for s in entry[m]) for m in found["modalities"])
    return OutputNames(found["modalities"], found["intentions"], quality)


def _same_names(path: Path, found: OutputNames, wanted: OutputNames, model: FusionModel
                ) -> OutputNames:
    """The caller's names, checked against the file's (same sets, any order)."""
    for field, mine in (("modalities", wanted.modalities), ("intentions", wanted.intentions)):
        if sorted(getattr(found, field)) != sorted(map(str, mine)):
            raise ValueError(f"{path}: \"{field}\" must name {list(mine)} (in any order), got "
                             f"{list(getattr(found, field))}")
    if not model.needs_quality:
        return OutputNames(tuple(wanted.modalities), tuple(wanted.intentions), ())
    by_modality = dict(zip(found.modalities, found.quality, strict=True))
    if not wanted.quality:  # the file's signal order, per modality in the caller's order
        return OutputNames(tuple(wanted.modalities), tuple(wanted.intentions),
                           tuple(by_modality[m] for m in wanted.modalities))
    if isinstance(wanted.quality, str) or len(wanted.quality) != len(wanted.modalities):
        raise ValueError(f"{path}: quality names must hold one list of signal names per "
                         f"modality ({len(wanted.modalities)}), got {wanted.quality!r}")
    for m, row in zip(wanted.modalities, wanted.quality, strict=True):
        if sorted(row) != sorted(by_modality[m]) or len(set(row)) != len(row):
            raise ValueError(f"{path}: \"quality\"[{m!r}] must name {list(row)} (in any "
                             f"order), got {list(by_modality[m])}")
    return OutputNames(tuple(wanted.modalities), tuple(wanted.intentions),
                       tuple(tuple(r) for r in wanted.quality))


def check_method(method: str, field: str) -> FusionModel:
    """The model called ``method`` (``ValueError`` naming the config ``field``)."""
    if method not in _registry:
        raise ValueError(f"{field} must name a registered fusion model {list(names())}, got "
                         f"{method!r}")
    return _registry[method]


def learned_methods(values: Sequence[str], field: str) -> tuple[str, ...]:
    """Distinct registered learned models' names (``ValueError`` naming ``field``)."""
    values = tuple(str(v) for v in values)
    unknown = [v for v in values if v not in _registry or v == IOP_NAME]
    if unknown or len(set(values)) != len(values):
        raise ValueError(f"{field} must list distinct learned fusion models of "
                         f"{list(learned())}, got {list(values)}")
    return values
