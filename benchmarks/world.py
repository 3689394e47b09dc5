"""World generation: ``jaxintent.world.generate`` with parallel speech synthesis.

The peer is the serial generation itself (``workers=1``, everything in this process):
both make the whole dataset of the default config (``configs/default.py``, every part),
in the same process, and must give the same bytes (every array compared) before the
times count. One run each (a world takes a minute or more); the parallel figure includes
starting the worker processes, which the first parallel call does.

    python benchmarks/world.py --quick               # workers 1 and 2
    python benchmarks/world.py --workers 1 2 4       # any counts; the first is the peer
"""

from __future__ import annotations

import dataclasses
import time

import _common
import _world_rows
import numpy as np

from jaxintent import world
from jaxintent.config import load_config
from jaxintent.world import _pool

WORKERS = {"quick": (1, 2), "full": (1, 2, 4, 8)}


def arrays(value, name=""):
    """Every array of a dataset, by its path."""
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            if f.name != "scenario":
                yield from arrays(getattr(value, f.name), f"{name}.{f.name}")
    elif isinstance(value, tuple) and not hasattr(value, "_fields"):
        for i, item in enumerate(value):
            yield from arrays(item, f"{name}[{i}]")
    elif isinstance(value, np.ndarray):
        yield name, value


def main() -> None:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--config", default="default")
    p.add_argument("--workers", type=int, nargs="+", default=None,
                   help="worker counts to time (default by preset); the first is the peer")
    args = p.parse_args()
    counts = tuple(args.workers or WORKERS[args.preset])
    config = load_config(args.config)
    result = _common.Result(args.out, rows=_world_rows.table)
    rows, reference = [], None
    for workers in counts:
        start = time.perf_counter()
        dataset = world.generate(config, progress=False, workers=workers)
        seconds = time.perf_counter() - start
        _pool.shutdown()  # the next count starts its own workers, inside its figure
        got = dict(arrays(dataset))
        if reference is None:
            reference = got
        else:
            assert got.keys() == reference.keys()
            for name, value in reference.items():
                np.testing.assert_array_equal(got[name], value, err_msg=name)
        rows.append({"workers": workers, "seconds": seconds,
                     "speedup": rows[0]["seconds"] / seconds if rows else 1.0})
        print(f"workers={workers}: {seconds:.1f} s", flush=True)
        result.save("world", {"config": args.config, "preset": args.preset,
                              "identical_bytes": True, "rows": rows,
                              "complete": len(rows) == len(counts)})


if __name__ == "__main__":
    main()
