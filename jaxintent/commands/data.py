"""``jaxintent data import DIR --out OUT``: a plain folder of WAV and CSV files as a dataset."""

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

A label is the file name up to its last underscore: stand_up_0.csv is "stand_up".
CSV files may start with one header line."""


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
    imp.add_argument("--scenario", default="default", metavar="CONFIG",
                     help="a shipped config name or a .py config file whose scenario the "
                     "intention and object names must belong to (default: default)")
    imp.add_argument("--tracker-rate", type=float, default=TRACKER_RATE, metavar="HZ",
                     help=f"sample rate of reach/ files (default: {TRACKER_RATE:g})")
    imp.add_argument("--gaze-rate", type=float, default=GAZE_RATE, metavar="HZ",
                     help=f"sample rate of gaze/ files (default: {GAZE_RATE:g})")
    imp.add_argument("--overwrite", action="store_true", help="replace an existing dataset")


def run(args: argparse.Namespace) -> int:
    from jaxintent import data
    from jaxintent.commands.world import check_out
    from jaxintent.config import load_config
    from jaxintent.scenario import Scenario

    t0 = time.perf_counter()
    try:
        check_out(args.out, args.overwrite, "replace it")  # the rule of `world generate`
        _check_apart(args.dir, args.out)
        scenario = Scenario.from_dict(load_config(args.scenario).scenario)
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
    print("no test or calibration episodes (they have no folder form): `jaxintent reproduce` "
          "needs them; train single modalities with their own fit functions")
    return 0


def _check_apart(source: Path, out: Path) -> None:
    src, dst = source.resolve(), out.resolve()
    # --overwrite replaces OUT wholesale: never let that be, or hold, the recordings.
    if dst == src or src.is_relative_to(dst) or dst.is_relative_to(src):
        raise ValueError(f"--out {out}: must lie outside {source} (and not contain it)")
