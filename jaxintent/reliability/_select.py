"""How far a learned fusion may depart from the IOP: its regularisation, cross-validated.

Every learned model here is the IOP plus a departure held back by a prior, and the prior's
scale is the one hyper-parameter that decides whether the departure generalises (the
Dirichlet model's 324 concentrations fit 90 calibration episodes almost perfectly and
lose to the IOP on new ones). So each model chooses that scale on its calibration split:
the examples are dealt to F folds in turn (example n to fold n mod F: deterministic, and
every fold sees every stretch of the split), each candidate is fitted F times with one
fold left out (a zero example weight, so one compilation serves every fold) and scored on
it, and the candidate of least mean held-out NLL wins. The IOP itself (an infinitely
tight prior: no departure) is the first candidate, so a model that held-out calibration
examples say is worse than the IOP is never deployed; ties go to the tighter candidate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

IOP = "iop"  # the candidate of no departure from the Independent Opinion Pool


class Selection(NamedTuple):
    """How a learned fusion's regularisation was chosen on its calibration split."""

    parameter: str                  # the prior scale chosen (a ``reliability`` field's name)
    chosen: float | None            # its value; None: the IOP won, nothing is learned
    held_out_nll: dict[str, float]  # candidate ("iop", or the value as text) -> mean
    #                                 held-out NLL, in the order tried (nats)
    folds: int
    calibration_nll: float | None = None  # in-sample NLL of the deployed parameters (nats)

    @property
    def falls_back_to_iop(self) -> bool:
        return self.chosen is None

    def to_json(self) -> dict[str, Any]:
        chosen = IOP if self.chosen is None else _label(self.chosen)
        return {"parameter": self.parameter, "chosen": self.chosen,
                "falls_back_to_iop": self.falls_back_to_iop, "folds": self.folds,
                "held_out_nll": dict(self.held_out_nll),
                "held_out_nll_chosen": self.held_out_nll[chosen],
                "calibration_nll": self.calibration_nll}


def _label(value: float) -> str:
    return f"{float(value):g}"


def fold_of(num_examples: int, folds: int) -> np.ndarray:
    """[N] the fold of each example: n mod F."""
    if int(folds) < 2:
        raise ValueError(f"reliability config: folds must be at least 2, got {folds}")
    return np.arange(num_examples) % int(folds)


def train_weights(num_examples: int, folds: int) -> np.ndarray:
    """[F, N] float32 example weights of the F fits: 0 on the fold left out, 1 elsewhere."""
    fold = fold_of(num_examples, folds)
    return (fold[None, :] != np.arange(int(folds))[:, None]).astype(np.float32)


def held_out(fit: Callable[[float, Any], Any], score: Callable[[Any], Any],
             candidates: Sequence[float], num_examples: int, folds: int) -> np.ndarray:
    """[C, F, N] per-example NLL of each candidate fitted without each fold.

    Args:
      fit: ``fit(prior_scale, example_weights [N]) -> params``, one compilation for all.
      score: ``score(params) -> [N]`` per-example NLL on the whole split.
    """
    weights = train_weights(num_examples, folds)
    return np.stack([[np.asarray(score(fit(candidate, jnp.asarray(w)))) for w in weights]
                     for candidate in candidates])


def choose(parameter: str, candidates: Sequence[float], held_out: np.ndarray,
           iop_nll: np.ndarray) -> Selection:
    """The candidate of least mean held-out NLL, the IOP included (and first).

    Args:
      parameter: the name of the chosen prior scale.
      candidates: the C prior scales tried.
      held_out: [C, F, N] per-example NLL of candidate c fitted without fold f (only the
        entries of the held-out fold, n mod F = f, are read).
      iop_nll: [N] per-example NLL of the IOP.
    """
    held_out = np.asarray(held_out, np.float64)
    c, f, n = held_out.shape
    if c != len(candidates):
        raise ValueError(f"choose: {len(candidates)} candidates, {c} rows of scores")
    rows = held_out[:, fold_of(n, f), np.arange(n)]  # [C, N]: each example where held out
    scores = {IOP: float(np.mean(iop_nll))}
    scores |= {_label(s): float(m) for s, m in zip(candidates, rows.mean(axis=1), strict=True)}
    # the first of equal scores: the IOP, then tighter
    best = min(scores, key=lambda label: scores[label])
    chosen = None if best == IOP else float(candidates[list(scores).index(best) - 1])
    return Selection(parameter, chosen, scores, f)


def check_candidates(values, field: str) -> tuple[float, ...]:
    """A non-empty tuple of positive prior scales, tightest first (``ValueError`` naming
    the ``reliability`` field otherwise)."""
    values = tuple(float(v) for v in (values if isinstance(values, Sequence) else (values,)))
    if not values or any(not v > 0 for v in values):
        raise ValueError(f"reliability config: {field} must hold one or more values > 0, "
                         f"got {list(values)}")
    return tuple(sorted(values))
