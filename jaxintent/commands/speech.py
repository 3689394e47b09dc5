"""``jaxintent speech train`` / ``jaxintent speech predict FILE.wav``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from jaxintent.config import add_config_arguments

DEFAULT_MODEL = Path("runs/speech.msgpack")


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="speech_command", metavar="ACTION", required=True)
    train = sub.add_parser("train", help="train the keyword spotter and save it",
                           description="Trains the keyword spotter on a dataset's keyword "
                           "clips (or, without --data, on freshly synthesised ones) and "
                           "saves the best dev checkpoint.")
    add_config_arguments(train, example="speech.model=cnn-trad-pool2")
    train.add_argument("--data", type=Path, default=None,
                       help="dataset directory (jaxintent world generate); default: "
                       "synthesise the config's keyword clips")
    train.add_argument("--seed", type=int, default=None, help="overrides the config's seed")
    train.add_argument("--out", type=Path, default=DEFAULT_MODEL,
                       help=f"checkpoint to write (default: {DEFAULT_MODEL})")
    train.add_argument("--quiet", action="store_true", help="no progress display")
    predict = sub.add_parser("predict", help="print the intention distribution of a sentence",
                             description="Prints the intention distribution of a command "
                             "sentence (16 kHz mono 16-bit PCM WAV) as `jaxintent fuse` "
                             "prints a fused one: each intention's probability, the most "
                             "probable intention (or the tie), entropy and score "
                             "difference.")
    predict.add_argument("wav", type=Path, metavar="FILE.wav")
    which = predict.add_mutually_exclusive_group()
    which.add_argument("--model", type=Path, default=None,
                       help=f"checkpoint from 'speech train' (default: {DEFAULT_MODEL})")
    which.add_argument("--classifiers", type=Path, default=None, metavar="RUN",
                       help="the keyword spotter a finished run saved (RUN/classifiers), "
                       "e.g. runs/default after `jaxintent reproduce`")
    predict.add_argument("--json", action="store_true", help="print the result as JSON")


def run(args: argparse.Namespace) -> int:
    try:
        return _train(args) if args.speech_command == "train" else _predict(args)
    except ValueError as e:
        print(f"jaxintent speech {args.speech_command}: {e}", file=sys.stderr)
        return 1


def _train(args) -> int:
    import jax
    import numpy as np

    from jaxintent import data, speech
    from jaxintent.config import load_config
    from jaxintent.scenario import Scenario
    from jaxintent.world import speech as world_speech

    config = load_config(args.config, args.overrides)
    seed = int(config.seed if args.seed is None else args.seed)
    if args.data is not None:
        dataset = data.load(args.data)
        scenario, clips = dataset.scenario, dataset.keywords
        if clips is None:
            raise ValueError(f"{args.data}: the dataset holds no keyword clips")
    else:
        scenario = Scenario.from_dict(config.scenario.to_dict())
        t0 = time.perf_counter()
        clips = world_speech.synthesize_keywords(scenario, config.world.speech,
                                                 np.random.default_rng(seed))
        windows = int(np.sum(~clips.isolated()))
        print(f"synthesised {len(clips.audio) - windows} keyword clips and {windows} "
              f"sentence windows in {time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    model = speech.fit(clips, scenario, config.speech, key=jax.random.key(seed),
                       progress=not args.quiet)
    r = model.record
    print(f"trained {model.name} in {time.perf_counter() - t0:.1f} s: dev accuracy "
          f"{r.dev_accuracy[r.best_epoch]:.3f} (epoch {r.best_epoch + 1} of "
          f"{len(r.dev_accuracy)}), test-speaker keyword accuracy {r.test_accuracy:.3f}"
          + ("" if r.sentence_window_test_accuracy is None else
             f", on their sentence windows {r.sentence_window_test_accuracy:.3f}"))
    print(f"wrote {speech.save(model, args.out)}")
    return 0


def _predict(args) -> int:
    """The sentence's intention distribution, printed as ``jaxintent fuse`` prints one."""
    import json

    from jaxintent import data, speech
    from jaxintent.commands import _distribution

    path = args.model or DEFAULT_MODEL
    if args.classifiers is not None:
        from jaxintent.pipeline import checkpoint_file

        path = checkpoint_file(args.classifiers, "speech")
    model = speech.load(path)
    log_p = speech.predict_log_proba(model, data.read_wav(args.wav))
    result = {"file": str(args.wav), "model": str(path),
              **_distribution.summarise(model.intentions, log_p)}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"{args.wav}: intentions by the {model.name} keyword spotter of {path}")
    print("\n".join(_distribution.lines(result)))
    return 0
