"""The ``gesture`` config section: the gesture model's hyper-parameters and their check."""

from __future__ import annotations

from ml_collections import config_dict

PRIORS = ("uniform", "frequency")
PREFIX_COVARIANCES = ("pooled", "per_intention")  # gesture.prefix_covariance


def default_config() -> config_dict.ConfigDict:
    """Hyper-parameters of the gesture model, each with the reason for its value."""
    c = config_dict.ConfigDict()
    c.num_basis = 10          # per dof: a reach is one smooth stroke; 10 bases fit it to < 1 mm
    c.basis_width = 0.06      # phase units, about half the centre spacing 1/9: neighbours
    #                           overlap (0.66 at the midpoint), so the fit stays smooth
    c.ridge = 1e-4            # λ of the weight regression: small against ΦᵀΦ (entries ≈ T/B),
    #                           it only keeps the solve well posed in float32
    c.covariance_regularization = 1e-6  # ε on the weight covariance (m² or rad²): 30 demos
    #                           cannot span 100 weights; 1 mm / 1 mrad of slack is far below
    #                           the demonstrated spread (centimetres, tenths of radians)
    c.observation_noise = 0.005  # m per axis, R: the last tracked point differs from the
    #                           primitive's end by marker noise, tremor and fit error (mm)
    c.time_samples = 100      # phase grid for demos and conditioned robot trajectories:
    #                           about one sample per tracker frame of a 1 s reach
    c.min_samples = 12        # a recording of fewer samples (0.1 s at 120 Hz) is no reach
    c.prior = "uniform"       # "uniform" or "frequency" (class frequencies of the demos):
    #                           the kitchen intentions are equally likely a priori
    # Streaming (prefix_posterior), chosen on training demonstrations: _partial.py, its docstring.
    c.prefix_points = 4       # used of a prefix, evenly spaced, the latest always: fewer
    #                           lose phase accuracy, more cost [3P, 3P] solves for little
    c.min_prefix_samples = 12  # as min_samples: in 0.1 s a reach covers < 1 % of its path
    c.duration_hypotheses = 15  # per intention; 9 to 25 gave the same, 15 leaves a margin
    c.duration_range_std = 3.0  # the grid spans ±3 prior std of log duration (99.7 %)
    c.prefix_covariance = "pooled"  # or "per_intention": one human path covariance, the
    #                           mean of the K Σ_k (each k keeps its μ_k). Σ_k fitted on 24-30
    #                           demos make mid-path points add spurious evidence; held-out
    #                           log-loss 0.873 against 0.959 nats, each at its best noise
    c.prefix_noise = 0.005    # m per axis, R: what the primitive cannot represent of a new
    #                           reach (tracker jitter is < 1 mm); best held-out log-loss
    #                           with the pooled covariance (per intention it was 0.012)
    return c


def _check_config(config) -> None:
    if config.prior not in PRIORS:
        raise ValueError(f"gesture.prior must be one of {PRIORS}, got {config.prior!r}")
    if config.prefix_covariance not in PREFIX_COVARIANCES:
        raise ValueError(f"gesture.prefix_covariance must be one of {PREFIX_COVARIANCES}, "
                         f"got {config.prefix_covariance!r}")
    for field in ("num_basis", "time_samples", "min_samples"):
        if int(config[field]) < 2:
            raise ValueError(f"gesture.{field} must be at least 2, got {config[field]}")
    for field in ("basis_width", "observation_noise", "prefix_noise"):
        if not config[field] > 0:
            raise ValueError(f"gesture.{field} must be positive, got {config[field]}")
    for field in ("prefix_points", "min_prefix_samples", "duration_hypotheses"):
        if int(config[field]) != config[field] or int(config[field]) < 1:
            raise ValueError(f"gesture.{field} must be a positive integer, got {config[field]!r}")
    if not config.duration_range_std >= 0:  # 0: all hypotheses at the prior's median
        raise ValueError(f"gesture.duration_range_std must be non-negative, got "
                         f"{config.duration_range_std}")
