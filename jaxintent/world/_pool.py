"""Worker processes that speak the world's utterances in parallel, bytes unchanged.

A generator draws every utterance's parameters from its ``rng`` in its own order and
hands them over as an :class:`~jaxintent.world._espeak.Utterance`;
:func:`~jaxintent.world._espeak.utter` is a pure function of it, so who speaks it, and
when, does not change a byte. ``workers=1`` speaks each utterance in this process when it
is submitted (:class:`Inline`, no process started); more workers are plain interpreters
running ``_espeak.py`` as a script (:class:`Workers`). They are not ``multiprocessing``
children: its "spawn" and "forkserver" children import the parent's ``__main__`` and
the package of every pickled function, and ``jaxintent/__init__`` imports JAX; these
load numpy, scipy.signal and eSpeak NG only, are never forked from a process with JAX
threads, and exit when their pipe closes, so neither Ctrl-C nor a killed parent leaves
one behind. The pool starts on first use, is reused by every later generator of the
process and is closed at exit (or at once if a generator fails or is interrupted).

Scheduling: a generator whose next draw waits on a waveform (a sentence's noise floor is
as long as the sentence) runs as a *chain* (:meth:`Workers.chain`): its utterances are
urgent, and one worker is kept free for them while background work (utterances whose
results are needed only later, :meth:`Workers.map`) takes the others.
"""

from __future__ import annotations

import atexit
import collections
import concurrent.futures
import contextlib
import os
import pickle
import subprocess
import sys
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future
from typing import IO, TypeVar

from jaxintent.world import _espeak
from jaxintent.world._espeak import Utterance, utter

T = TypeVar("T")
ENV_WORKERS = "JAXINTENT_WORKERS"
# A worker runs _espeak.py as its main module: numpy, scipy.signal, ctypes, espeakng_loader.
_BOOT = "import runpy, sys; runpy.run_path(sys.argv[1], run_name='__main__')"


def resolve(workers: int | None) -> int:
    """How many processes speak: ``workers``, else ``$JAXINTENT_WORKERS``, else the CPUs."""
    source = "workers"
    if workers is None:
        env = os.environ.get(ENV_WORKERS, "").strip()
        source = f"${ENV_WORKERS}"
        workers = int(env) if env else (os.cpu_count() or 1)
    if int(workers) != workers or workers < 1:
        raise ValueError(f"{source} must be a positive integer, got {workers!r}")
    return int(workers)


class Inline:
    """Speaks in this process, each utterance when it is submitted (``workers=1``)."""

    parallel = False

    def submit(self, utterance: Utterance) -> Future:
        future: Future = Future()
        future.set_result(utter(utterance))
        return future

    def map(self, utterances: Sequence[Utterance], *, chunksize: int = 1) -> Iterator:
        del chunksize
        return (utter(u) for u in utterances)

    @contextlib.contextmanager
    def chain(self):
        yield self


class Workers:
    """``count`` worker processes fed from two queues, urgent first.

    Every worker has a feeder thread here that takes the next job (a list of utterances),
    writes it to the worker's standard input and reads the ``utter`` results from its
    standard output, so the workers keep busy while the calling thread post-processes.
    """

    parallel = True

    def __init__(self, count: int):
        self.count = count
        self.pid = os.getpid()
        self._cond = threading.Condition()
        self._urgent: collections.deque = collections.deque()
        self._background: collections.deque = collections.deque()
        self._running_background = 0
        self._chains = 0
        self._closed = False
        self.broken: str | None = None
        self._procs = [subprocess.Popen([sys.executable, "-c", _BOOT, _espeak.__file__],
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE)
                       for _ in range(count)]
        self._threads = [threading.Thread(target=self._feed, args=(p,), daemon=True,
                                          name=f"jaxintent-world-synthesis-{i}")
                         for i, p in enumerate(self._procs)]
        for t in self._threads:
            t.start()

    def usable(self) -> bool:
        return not self._closed and self.broken is None and self.pid == os.getpid()

    def submit(self, utterance: Utterance) -> Future:
        """An urgent utterance: its future's result is ``utter(utterance)``."""
        future: Future = Future()
        self._put(future, [tuple(utterance)], urgent=True, single=True)
        return future

    def map(self, utterances: Sequence[Utterance], *, chunksize: int = 1) -> Iterator:
        """Background utterances, all queued now; their results in order when iterated."""
        futures = []
        for start in range(0, len(utterances), chunksize):
            future: Future = Future()
            self._put(future, [tuple(u) for u in utterances[start:start + chunksize]])
            futures.append(future)
        return _in_order(futures)

    @contextlib.contextmanager
    def chain(self):
        """While open, background work leaves one worker free for urgent utterances."""
        with self._cond:
            self._chains += 1
        try:
            yield self
        finally:
            with self._cond:
                self._chains -= 1
                self._cond.notify_all()

    def close(self, *, kill: bool = False) -> None:
        """Stops the workers: they finish the utterance in hand (``kill``: not even that)."""
        with self._cond:
            self._closed = True
            queued = [*self._urgent, *self._background]
            self._urgent.clear()
            self._background.clear()
            self._cond.notify_all()
        for future, _, _ in queued:
            future.cancel()
        for p in self._procs:
            if kill:
                p.kill()
            with contextlib.suppress(OSError):
                _pipes(p)[0].close()
        for p in self._procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for t in self._threads:
            if t is not threading.current_thread():
                t.join(timeout=10)
        for p in self._procs:
            with contextlib.suppress(OSError):
                _pipes(p)[1].close()

    def _put(self, future: Future, job: list, *, urgent: bool = False,
             single: bool = False) -> None:
        with self._cond:
            if not self.usable():
                raise RuntimeError(f"world synthesis workers are closed ({self.broken})")
            (self._urgent if urgent else self._background).append((future, job, single))
            self._cond.notify()

    def _take(self):
        with self._cond:
            while True:
                if self._closed or self.broken is not None:
                    return None, False
                if self._urgent:
                    return self._urgent.popleft(), False
                free = self.count - min(self._chains, self.count - 1)
                if self._background and self._running_background < free:
                    self._running_background += 1
                    return self._background.popleft(), True
                self._cond.wait()

    def _feed(self, proc: subprocess.Popen) -> None:
        stdin, stdout = _pipes(proc)
        while True:
            item, background = self._take()
            if item is None:
                return
            future, job, single = item
            try:
                if not future.set_running_or_notify_cancel():
                    continue
                try:
                    pickle.dump(job, stdin, pickle.HIGHEST_PROTOCOL)
                    stdin.flush()
                    ok, value = pickle.load(stdout)
                except (OSError, EOFError, pickle.UnpicklingError, ValueError) as error:
                    self._fail(future, f"a synthesis worker stopped ({error!r}, exit status "
                                       f"{proc.poll()})")
                    return
                if not ok:
                    future.set_exception(value)
                else:
                    future.set_result(value[0] if single else value)
            finally:
                if background:
                    with self._cond:
                        self._running_background -= 1
                        self._cond.notify_all()

    def _fail(self, future: Future, why: str) -> None:
        with self._cond:
            if self.broken is None and not self._closed:
                self.broken = why
            queued = [*self._urgent, *self._background]
            self._urgent.clear()
            self._background.clear()
            self._cond.notify_all()
        error = RuntimeError(f"world synthesis failed: {why}")
        future.set_exception(error)  # the job in hand, already running
        for f, _, _ in queued:
            if f.set_running_or_notify_cancel():
                f.set_exception(error)


def _pipes(proc: subprocess.Popen) -> tuple[IO[bytes], IO[bytes]]:
    """A worker's standard input and output (both opened as pipes by ``Workers``)."""
    if proc.stdin is None or proc.stdout is None:
        raise RuntimeError(f"synthesis worker {proc.pid} was started without pipes")
    return proc.stdin, proc.stdout


def _in_order(futures: Iterable[Future]) -> Iterator:
    for future in futures:
        yield from future.result()


INLINE = Inline()  # workers=1
_shared: Workers | None = None
_lock = threading.Lock()


def get(workers: int | None = None) -> Inline | Workers:
    """The process's synthesis pool for ``workers`` (see :func:`resolve`), started once and
    reused; ``Inline`` for one worker."""
    global _shared
    count = resolve(workers)
    if count == 1:
        return INLINE
    with _lock:
        if _shared is not None and (_shared.count != count or not _shared.usable()):
            old, _shared = _shared, None
            if old.pid == os.getpid():
                old.close(kill=old.broken is not None)
        if _shared is None:
            _shared = Workers(count)
        return _shared


def shutdown(*, kill: bool = False) -> None:
    """Closes the process's pool, if any (at exit, and when a generator fails)."""
    global _shared
    with _lock:
        old, _shared = _shared, None
    if old is not None and old.pid == os.getpid():
        old.close(kill=kill)


atexit.register(shutdown)


def concurrently(calls: Sequence[Callable[[], T]], workers: int | None = None
                 ) -> Iterator[T]:
    """The results of ``calls``, in order: where the pool speaks in parallel, each call
    runs in a thread of its own, so that several generators whose utterances form chains
    (one sentence after another) keep the workers busy together; else one after another.

    Every call must draw only from random generators of its own (as each part of a
    dataset, and each stress pool level, does): then no result depends on the order in
    which they run, and the bytes are those of the calls made one after another.
    """
    calls = list(calls)
    if len(calls) < 2 or not get(workers).parallel:
        return (call() for call in calls)
    executor = concurrent.futures.ThreadPoolExecutor(len(calls),
                                                     thread_name_prefix="jaxintent-world")
    futures = [executor.submit(call) for call in calls]
    executor.shutdown(wait=False)

    def results():
        try:
            for future in futures:
                yield future.result()
        finally:
            for future in futures:
                future.cancel()
    return results()


@contextlib.contextmanager
def session(workers: int | None = None):
    """:func:`get`'s pool for one generator; an exception (Ctrl-C too) kills the pool, so
    that no queued utterance outlives the call that wanted it."""
    synth = get(workers)
    try:
        yield synth
    except BaseException:
        if synth.parallel:
            shutdown(kill=True)
        raise
