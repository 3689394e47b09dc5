"""What the stress test measured, typed: the parts of ``stress.json``.

Every block of :class:`~jaxintent.apps.stress.StressResults` is a NamedTuple, read by its
fields; :func:`to_json` (through each type's ``to_json`` where the file's form differs
from the fields) is the only place the JSON's keys are written.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from jaxintent.intervals import Interval
from jaxintent.robot.risk import RiskControl


def to_json(x: Any) -> Any:
    """``x`` as JSON-ready values: NamedTuples by field (or their own ``to_json``),
    tuples as lists, numpy scalars and arrays as Python numbers and lists."""
    if hasattr(x, "to_json"):
        return x.to_json()
    if isinstance(x, tuple) and hasattr(x, "_asdict"):
        return {k: to_json(v) for k, v in x._asdict().items()}
    if isinstance(x, dict):
        return {k: to_json(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [to_json(v) for v in x]
    if isinstance(x, np.generic | np.ndarray):
        return np.asarray(x).tolist()
    return x


class GateRow(NamedTuple):
    """One gate setting's rates over all N test episodes."""

    kind: str                     # "ungated", "deployed", "coverage" or "risk"
    measure: str | None
    coverage_target: float | None
    threshold: float | None       # inf: the gate never acts
    coverage: float               # fraction of episodes acted on
    wrong_decision_rate: float    # acted on a wrong intention, per episode (what the
    #                               risk-controlling gate bounds), before simulation
    wrong_handover_rate: float    # wrong objects handed over (simulated), per episode
    wrong_handover_risk: float    # wrong objects handed over, per handover
    success_rate: float
    asks_per_episode: float
    mean_interaction_time_s: float
    outcomes: dict[str, int]      # outcome name -> episodes
    # The Learn-then-Test choice ("risk" rows, and a risk-deployed gate): the target risk
    # alpha, delta, and the calibration episodes' risk, coverage and p-value at the
    # threshold.
    risk_control: RiskControl | None = None

    def to_json(self) -> dict[str, Any]:
        d = self._asdict()
        if d["threshold"] is not None and not math.isfinite(d["threshold"]):
            d["threshold"] = None  # never acts (JSON has no infinity); risk_control says so
        control = self.risk_control
        d["risk_control"] = None if control is None else {
            "alpha": control.alpha, "delta": control.delta, "method": control.method,
            "calibration_risk": control.calibration_risk,
            "calibration_coverage": control.calibration_coverage,
            "p_value": control.p_value, "calibration_episodes": control.num_calibration,
            "never_acts": not control.passed}
        return d


class RobotSummary(NamedTuple):
    """Motion quality over every simulated handover (medians and maxima as
    ``{"median", "max"}``, ``None`` where nothing moved)."""

    handovers: int
    joint_limit_violation_episodes: int
    velocity_limit_violation_episodes: int
    peak_speed_ratio_max: float
    peak_joint_jerk_rad_s3: dict[str, float] | None
    hand_distance_m: dict[str, float] | None     # {"median", "p95"}
    motion_time_s: dict[str, float] | None
    arrival_time_s_median: float | None
    grasp_failures: int
    nan_states: int
    timestep_s: float
    steps_per_handover: int


class BadInput(NamedTuple):
    """Counts of the failure paths the stress test exercises."""

    nan_classifier_outputs_masked: int
    episodes_moved_out_of_reach: int
    unreachable_handovers: int
    invalid_handovers: int
    nan_states: int


class SimulationSummary(NamedTuple):
    """How much was simulated, how fast, on what."""

    backend: str
    handovers: int
    steps_per_handover: int
    env_steps: int
    wall_time_s: float
    env_steps_per_s: float
    compile_time_s: float
    devices: list[str] | None      # MJX: the devices sharded over
    threads: int | None            # MuJoCo C: rollout threads
    processes: int
    machine: dict[str, Any]        # JAX backend, device kinds, CPU count


class Video(NamedTuple):
    """The rendered handovers, or why there are none."""

    written: bool
    reason: str | None = None             # when not written
    path: str | None = None               # the GIF's name in the output folder
    handovers: tuple[str, ...] | None = None  # "intention: outcome" of each

    def to_json(self) -> dict[str, Any]:
        if not self.written:
            return {"written": False, "reason": self.reason}
        return {"written": True, "path": self.path, "handovers": list(self.handovers or ())}


class Exceedance(NamedTuple):
    """How many replicates' test risk exceeded alpha."""

    wrong_decision: int
    wrong_handover: int


class RiskOverReplicates(NamedTuple):
    """One (measure, alpha) risk-controlled gate over replicates: the frequency
    Learn-then-Test bounds by delta."""

    measure: str
    alpha: float
    delta: float
    replicates: int
    test_wrong_decision_rate: tuple[float, ...]
    test_wrong_handover_rate: tuple[float, ...]
    coverage: tuple[float, ...]
    thresholds: tuple[float | None, ...]
    replicates_exceeding_alpha: Exceedance
    # The share of replicates whose test wrong-decision rate exceeded alpha, with its exact
    # binomial interval: Learn-then-Test bounds it by delta, so an interval whose lower end
    # lies above delta says the guarantee failed.
    exceedance_share: Interval
    consistent_with_delta: bool
    coverage_mean: Interval
    success_rate_mean: Interval
    asks_per_episode_mean: Interval


class Replicate(NamedTuple):
    """What a further replicate contributes: its ungated, deployed and risk rows."""

    replicate: int
    settings: tuple[GateRow, ...]
    fusion_comparison: Any = None  # a FusionComparison, with ``stress.fusion.compare``
