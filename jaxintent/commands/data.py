"""``jaxintent data import DIR --out OUT``: a plain folder of WAV and CSV files as a dataset;
``jaxintent data export DATASET --out DIR``: a dataset in that folder layout."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from jaxintent.data.types import GAZE_RATE, TRACKER_RATE

LAYOUT = """\
layout of DIR (every folder optional; see the README, "Your own recordings"):
  keywords/<speaker>/<word>_<n>.wav   1 s keyword / unknown-word clips, 16 kHz mono 16-bit
  noise/<kind>_<n>.wav or <kind>.wav  background noise, at least 1 s each
  reach/<intention>_<n>.csv           x,y,z wrist positions (m) per row, --tracker-rate Hz
  robot/<intention>_<n>.csv           7 joint angles (rad) per row, paired with reach/ by name
  gaze/<intention>_<n>.csv            dx,dy,dz,eye_x,eye_y,eye_z per row, --gaze-rate Hz;
                                      empty cells are dropouts; equal row counts
  objects/<intention>_<n>.csv         rows object,x,y,z; objects not listed were not seen
                                      (a file with only its header: none was)
  episodes/test/<intention>_<n>/      one multimodal test episode: sentence.wav (the
                                      command, 16 kHz mono 16-bit), reach.csv, gaze.csv,
                                      objects.csv as above, and optionally episode.json:
                                      {"speaker": "p03", "text": "...", "start":
                                      {"speech": s, "gesture": s, "gaze": s}} (the time of
                                      each recording's first sample on the episode's clock)
  episodes/calibration/<intention>_<n>/   the same, for fitting fusion (other speakers)

A label is the file (or episode folder) name up to its last underscore: stand_up_0.csv
is "stand_up". CSV files are UTF-8 and may start with one header line.
`jaxintent data export` writes any dataset (e.g. the simulated kitchen) in this layout.
`jaxintent world scenario` lists a scenario's intention and object names."""


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="data_command", metavar="ACTION", required=True)
    imp = sub.add_parser(
        "import", help="read a folder of WAV and CSV recordings and save it as a dataset",
        description="Read a folder of WAV and CSV recordings, check it against a scenario\n"
        "and save it in the dataset format (what `jaxintent world generate` writes).",
        epilog=LAYOUT,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    imp.add_argument("dir", type=Path, help="the folder of recordings")
    imp.add_argument("--out", type=Path, required=True, help="dataset directory to write")
    imp.add_argument("--scenario", default="default", metavar="SCENARIO",
                     help="a .py file defining get_scenario() (or a config, whose scenario "
                     "is taken), or a shipped name, whose intention and object names the "
                     "recordings use; `jaxintent world scenario` lists them (default: "
                     "default, the kitchen)")
    imp.add_argument("--tracker-rate", type=float, default=TRACKER_RATE, metavar="HZ",
                     help=f"sample rate of reach/ files (default: {TRACKER_RATE:g})")
    imp.add_argument("--gaze-rate", type=float, default=GAZE_RATE, metavar="HZ",
                     help=f"sample rate of gaze/ files (default: {GAZE_RATE:g})")
    imp.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    exp = sub.add_parser(
        "export", help="write a dataset in the plain folder layout that `import` reads",
        description="Write a dataset (e.g. one `jaxintent world generate` made) as plain\n"
        "WAV and CSV folders, the layout `jaxintent data import` reads: an example to\n"
        "follow with your own recordings, or a dataset to inspect in ordinary tools.\n"
        "Keyword clips cut from sentences have no folder form and are left out.",
        epilog=LAYOUT, formatter_class=argparse.RawDescriptionHelpFormatter)
    exp.add_argument("dataset", type=Path, help="the dataset directory")
    exp.add_argument("--out", type=Path, required=True, help="folder to write")
    exp.add_argument("--overwrite", action="store_true", help="replace an existing folder")


def run(args: argparse.Namespace) -> int:
    return (_export if args.data_command == "export" else _import)(args)


def _import(args: argparse.Namespace) -> int:
    from jaxintent import data
    from jaxintent.commands.world import check_out
    from jaxintent.config import load_scenario
    from jaxintent.data import coverage
    from jaxintent.scenario import Scenario, uncovered

    t0 = time.perf_counter()
    try:
        check_out(args.out, args.overwrite, "replace it")  # the rule of `world generate`
        _check_apart(args.dir, args.out)
        scenario = Scenario.from_dict(load_scenario(args.scenario).to_dict())
        dataset = data.from_folders(args.dir, scenario, tracker_rate=args.tracker_rate,
                                    gaze_rate=args.gaze_rate,
                                    provenance={"scenario": str(args.scenario)})
        # An existing folder is empty here unless --overwrite was given.
        data.save(dataset, args.out, overwrite=args.out.exists())
    except ValueError as e:
        print(f"jaxintent data import: {e}", file=sys.stderr)
        return 1
    print(f"wrote {args.out} from {args.dir} in {time.perf_counter() - t0:.1f} s")
    print(data.summary(dataset))
    for part, counts in coverage.coverage(dataset).items():
        gaps = uncovered(scenario, counts)
        if gaps:
            print(f"{part}: no examples of {gaps}; training needs every intention of the "
                  "scenario (see docs/scenarios.md for a scenario of only those you recorded)")
    missing = [f"{name}/" for name in ("keywords", "reach", "gaze", "objects",
                                       "episodes/test", "episodes/calibration")
               if not (args.dir / name).is_dir()]
    if missing:
        print(f"no {', '.join(missing)}: `jaxintent reproduce --data {args.out}` needs every "
              "part; train single modalities with their own fit functions")
    else:
        print(f"next: jaxintent reproduce --data {args.out}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from jaxintent import data

    t0 = time.perf_counter()
    try:
        _check_apart(args.dataset, args.out)
        counts = data.to_folders(data.load(args.dataset), args.out, overwrite=args.overwrite)
    except ValueError as e:
        print(f"jaxintent data export: {e}", file=sys.stderr)
        return 1
    print(f"wrote {args.out} from {args.dataset} in {time.perf_counter() - t0:.1f} s: "
          + ", ".join(f"{n} {what}" for what, n in counts.items()))
    return 0


def _check_apart(source: Path, out: Path) -> None:
    src, dst = source.resolve(), out.resolve()
    # --overwrite replaces OUT wholesale: never let that be, or hold, the recordings.
    if dst == src or src.is_relative_to(dst) or dst.is_relative_to(src):
        raise ValueError(f"--out {out}: must lie outside {source} (and not contain it)")
