"""A gate threshold that controls the wrong-handover rate with a finite-sample guarantee.

Learn-then-Test (Angelopoulos, Bates, Candès, Jordan & Lei, "Learn then Test: Calibrating
predictive algorithms to achieve risk control", 2021) picks the gate's threshold λ from
calibration episodes only, so that with probability at least 1 − δ over the calibration
draw the deployed gate's true risk is at most α:

    P( R(λ̂) ≤ α ) ≥ 1 − δ,   R(λ) = P(the gate acts at λ and acts on a wrong intention).

Each candidate λ is a hypothesis H0(λ): R(λ) > α, tested with the empirical risk
R̂(λ) = (1/n) Σ_i L_i(λ), L_i(λ) = 1[episode i acts at λ on a wrong intention] ∈ {0, 1}.
Since n R̂(λ) ~ Binomial(n, R(λ)), a valid p-value is the binomial tail, or the
Hoeffding–Bentkus p-value of the paper. The candidates are tested in a fixed sequence
from the strictest (highest) threshold to the loosest, rejecting while p ≤ δ and stopping
at the first non-rejection; the deployed threshold is the loosest rejected one. Fixed
sequence testing controls the family-wise error rate at δ without assuming that R is
monotone in λ.

The gate's rule is that of :func:`jaxintent.robot.gate.decide`: it acts on the first
observation whose confidence is at least λ. Everything here is host-side numpy, like
:func:`jaxintent.robot.gate.calibrate_thresholds`, and reads only its arguments.

Example:
  >>> rng = np.random.default_rng(0)
  >>> confidence = rng.beta(4.0, 1.0, size=(2000, 1))
  >>> wrong = rng.random((2000, 1)) > confidence**2
  >>> rc = risk_controlling_threshold(confidence, wrong, alpha=0.05, delta=0.1)
  >>> bool(rc.calibration_risk <= 0.05 and rc.p_value <= 0.1)
  True
  >>> risk, coverage = risk_at(confidence, wrong, rc.threshold)
  >>> bool(risk == rc.calibration_risk and coverage == rc.calibration_coverage)
  True
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import special, stats

P_VALUES = ("binomial", "hoeffding_bentkus")


class RiskControl(NamedTuple):
    """The Learn-then-Test threshold and what it achieved on the calibration episodes."""

    threshold: float             # deployed threshold; inf when no candidate was rejected
    #                              (the robot never acts: always safe, coverage 0)
    alpha: float                 # target risk: the wrong-handover rate P(act and wrong)
    delta: float                 # allowed probability that the true risk exceeds alpha
    calibration_risk: float      # R̂ at the deployed threshold (0 if inf)
    calibration_coverage: float  # fraction of calibration episodes acting at it (0 if inf)
    p_value: float               # p-value at the deployed threshold (1 if inf)
    candidates: int              # grid size
    num_calibration: int         # n
    method: str                  # the p-value: "binomial" or "hoeffding_bentkus"

    @property
    def passed(self) -> bool:
        """Whether some candidate was rejected (else the robot never acts)."""
        return bool(np.isfinite(self.threshold))


def binomial_p_value(risk: np.ndarray, n: int, alpha: float) -> np.ndarray:
    """Exact binomial p-value of H0: R > α, p = P(Binomial(n, α) ≤ n R̂).

    Args:
      risk: [...] empirical risks R̂ of losses in {0, 1} (multiples of 1/n).
      n: number of calibration episodes.
      alpha: target risk in (0, 1].

    Returns:
      [...] p-values; all 0 for α = 1, whose null R > 1 is empty.
    """
    risk = np.asarray(risk, float)
    if alpha >= 1:
        return np.zeros_like(risk)
    return stats.binom.cdf(np.rint(n * risk), n, alpha)


def hoeffding_bentkus_p_value(risk: np.ndarray, n: int, alpha: float) -> np.ndarray:
    """Hoeffding–Bentkus p-value of H0: R > α (Learn then Test, Proposition 3).

    p = min(exp(−n h(R̂ ∧ α, α)), e · P(Binomial(n, α) ≤ ⌈n R̂⌉)) with the Bernoulli
    relative entropy h(a, b) = a log(a/b) + (1 − a) log((1 − a)/(1 − b)). Valid for any
    loss in [0, 1]; for {0, 1} losses the exact binomial p-value is never larger.

    Args, Returns: as in :func:`binomial_p_value`.
    """
    risk = np.asarray(risk, float)
    if alpha >= 1:
        return np.zeros_like(risk)
    a = np.minimum(risk, alpha)
    h = special.rel_entr(a, alpha) + special.rel_entr(1 - a, 1 - alpha)
    # n R̂ is an integer up to rounding; the ceiling must not turn k + 1e-12 into k + 1.
    bentkus = np.e * stats.binom.cdf(np.ceil(np.round(n * risk, 6)), n, alpha)
    return np.minimum(np.minimum(np.exp(-n * h), bentkus), 1.0)


_P_VALUE_FUNCTIONS = {"binomial": binomial_p_value,
                      "hoeffding_bentkus": hoeffding_bentkus_p_value}


def _episodes(confidence, wrong) -> tuple[np.ndarray, np.ndarray]:
    """Validated [n, A + 1] float64 confidences and bool wrong flags ([n] reads as [n, 1])."""
    confidence = np.asarray(confidence)
    if not (np.issubdtype(confidence.dtype, np.floating)
            or np.issubdtype(confidence.dtype, np.integer)):
        raise ValueError(f"confidence must be numeric, got dtype {confidence.dtype}")
    # float64 holds float32 confidences exactly, so comparisons match the jitted gate.
    confidence = confidence.astype(np.float64)
    if confidence.ndim == 1:
        confidence = confidence[:, None]
    if confidence.ndim != 2 or confidence.shape[0] == 0 or confidence.shape[1] == 0:
        raise ValueError(f"confidence must be [n, A + 1] with n ≥ 1, got shape "
                         f"{confidence.shape}")
    if not np.all(np.isfinite(confidence)):
        raise ValueError("confidence must be finite (no NaN or inf)")
    wrong = np.asarray(wrong)
    if wrong.ndim == 1:
        wrong = wrong[:, None]
    if wrong.shape != confidence.shape:
        raise ValueError(f"wrong must have confidence's shape {confidence.shape}, got "
                         f"{wrong.shape}")
    if wrong.dtype != bool:
        if not np.all((wrong == 0) | (wrong == 1)):
            raise ValueError("wrong must be bool (or 0/1)")
        wrong = wrong.astype(bool)
    return confidence, wrong


def _count_at_least(ordered: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """How many of the ascending ``ordered`` values are ≥ each threshold."""
    return len(ordered) - np.searchsorted(ordered, thresholds, side="left")


def _risk_and_coverage(confidence, wrong, thresholds) -> tuple[np.ndarray, np.ndarray]:
    """[T] empirical risk and coverage at each threshold, by sorting (no loop over T).

    Observation a of an episode is the first to pass exactly for λ in (m_a, c_a], where
    m_a is the maximum confidence of the observations before it (−inf for a = 0); the
    interval is empty unless c_a > m_a. So an episode's loss at λ is the sum over its
    non-empty intervals of wrong_a · (1[λ ≤ c_a] − 1[λ ≤ m_a]), and the total count at
    every λ is two ``searchsorted`` over the sorted interval ends.
    """
    n = confidence.shape[0]
    before = np.concatenate(
        [np.full((n, 1), -np.inf), np.maximum.accumulate(confidence, axis=1)[:, :-1]], axis=1)
    counted = (confidence > before) & wrong
    upper = np.sort(confidence[counted])
    lower = np.sort(before[counted])
    losses = _count_at_least(upper, thresholds) - _count_at_least(lower, thresholds)
    acting = _count_at_least(np.sort(confidence.max(axis=1)), thresholds)
    return losses / n, acting / n


def risk_at(confidence, wrong, threshold) -> tuple[float, float]:
    """Empirical wrong-handover rate and coverage of a threshold on (e.g. test) episodes.

    Args:
      confidence: [n, A + 1] confidence after each observation ([n]: one observation).
      wrong: [n, A + 1] bool, whether the intention decided after that observation is wrong.
      threshold: [] the gate's threshold (inf: never act).

    Returns:
      ``(risk, coverage)``: (1/n) Σ_i 1[i acts and is wrong] and (1/n) Σ_i 1[i acts],
      where i acts on its first observation whose confidence is ≥ threshold.
    """
    confidence, wrong = _episodes(confidence, wrong)
    threshold = float(threshold)
    if np.isnan(threshold):
        raise ValueError("threshold must not be NaN")
    passed = confidence >= threshold
    act = passed.any(axis=1)
    first = passed.argmax(axis=1)
    loss = act & wrong[np.arange(len(first)), first]
    return float(loss.mean()), float(act.mean())


def _candidate_grid(confidence: np.ndarray, candidates) -> np.ndarray:
    """The descending candidate thresholds (strictest first)."""
    if candidates is None or isinstance(candidates, (int, np.integer)):
        grid = np.unique(confidence)[::-1]
        if candidates is not None:
            if candidates < 1:
                raise ValueError(f"candidates must be at least 1, got {candidates}")
            if len(grid) > candidates:
                grid = grid[np.unique(np.rint(np.linspace(0, len(grid) - 1, candidates))
                                      .astype(int))]
        return grid
    grid = np.asarray(candidates, dtype=np.float64)
    if grid.ndim != 1 or grid.size == 0 or not np.all(np.isfinite(grid)):
        raise ValueError("candidates must be None, a count, or a non-empty 1-D array of "
                         "finite thresholds")
    return np.unique(grid)[::-1]


def risk_controlling_threshold(confidence, wrong, alpha: float, delta: float = 0.1, *,
                               candidates=None,
                               p_value: str = "hoeffding_bentkus") -> RiskControl:
    """The Learn-then-Test gate threshold: P(R(λ̂) ≤ α) ≥ 1 − δ over the calibration draw.

    Fixed-sequence testing (Learn then Test, Proposition 4 with a fixed order) over the
    candidates from strictest to loosest: with p_j the p-value of H0: R(λ_j) > α, reject
    λ_1, λ_2, … while p_j ≤ δ and stop at the first p_j > δ; deploy the loosest rejected
    λ. The family-wise error rate is at most δ for any R, monotone or not, and the
    calibration episodes must be exchangeable with those deployed on.

    The default grid is every distinct calibration confidence. It depends on the data, but
    R̂ is constant between consecutive values, so fixed-sequence testing on it rejects the
    same intervals as on any fixed grid fine enough to have a point in each; the deployed
    value is the upper end of the last rejected interval, whose risk is the limit from
    below of risks on that interval (R is left-continuous: the acting set at λ is the
    limit of those at λ' ↑ λ), so the guarantee carries over. Thinning (``candidates`` an
    int) keeps evenly ranked distinct values; it is only for speed and this argument does
    not cover it exactly. A fixed array of thresholds is covered as it is.

    Args:
      confidence: [n, A + 1] confidence after each of an episode's A + 1 observations
        ([n]: one observation); the gate acts on the first with confidence ≥ λ, as in
        :func:`jaxintent.robot.gate.decide`.
      wrong: [n, A + 1] bool, whether the intention decided after that observation is
        wrong; the loss is L_i(λ) = act_i(λ) ∧ wrong_i[first passing observation].
      alpha: target wrong-handover rate R(λ) = P(act and wrong), in (0, 1]; α = 1 is met
        by every threshold and deploys the loosest candidate.
      delta: probability, over the calibration draw, that the guarantee may fail, in (0, 1).
      candidates: ``None`` (all distinct confidences), an int (at most that many of them,
        evenly spaced in rank, for speed), or a 1-D array of fixed thresholds.
      p_value: ``"hoeffding_bentkus"`` (the paper's default, valid for any bounded loss)
        or ``"binomial"`` (exact for {0, 1} losses, hence never more conservative).

    Returns:
      The :class:`RiskControl`; its threshold is inf, with coverage 0 and p-value 1, when
      even the strictest candidate is not rejected (n too small for α and δ: with no loss
      at all the binomial p-value is (1 − α)^n).
    """
    confidence, wrong = _episodes(confidence, wrong)
    if not 0 < alpha <= 1:
        raise ValueError(f"alpha must be in (0, 1], got {alpha}")
    if not 0 < delta < 1:
        raise ValueError(f"delta must be in (0, 1), got {delta}")
    if p_value not in _P_VALUE_FUNCTIONS:
        raise ValueError(f"p_value must be one of {P_VALUES}, got {p_value!r}")
    n = confidence.shape[0]
    grid = _candidate_grid(confidence, candidates)
    risk, coverage = _risk_and_coverage(confidence, wrong, grid)
    p = _P_VALUE_FUNCTIONS[p_value](risk, n, alpha)
    accepted = p > delta
    rejected = int(np.argmax(accepted)) if accepted.any() else len(grid)
    common = dict(alpha=float(alpha), delta=float(delta), candidates=len(grid),
                  num_calibration=n, method=p_value)
    if rejected == 0:
        return RiskControl(threshold=float("inf"), calibration_risk=0.0,
                           calibration_coverage=0.0, p_value=1.0, **common)
    j = rejected - 1
    return RiskControl(threshold=float(grid[j]), calibration_risk=float(risk[j]),
                       calibration_coverage=float(coverage[j]), p_value=float(p[j]), **common)
