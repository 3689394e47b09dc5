"""The ``stress`` config section and its one boundary check."""

from __future__ import annotations

from pathlib import Path

from ml_collections import config_dict

from jaxintent import metrics
from jaxintent.robot import gate as gate_lib
from jaxintent.robot.backends import BACKENDS

NOISE_FIELDS = ("speech_snr_db", "gaze_offset_deg", "end_point_std")
DEPLOY = ("fixed", "risk")
HANDOVER_MODES = ("predicted", "observed")  # stress.anticipation_handover
FUSION = ("iop", "weighted", "dirichlet", "context")  # stress.fusion, stress.compare_fusion


def default_config() -> config_dict.ConfigDict:
    """Stress-test parameters, each with the reason for its value."""
    c = config_dict.ConfigDict()
    c.episodes = 1000           # handover episodes (``--episodes`` overrides)
    c.backend = "mujoco"        # "mujoco" (C, CPU threads) or "mjx" (``--backend``)
    c.pool_per_intention = 20   # world episodes per intention and noise level: enough
    #                             distinct observations that resampling rarely repeats one
    #                             within an episode (3 draws out of 20)
    # Sensor conditions, drawn uniformly per episode. Keys: speech_snr_db (noise mixed into
    # the sentence), gaze_offset_deg (eye-tracker calibration error), end_point_std (m per
    # axis, scatter of the reach end points, world.gesture.end_point_std).
    c.noise_levels = config_dict.ConfigDict({
        "clean": {},                      # the world as generated
        # A busy kitchen: speech at 5 dB SNR (a running extractor hood), a tracker 4° off
        # (a headset that slipped a little), hands held out less precisely (3 cm).
        "noisy": {"speech_snr_db": 5.0, "gaze_offset_deg": 4.0, "end_point_std": 0.03},
        # As in the main job's degraded conditions: 0 dB SNR, 8° tracker error, 4 cm.
        "harsh": {"speech_snr_db": 0.0, "gaze_offset_deg": 8.0, "end_point_std": 0.04},
    })
    # Draw the level for each modality of an episode on its own (the microphone, the eye
    # tracker and the hand tracking fail independently), instead of one for all.
    c.mix_levels = False
    c.dropout = 0.1             # per modality and observation: occlusions, a missed word
    c.corrupt_fraction = 0.01   # observations with one classifier output set to NaN
    c.unreachable_fraction = 0.01  # episodes whose person sits out of the arm's reach
    c.unreachable_offset = 0.6  # m farther from the robot (along -x): beyond its 0.85 m reach
    c.measures = metrics.CONFIDENCE_MEASURES
    c.coverages = (1.0, 0.99, 0.98, 0.95, 0.9, 0.85, 0.8, 0.7, 0.6, 0.5)
    # Thresholds are chosen on this many calibration episodes, drawn like the test episodes
    # from a calibration pool of other world episodes (other voices, noise, seeds); as
    # many as test episodes, so the calibration error is no larger than the test's.
    c.calibration_episodes = 1000
    # Risk-controlling gate (Learn-then-Test): for each target wrong-decision rate alpha,
    # the loosest threshold whose calibration risk passes a finite-sample test at level
    # delta, so that P(test risk > alpha) <= delta over the calibration draw.
    c.alphas = (0.01, 0.02, 0.05)
    c.delta = 0.1
    # The gate the robot runs ("deployed" in stress.json and gate.json): "fixed" is
    # gate.measure >= gate.threshold; "risk" the Learn-then-Test threshold for alpha.
    c.deploy = "fixed"
    c.alpha = 0.01
    # Replicates: fresh calibration and test pools and draws per seed (the classifiers
    # are trained once), to count how often the test risk exceeds alpha.
    c.seeds = 1
    # A parameter file of `jaxintent reliability fit` to fuse with instead of the
    # Independent Opinion Pool (empty: the IOP).
    c.reliability = ""
    # Or fuse by a model fitted here, on the calibration episodes' observations: "iop"
    # (none), "weighted", "dirichlet" or "context" (weights from each observation's quality
    # signals). Excludes stress.reliability.
    c.fusion = "iop"
    # Methods (of those four) fitted the same way and compared at every coverage target,
    # on the same test episodes (stress.json's fusion_comparison); () for none.
    c.compare_fusion = ()
    c.ask_time = 4.0            # s an ask costs: the robot asks, the person repeats
    # Anticipatory execution (``--anticipate``): besides waiting for the reach's end, the
    # robot may commit while the person is still reaching, as soon as the streaming fused
    # posterior passes an early gate. The streams are cut at these fractions of the reach
    # (the last must be 1.0: the end, where the wait-for-the-end gate decides); every
    # tenth resolves the 1 s reach to 0.1 s, finer than the robot's reaction matters.
    c.anticipate = False
    c.anticipation_fractions = tuple(round(0.1 * i, 1) for i in range(11))
    # Early-gate thresholds tried (quantiles of the calibration episodes' early
    # confidences): the time-saved curve's points, and the candidates the calibrated
    # early gates are chosen from.
    c.anticipation_thresholds = 24
    # How a committed robot's handover motion is conditioned, each reported: "predicted"
    # begins when the fetch ends, on the latest end-point estimate of the partial reach;
    # "observed" waits for the reach to end and its observed end point.
    c.anticipation_handover = ("predicted", "observed")
    c.chunk_size = 256          # episodes per MuJoCo C rollout call (memory bound)
    c.video_episodes = 3        # handovers rendered to handovers.gif (0: none)
    c.video_fps = 20            # frames per second of simulated time in the GIF
    return c


def check_config(config: config_dict.ConfigDict) -> None:
    """Raises ``ValueError`` naming the field for an unusable stress config (with its
    ``stress``, ``gate`` and ``robot`` sections)."""
    for section in ("stress", "gate", "robot"):
        if section not in config:
            raise ValueError(f"the config has no {section!r} section; use configs/stress.py "
                             "or add robot.default_config(), gate.default_config() and "
                             "stress.default_config() to yours")
    s = config.stress
    if s.backend not in BACKENDS:
        raise ValueError(f"stress.backend must be one of {BACKENDS}, got {s.backend!r}")
    if int(s.episodes) < 1 or int(s.pool_per_intention) < 1:
        raise ValueError("stress.episodes and stress.pool_per_intention must be positive")
    for name, level in s.noise_levels.items():
        unknown = sorted(set(level) - set(NOISE_FIELDS))
        if unknown:
            raise ValueError(f"stress.noise_levels.{name}: unknown settings {unknown}; "
                             f"known: {list(NOISE_FIELDS)}")
    if not s.noise_levels:
        raise ValueError("stress.noise_levels must hold at least one level")
    for field in ("dropout", "corrupt_fraction", "unreachable_fraction"):
        if not 0 <= s[field] <= 1:
            raise ValueError(f"stress.{field} must lie in [0, 1], got {s[field]}")
    if any(not 0 < c <= 1 for c in s.coverages):
        raise ValueError(f"stress.coverages must lie in (0, 1], got {s.coverages}")
    unknown = sorted(set(s.measures) - set(metrics.CONFIDENCE_MEASURES))
    if unknown:
        raise ValueError(f"stress.measures: unknown {unknown}; use {metrics.CONFIDENCE_MEASURES}")
    if int(s.calibration_episodes) < 1 or int(s.seeds) < 1:
        raise ValueError("stress.calibration_episodes and stress.seeds must be positive")
    if s.deploy not in DEPLOY:
        raise ValueError(f"stress.deploy must be one of {DEPLOY}, got {s.deploy!r}")
    for alpha in (*s.alphas, s.alpha):
        if not 0 < alpha <= 1:
            raise ValueError(f"stress.alphas and stress.alpha must lie in (0, 1], got {alpha}")
    if not 0 < s.delta < 1:
        raise ValueError(f"stress.delta must lie in (0, 1), got {s.delta}")
    fractions = tuple(float(f) for f in s.anticipation_fractions)
    if (not fractions or fractions[-1] != 1.0 or any(not 0 <= f <= 1 for f in fractions)
            or any(b <= a for a, b in zip(fractions, fractions[1:], strict=False))):
        raise ValueError(f"stress.anticipation_fractions must rise within [0, 1] and end at "
                         f"1.0 (the reach's end), got {list(s.anticipation_fractions)}")
    modes = tuple(s.anticipation_handover)
    if not modes or any(m not in HANDOVER_MODES for m in modes) or len(set(modes)) < len(modes):
        raise ValueError(f"stress.anticipation_handover must list distinct modes of "
                         f"{HANDOVER_MODES}, got {list(modes)}")
    if int(s.anticipation_thresholds) < 2:
        raise ValueError(f"stress.anticipation_thresholds must be at least 2, got "
                         f"{s.anticipation_thresholds}")
    for method in (s.fusion, *s.compare_fusion):
        if method not in FUSION:
            raise ValueError(f"stress.fusion and stress.compare_fusion take {FUSION}, got "
                             f"{method!r}")
    if s.fusion != "iop" and s.reliability:
        raise ValueError("stress.fusion and stress.reliability exclude each other: fit here "
                         "or load a parameter file, not both")
    if s.anticipate and (s.fusion == "context" or s.mix_levels):
        raise ValueError("stress.anticipate works with one level per episode and without "
                         "context fusion: quality signals exist for whole observations only")
    gate_lib.check_config(config.gate)
    if s.reliability and not Path(s.reliability).is_file():
        raise ValueError(f"stress.reliability: {s.reliability}: no such file (a parameter "
                         "file of `jaxintent reliability fit`, or empty for the IOP)")
