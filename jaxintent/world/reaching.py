"""Simulated reaching motions: human wrist trajectories and paired robot demonstrations.

Human reaches, as a motion tracker would record the right wrist (at ``sample_rate``):

* **Start** at ``scenario.wrist_rest`` (scattered by ``rest_std``: the hand never rests in
  quite the same place), at rest.
* **End point** on the way to the intention's location. A full reach would stop the
  wrist ``hand_length`` before the location along the horizontal line from the shoulder
  (the fingers, not the wrist, reach the object) and ``wrist_height`` above it. But the
  person *asks* for the object, which the robot will bring: the reach is a request
  gesture towards it, not a grasp, and stops a uniform fraction in
  ``[reach_extent_min, 1]`` of the way from rest to that full-reach point (an assumption:
  people gesture anywhere from part way to all the way). The end is then scattered by
  ``end_point_std`` (people reach a small target within a couple of centimetres;
  Fitts-type end-point spread).
* **Profile**: minimum jerk, ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` (Flash & Hogan 1985), which
  matches the bell-shaped speed profile of human point-to-point reaches, with zero
  velocity and acceleration at both ends.
* **Duration** log-normal around ``duration`` seconds (spread ``duration_spread``):
  unhurried 30-60 cm reaches take 0.8-1.3 s.
* **Curvature**: the path passes through a random via-point at mid-time: the straight
  line plus ``b(τ) v`` with ``b(τ) = 64 τ³ (1 − τ)³`` (b(½) = 1, zero velocity and
  acceleration at both ends, so the minimum-jerk boundary conditions hold) and ``v`` a
  lift of ``via_lift`` over the table plus a scatter of ``via_std`` per axis: hand paths
  are slightly curved and lifted over the table edge.
* **Tremor**: physiological tremor, a sinusoid of ``tremor_frequency`` Hz (8-12 Hz band)
  and ``tremor_amplitude`` per axis with a random phase (sub-millimetre at the wrist).
* **Marker noise**: white, ``marker_noise_std`` per axis (optical trackers resolve a
  marker to a few tenths of a millimetre).

Robot demonstrations stand in for kinesthetic teaching of the 7-DoF arm
(``jaxintent/robot/arm.xml``): from the ``home`` keyframe to the joint configuration that
inverse kinematics finds for a handover point ``handover_offset`` beyond the human's
wrist end point (along the same horizontal reach direction, where the palm and fingers
are, and slightly higher), as a minimum-jerk joint trajectory with a mid-time joint-space
via-point (``robot_via_std``, the teacher's variability). The duration is log-normal
around ``robot_duration`` and stretched where needed so that no joint exceeds
``velocity_fraction`` of its velocity limit.

None of these values is tuned to make a classifier reach any figure; each is set from
the reasoning above.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent.arm import kinematics
from jaxintent.arm.kinematics import MINIMUM_JERK_PEAK_SPEED, minimum_jerk
from jaxintent.data.types import TRACKER_RATE, Reaches
from jaxintent.scenario import Scenario


def default_config() -> config_dict.ConfigDict:
    """Parameters of the simulated reaches, each with the reason for its value."""
    c = config_dict.ConfigDict()
    c.demos_per_intention = 30     # the original study's 30 demonstrations per intention
    c.sample_rate = TRACKER_RATE   # Hz, the study's motion tracker
    # Human reach.
    c.duration = 1.0               # s, median duration of an unhurried 30-60 cm reach
    c.duration_spread = 0.15       # log-normal sigma: about ±15 % between reaches
    c.rest_std = 0.01              # m per axis: the resting hand moves a little between trials
    c.hand_length = 0.07           # m: the wrist stops this short of the object (palm+fingers)
    c.wrist_height = 0.04          # m: the wrist is above the object when the fingers touch it
    c.end_point_std = 0.02         # m per axis: end-point scatter of reaches to small targets
    c.reach_extent_min = 0.6       # a request gesture goes at least 60 % of a full reach
    c.via_lift = 0.05              # m: hands lift over the table on the way
    c.via_std = 0.03               # m per axis: path curvature varies from reach to reach
    c.tremor_frequency = 10.0      # Hz, centre of the physiological tremor band (8-12 Hz)
    c.tremor_frequency_std = 1.0   # Hz between recordings
    c.tremor_amplitude = 0.0005    # m per axis, physiological tremor at the wrist
    c.marker_noise_std = 0.0003    # m per axis, optical marker jitter
    # Robot demonstration.
    c.handover_offset = 0.10       # m beyond the wrist along the reach: where the hand grasps
    c.handover_height = 0.02       # m above the wrist: the object is held slightly above it
    c.robot_duration = 1.5         # s: a collaborative arm moves slower than the person
    c.robot_duration_spread = 0.1  # log-normal sigma between demonstrations
    c.robot_via_std = 0.05         # rad per joint: the teacher does not repeat a path exactly
    c.velocity_fraction = 0.8      # of the joint velocity limits, a margin for the controller
    c.ik_iterations = 150          # damped least-squares steps; converges to < 1 µm typically
    c.ik_tolerance = 1e-3          # m: a handover point farther than this from reach is an error
    return c


def _via_bump(tau: np.ndarray) -> np.ndarray:
    """64 τ³ (1 − τ)³: 1 at τ = ½, zero value, velocity and acceleration at 0 and 1."""
    return 64 * tau**3 * (1 - tau) ** 3


def _samples(duration: float, sample_rate: float) -> np.ndarray:
    """Normalised times τ in [0, 1] of the samples of a motion of ``duration`` seconds."""
    n = max(int(round(duration * sample_rate)) + 1, 2)
    return np.linspace(0.0, 1.0, n)


def _reach_direction(scenario: Scenario, point: np.ndarray) -> np.ndarray:
    """Unit horizontal direction from the person's shoulder towards ``point``."""
    d = point[:2] - np.asarray(scenario.shoulder_position[:2])
    d = d / np.linalg.norm(d)
    return np.array([d[0], d[1], 0.0])


def _human_reach(scenario: Scenario, config, label: int, rng: np.random.Generator):
    """One wrist trajectory [T, 3] towards intention ``label`` and its noise-free end point."""
    location = scenario.locations[label]
    start = np.asarray(scenario.wrist_rest) + rng.normal(0, config.rest_std, 3)
    full = (location - config.hand_length * _reach_direction(scenario, location)
            + np.array([0.0, 0.0, config.wrist_height]))
    extent = rng.uniform(config.reach_extent_min, 1.0)
    end = start + extent * (full - start) + rng.normal(0, config.end_point_std, 3)
    tau = _samples(draw_duration(config, rng), config.sample_rate)
    via = np.array([0.0, 0.0, config.via_lift]) + rng.normal(0, config.via_std, 3)
    path = (start[None, :] + minimum_jerk(tau)[:, None] * (end - start)[None, :]
            + _via_bump(tau)[:, None] * via[None, :])
    t = tau * (len(tau) - 1) / config.sample_rate
    frequency = config.tremor_frequency + config.tremor_frequency_std * rng.standard_normal()
    phase = rng.uniform(0, 2 * np.pi, 3)
    tremor = config.tremor_amplitude * np.sin(2 * np.pi * frequency * t[:, None] + phase[None, :])
    noise = rng.normal(0, config.marker_noise_std, path.shape)
    return path + tremor + noise, end


def draw_duration(config, rng: np.random.Generator) -> float:
    """One reach's duration in seconds: log-normal around ``duration`` (spread
    ``duration_spread``); its samples span it to the nearest sample."""
    return float(config.duration * np.exp(config.duration_spread * rng.standard_normal()))


def reach_samples(duration: float, sample_rate: float) -> int:
    """The number of wrist samples of a reach of ``duration`` seconds."""
    return len(_samples(duration, sample_rate))


def handover_point(scenario: Scenario, config, wrist_end: np.ndarray) -> np.ndarray:
    """[3] where the robot brings the object for a wrist that stopped at ``wrist_end``."""
    return (wrist_end + config.handover_offset * _reach_direction(scenario, wrist_end)
            + np.array([0.0, 0.0, config.handover_height]))


@functools.partial(jax.jit, static_argnames="iterations")
def _solve_handover(targets, base_position, base_yaw, iterations):
    home = jnp.asarray(kinematics.ARM.home, targets.dtype)
    solve = functools.partial(kinematics.inverse_kinematics, q0=home,
                              base_position=base_position, base_yaw=base_yaw,
                              iterations=iterations, tolerance=jnp.inf)
    return jax.vmap(solve)(targets)


def _robot_demonstrations(scenario, config, targets: np.ndarray, labels: np.ndarray,
                          rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Joint trajectories [T_i, 7] from the home posture to IK solutions for ``targets``."""
    arm = kinematics.ARM
    solve = functools.partial(_solve_handover,
                              base_position=jnp.asarray(scenario.robot_base, jnp.float32),
                              base_yaw=jnp.float32(scenario.robot_yaw),
                              iterations=config.ik_iterations)
    solution = kinematics.in_cpu_blocks(solve, np.asarray(targets, np.float32))
    q_end, error = np.asarray(solution.q, np.float64), np.asarray(solution.error)
    bad = np.flatnonzero(error > config.ik_tolerance)
    if bad.size:
        names = sorted({scenario.intention_names[labels[i]] for i in bad})
        raise ValueError(
            f"world.gesture: {bad.size} handover points for {names} are out of the arm's "
            f"reach (IK error up to {error.max():.3f} m > ik_tolerance "
            f"{config.ik_tolerance} m); move scenario.robot_base or the locations closer")
    demos = []
    for q in q_end:
        duration = config.robot_duration * np.exp(
            config.robot_duration_spread * rng.standard_normal())
        # Stretch the motion where its peak speed would break the velocity margin.
        peak = (MINIMUM_JERK_PEAK_SPEED * np.abs(q - arm.home)
                / (config.velocity_fraction * arm.velocity_limit))
        tau = _samples(max(duration, peak.max()), config.sample_rate)
        via = rng.normal(0, config.robot_via_std, 7)
        path = (arm.home[None, :] + minimum_jerk(tau)[:, None] * (q - arm.home)[None, :]
                + _via_bump(tau)[:, None] * via[None, :])
        demos.append(np.clip(path, arm.joint_lower, arm.joint_upper))
    return tuple(demos)


def generate_reaches(scenario: Scenario, config, labels, rng: np.random.Generator) -> Reaches:
    """Human wrist trajectories only (``robot=None``), one per label (test episodes).

    Args:
      scenario: the kitchen scenario.
      config: ``world.gesture`` config (:func:`default_config`).
      labels: [N] intention indices.
      rng: numpy random generator; the same seed gives the same trajectories.

    Returns:
      :class:`~jaxintent.data.Reaches` with ``N`` trajectories [T_i, 3] at ``sample_rate``.
    """
    labels = np.asarray(labels)
    human = tuple(_human_reach(scenario, config, int(k), rng)[0] for k in labels)
    return Reaches(human=human, robot=None, labels=labels, sample_rate=config.sample_rate)


def generate_demonstrations(scenario: Scenario, config, rng: np.random.Generator) -> Reaches:
    """Paired human and robot demonstrations, ``demos_per_intention`` per intention.

    Args:
      scenario: the kitchen scenario.
      config: ``world.gesture`` config (:func:`default_config`).
      rng: numpy random generator; the same seed gives the same demonstrations.

    Returns:
      :class:`~jaxintent.data.Reaches` with human wrist trajectories [T_i, 3] and robot
      joint trajectories [T'_i, 7] (both at ``sample_rate``), labels in intention order.

    Raises:
      ValueError: if a handover point lies out of the arm's reach.
    """
    labels = np.repeat(np.arange(scenario.num_intentions, dtype=np.int32),
                       config.demos_per_intention)
    human, ends = zip(*(_human_reach(scenario, config, int(k), rng) for k in labels),
                      strict=True)
    targets = np.stack([handover_point(scenario, config, e) for e in ends])
    robot = _robot_demonstrations(scenario, config, targets, labels, rng)
    return Reaches(human=tuple(human), robot=robot, labels=labels,
                   sample_rate=config.sample_rate)
