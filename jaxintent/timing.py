"""Wall-clock timings of named stages, for the ``timing_s`` section of every result file.

For example::

    timings = Timings()
    with timings.timed("train"):
        ...
    timings.rounded()        # {"train": 12.345}

One helper instead of hand-placed ``perf_counter`` pairs; a stage timed twice adds up.
``Timings(announce=True)`` also says, as INFO records of the ``jaxintent`` logger, when
each stage starts and how long it took (what ``jaxintent reproduce`` prints between its
progress bars, so a long run is never silent for long).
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

    def __init__(self, *, announce: bool = False):
        self.seconds: dict[str, float] = {}
        self.announce = announce
        self._start = time.perf_counter()

    @contextlib.contextmanager
    def timed(self, name: str) -> Iterator[None]:
        """Adds the wall time of the ``with`` block to stage ``name``."""
        t0 = time.perf_counter()
        if self.announce:
            log.info("%s …", name.replace("_", " "))
        try:
            yield
        finally:
            seconds = time.perf_counter() - t0
            self.seconds[name] = self.seconds.get(name, 0.0) + seconds
            log.log(logging.INFO if self.announce else logging.DEBUG, "%s: %.1f s",
                    name.replace("_", " "), seconds,
                    extra={"stage": name, "seconds": seconds})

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
