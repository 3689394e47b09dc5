"""``jaxintent gesture``: fit the interaction-primitive mixture, plot it or evaluate it.

The data come from a saved dataset (``--data``, as written by ``jaxintent world
generate``) or, without one, are generated from the config's ``world.gesture`` section:
demonstrations from ``seed`` and ``world.episodes_per_intention`` test reaches per
intention from ``seed + 1`` (reaches only; a whole dataset also synthesises speech).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from jaxintent.config import add_config_arguments


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="gesture_command", metavar="ACTION", required=True)
    plot = sub.add_parser(
        "plot", help="figure of the learned primitives and a conditioned robot trajectory",
        description="Fit the interaction-primitive mixture (one probabilistic movement "
        "primitive over human wrist and robot joints per intention) on the demonstrations "
        "and draw it: the human primitives with their demonstrations, and the robot "
        "handovers conditioned on observed reaches of one intention.")
    evaluate = sub.add_parser(
        "evaluate", help="accuracy, mean entropy and score difference on the test reaches",
        description="Fit the interaction-primitive mixture on the demonstrations and "
        "classify the test reaches by their intention: print the accuracy, the mean "
        "entropy (nats) and the mean score difference of the predicted distributions.")
    for p in (plot, evaluate):
        p.add_argument("--data", type=Path, default=None,
                       help="a dataset directory (default: generate reaches from the config)")
        add_config_arguments(p, example="gesture.num_basis=8")
    plot.add_argument("--out", type=Path, default=Path("runs/gesture/primitives.png"),
                      help="image file (default: runs/gesture/primitives.png)")
    plot.add_argument("--intention", default=None,
                      help="intention whose conditioned handovers are drawn (default: first)")
    evaluate.add_argument("--json", action="store_true", help="print JSON")


def _data(args, config):
    """(scenario, training reaches, test reaches) from --data or the config."""
    import numpy as np

    from jaxintent.scenario import Scenario
    from jaxintent.world import reaching

    if args.data is not None:
        from jaxintent import data

        dataset = data.load(args.data)
        if dataset.gesture is None or dataset.gesture.robot is None:
            raise ValueError(f"{args.data}: the dataset has no gesture demonstrations with "
                             "robot trajectories")
        test = dataset.episodes.gesture if dataset.episodes is not None else None
        return dataset.scenario, dataset.gesture, test
    scenario = Scenario.from_dict(config.scenario.to_dict())
    world = config.world
    demos = reaching.generate_demonstrations(scenario, world.gesture,
                                             np.random.default_rng(config.seed))
    labels = np.repeat(np.arange(scenario.num_intentions), world.episodes_per_intention)
    test = reaching.generate_reaches(scenario, world.gesture, labels,
                                     np.random.default_rng(config.seed + 1))
    return scenario, demos, test


def run(args: argparse.Namespace) -> int:
    from jaxintent import gesture
    from jaxintent.config import load_config

    try:
        config = load_config(args.config, args.overrides)
        scenario, demos, test = _data(args, config)
        params = gesture.fit(demos, scenario, config.gesture)
        if args.gesture_command == "plot":
            from jaxintent import plots  # matplotlib only for the figure

            intention = (0 if args.intention is None
                         else scenario.intention_index(args.intention))
            path = plots.save(plots.gesture_primitives(params, demos, scenario,
                                                       intention=intention), args.out)
            print(f"wrote {path}")
            return 0
        if test is None:
            raise ValueError(f"{args.data}: the dataset has no test episodes")
        return _evaluate(params, test, config, args.json)
    except ValueError as e:
        print(f"jaxintent gesture {args.gesture_command}: {e}", file=sys.stderr)
        return 1


def _evaluate(params, test, config, as_json: bool) -> int:
    import jax.numpy as jnp
    import numpy as np

    from jaxintent import gesture, metrics

    log_probs = jnp.stack([gesture.predict_log_proba(
        params, x, min_samples=config.gesture.min_samples) for x in test.human])
    result = {"reaches": len(test.labels),
              "accuracy": float(metrics.accuracy(log_probs, test.labels)),
              "mean_entropy_nats": float(np.mean(metrics.entropy(log_probs))),
              "mean_score_difference": float(np.mean(metrics.score_difference(log_probs)))}
    if as_json:
        print(json.dumps(result))
    else:
        for name, value in result.items():
            print(f"{name:24s}{value:.4g}" if isinstance(value, float) else f"{name:24s}{value}")
    return 0
