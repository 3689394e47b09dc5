"""Wall-clock timings of named stages, for the ``timing_s`` section of every result file.

    timings = Timings()
    with timings.timed("train"):
        ...
    timings.rounded()        # {"train": 12.345}

One helper instead of hand-placed ``perf_counter`` pairs; a stage timed twice adds up.
Each stage, as it ends, is also a DEBUG record of the ``jaxintent.timing`` logger whose
``stage`` and ``seconds`` attributes say which and how long, so a caller can follow a long
run while it goes (``benchmarks/stress.py`` keeps a partial record that way).
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Iterator

log = logging.getLogger("jaxintent.timing")


class Timings:
    """Seconds spent per named stage, in the order the stages first ran."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._start = time.perf_counter()

    @contextlib.contextmanager
    def timed(self, name: str) -> Iterator[None]:
        """Adds the wall time of the ``with`` block to stage ``name``."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            seconds = time.perf_counter() - t0
            self.seconds[name] = self.seconds.get(name, 0.0) + seconds
            log.debug("%s: %.3f s", name, seconds, extra={"stage": name, "seconds": seconds})

    def total(self) -> float:
        """Seconds since this object was made."""
        return time.perf_counter() - self._start

    def update(self, seconds: dict[str, float]) -> None:
        """Adds stages measured elsewhere (e.g. by an earlier stage's own ``Timings``)."""
        for name, value in seconds.items():
            self.seconds[name] = self.seconds.get(name, 0.0) + float(value)

    def rounded(self, digits: int = 3, *, total: bool = False) -> dict[str, float]:
        """The stages, rounded for JSON; ``total=True`` appends ``"total"``."""
        out = {k: round(v, digits) for k, v in self.seconds.items()}
        if total:
            out["total"] = round(self.total(), digits)
        return out
