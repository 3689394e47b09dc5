"""jaxintent.progress: a bar on a terminal, whole lines (no carriage returns) elsewhere."""

import io
import sys

from jaxintent import progress


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_pipe_gets_whole_lines_at_the_start_the_interval_and_the_end(monkeypatch):
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    with progress.bar(total=4, desc="speech res8", unit="step", every=3600) as b:
        for _ in range(4):
            b.update()
            b.set_postfix(loss="0.5")  # no line of its own
    text = sys.stderr.getvalue()
    assert "\r" not in text
    assert text.splitlines() == [
        "speech res8: 0/4 step [00:00 elapsed, ? left]",
        "speech res8: 4/4 step [00:00 elapsed, 00:00 left], loss=0.5"]
    assert list(progress.bar(range(3), desc="world", every=3600)) == [0, 1, 2]
    assert sys.stderr.getvalue().splitlines()[-1].startswith("world: 3/3 it")


def test_a_terminal_gets_tqdm_and_disable_gets_nothing(monkeypatch):
    monkeypatch.setattr(sys, "stderr", _Terminal())
    with progress.bar(total=2, desc="pool") as b:
        b.update(2)
    assert "\r" in sys.stderr.getvalue()
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    with progress.bar(total=2, desc="pool", disable=True) as b:
        b.update(2)
    assert sys.stderr.getvalue() == ""
