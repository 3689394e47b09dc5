"""Tolerances in one place, aware of dtype (after equinox tests/helpers.py)."""

from __future__ import annotations

import contextlib
import importlib.util
import sys
from pathlib import Path

import numpy as np

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"

# (rtol, atol) by dtype of the value under test.
TOLERANCES = {
    np.dtype(np.float32): (1e-5, 1e-6),
    np.dtype(np.float64): (1e-10, 1e-12),
}


def assert_close(actual, expected, *, rtol: float | None = None, atol: float | None = None,
                 err_msg: str = ""):
    """``np.testing.assert_allclose`` with defaults chosen by ``actual``'s dtype."""
    actual = np.asarray(actual)
    default_rtol, default_atol = TOLERANCES.get(actual.dtype, (1e-5, 1e-6))
    np.testing.assert_allclose(
        actual, np.asarray(expected),
        rtol=default_rtol if rtol is None else rtol,
        atol=default_atol if atol is None else atol, err_msg=err_msg)


def smoke_gesture(reaches_per_intention: int, demos_per_intention: int | None = None):
    """The smoke world's gesture set-up: ``(scenario, config, demos, test, params)``.

    Demonstrations come from ``default_rng(0)`` (``demos_per_intention`` of them per
    intention, default the smoke config's), the interaction primitives are fitted on them,
    and ``reaches_per_intention`` test reaches per intention come from ``default_rng(1)``.
    """
    from jaxintent import gesture
    from jaxintent.config import load_config
    from jaxintent.scenario import Scenario
    from jaxintent.world import reaching

    config = load_config("smoke")
    if demos_per_intention is not None:
        config.world.gesture.demos_per_intention = demos_per_intention
    scenario = Scenario.from_dict(config.scenario.to_dict())
    demos = reaching.generate_demonstrations(scenario, config.world.gesture,
                                             np.random.default_rng(0))
    labels = np.repeat(np.arange(scenario.num_intentions), reaches_per_intention)
    test = reaching.generate_reaches(scenario, config.world.gesture, labels,
                                     np.random.default_rng(1))
    return scenario, config, demos, test, gesture.fit(demos, scenario, config.gesture)


def load_benchmark(name: str):
    """The script ``benchmarks/<name>.py`` as a module. ``benchmarks/`` is a folder of
    scripts, not a package: the file is imported by its path, with the folder on
    ``sys.path`` meanwhile (the scripts import ``_common`` and each other by name)."""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        spec = importlib.util.spec_from_file_location(f"benchmark_{name}",
                                                      BENCHMARKS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(BENCHMARKS))
    return module


@contextlib.contextmanager
def count_traces(*names: str):
    """The jaxpr traces of jitted functions inside the block, through JAX's public
    monitoring events: a list of the traced functions' names, those of ``names`` only if
    given (only a call from outside any trace records one: a function jitted inside
    another is traced with it)."""
    import jax

    traced: list[str] = []

    def listener(event, duration, **kwargs):
        del duration
        if event == "/jax/core/compile/jaxpr_trace_duration" and (
                not names or kwargs.get("fun_name") in names):
            traced.append(kwargs.get("fun_name", "?"))

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        yield traced
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)


# End-to-end runs as small as the smoke config goes: the fewest examples each fit accepts
# (5 for the SVMs' 5-fold Platt fit, 2 demonstrations for the covariances, each word said
# once in one style), one epoch, and no learned fusion or degraded conditions
# (tests/apps/test_reproduce.py covers those on the kitchen). Four keywords make fewer clips
# than one batch of 32.
SMALLEST = ["speech.batch_size=16", "speech.epochs=1", "reliability.methods=()",
            "reliability_conditions={}", "reliability_mixed={}",
            "world.gaze.recordings_per_intention=5", "world.objects.placements_per_intention=5",
            "world.gesture.demos_per_intention=2", "world.speech.repetitions=1",
            "world.speech.styles_per_speaker=1"]
