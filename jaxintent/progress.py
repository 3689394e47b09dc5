"""Progress of long work: a bar on a terminal, plain lines in a pipe or a log file.

``tqdm`` redraws its bar with carriage returns, which a pipe, ``tee`` or a CI log keeps as
one ever-growing line. :func:`bar` gives the usual bar when standard error is a terminal
and otherwise a line at the start, one every ``every`` seconds, and one at the end::

    with progress.bar(total=400, desc="speech res8-narrow", unit="step") as b:
        for _ in range(400):
            b.update()
"""

from __future__ import annotations

import sys
from collections.abc import Iterable

from tqdm import tqdm

EVERY = 15.0   # s between lines when standard error is not a terminal


def bar(iterable: Iterable | None = None, *, total: int | None = None, desc: str = "",
        unit: str = "it", disable: bool = False, leave: bool = True,
        every: float = EVERY) -> tqdm:
    """A ``tqdm`` progress bar writing to standard error, line-wise where it is no terminal.

    Args:
      iterable: what to iterate over, or ``None`` for a bar advanced by ``update``.
      total: the number of steps (``len(iterable)`` by default).
      desc: what is running.
      unit: what a step is.
      disable: no output at all (``progress=False`` in the library's functions).
      leave: keep the finished bar on a terminal.
      every: seconds between lines when standard error is not a terminal.
    """
    stream = sys.stderr
    if disable or stream is None:
        return tqdm(iterable, total=total, disable=True)
    if _is_terminal(stream):
        return tqdm(iterable, total=total, desc=desc, unit=unit, leave=leave, file=stream)
    return _Lines(iterable, total=total, desc=desc, unit=unit, file=stream, mininterval=every,
                  maxinterval=every, bar_format=_LINE)


_LINE = "{desc}: {n_fmt}/{total_fmt} {unit} [{elapsed} elapsed, {remaining} left]{postfix}"


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or file-less stream
        return False


class _Lines(tqdm):
    """A tqdm that writes each refresh as one line instead of redrawing one."""

    # tqdm's own attributes (set by its __init__; tqdm ships no types)
    disable: bool
    n: int
    last_print_n: int

    def display(self, msg=None, pos=None):
        del pos
        self.fp.write((msg or self.__str__()).strip() + "\n")
        self.fp.flush()
        return True

    # A new postfix or description shows in the next timed line, not in a line of its own.
    def set_postfix(self, ordered_dict=None, refresh=True, **kwargs):
        del refresh
        super().set_postfix(ordered_dict, refresh=False, **kwargs)

    def set_postfix_str(self, s="", refresh=True):
        del refresh
        super().set_postfix_str(s, refresh=False)

    def set_description(self, desc=None, refresh=True):
        del refresh
        super().set_description(desc, refresh=False)

    def close(self):
        if not self.disable and self.n != self.last_print_n:
            self.display()  # the last count, once
            self.last_print_n = self.n
        self.disable = True  # tqdm's own close would draw again
        super().close()
