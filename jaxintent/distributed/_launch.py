"""The local launcher: one command as P processes of one run, supervised."""

from __future__ import annotations

import codecs
import os
import re
import selectors
import socket
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from typing import IO

from jaxintent.distributed._runtime import (
    DEFAULT_TIMEOUT_S,
    ENV_COORDINATOR,
    ENV_CPU_DEVICES,
    ENV_LOCAL_DEVICE_IDS,
    ENV_NUM_PROCESSES,
    ENV_PROCESS_ID,
    ENV_TIMEOUT,
)

# Seconds a failed process's siblings get to exit after SIGTERM before SIGKILL.
_GRACE_S = 5.0
# Gloo's C++ connection messages, printed on standard output: not the command's output.
_GLOO = "[Gloo] "
# The second half of gloo's connection message ("[Gloo] Rank 0 is connected to 1 peer
# ranks. Expected number of connected peer ranks is : 1"), which arrives on its own when a
# line of the command's output lands inside the message.
_GLOO_TAIL = re.compile(r"Expected number of connected peer ranks is : \d+(\n|$)")


def free_port() -> int:
    """A TCP port on localhost that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def launch(command: Sequence[str], processes: int, *, cpu_devices: int | None = None,
           timeout_s: int = DEFAULT_TIMEOUT_S, port: int | None = None,
           environ: Mapping[str, str] | None = None, stdout=None, stderr=None) -> int:
    """Runs ``command`` as ``processes`` local processes of one multi-process run.

    Each child gets the ``JAXINTENT_*`` variables of its rank (a coordinator on
    localhost; on a machine with GPUs, GPU i for process i unless
    ``JAXINTENT_LOCAL_DEVICE_IDS`` is set). Process 0's standard output (but gloo's
    connection messages) is copied to ``stdout`` as it is; every other line, the other
    processes' output and every process's standard error, goes to ``stderr`` prefixed
    with ``[rank i]``. When a child fails, the others are stopped at once (SIGTERM, then
    SIGKILL after a few seconds).

    Args:
      command: the program and its arguments, e.g. ``[sys.executable, "-m",
        "jaxintent.cli", "stress", ...]``.
      processes: how many (≥ 1).
      cpu_devices: virtual CPU devices per process (CPU runs).
      timeout_s: :func:`initialize`'s join and heartbeat timeout.
      port: the coordinator's port (default: a free one).
      environ: the children's base environment (default: this process's).
      stdout, stderr: text streams (default: this process's).

    Returns:
      0 if every process succeeded, else the first failed process's exit status (a
      negative one for a signal), after a line on ``stderr`` naming its rank.
    """
    if processes < 1:
        raise ValueError(f"processes: expected ≥ 1, got {processes}")
    streams = (sys.stdout if stdout is None else stdout, sys.stderr if stderr is None
               else stderr)
    base = dict(os.environ if environ is None else environ)
    base[ENV_COORDINATOR] = f"localhost:{port or free_port()}"
    base.update({ENV_NUM_PROCESSES: str(processes), ENV_TIMEOUT: str(timeout_s),
                 "PYTHONUNBUFFERED": "1"})
    if cpu_devices is not None:
        base[ENV_CPU_DEVICES] = str(cpu_devices)
    gpus = ENV_LOCAL_DEVICE_IDS not in base and _has_gpu(base)
    children = []
    for rank in range(processes):
        env = dict(base, **{ENV_PROCESS_ID: str(rank)})
        if gpus:
            env[ENV_LOCAL_DEVICE_IDS] = str(rank)
        children.append(subprocess.Popen(list(command), env=env, stdout=subprocess.PIPE,
                                          stderr=subprocess.PIPE))
    return _supervise(children, *streams)


def _has_gpu(env: Mapping[str, str]) -> bool:
    """Whether the children's JAX would use GPUs (a CUDA plugin installed, not forced to
    CPU): then each process takes one."""
    import importlib.metadata

    if env.get("JAX_PLATFORMS", "").strip().lower() == "cpu":
        return False
    names = {(d.metadata["Name"] or "").lower().replace("_", "-")
             for d in importlib.metadata.distributions()}
    return any(n.startswith(("jax-cuda", "jaxlib-cuda")) and "plugin" in n for n in names)


def _supervise(children: list[subprocess.Popen], stdout, stderr) -> int:
    """Copies the children's output until all end; stops the rest when one fails.
    Returns the first failure's status (0 if none).

    Process 0's standard error passes through as it comes (its progress bars redraw a
    line without ending it); every other stream is copied line by line."""
    selector = selectors.DefaultSelector()
    pipes: dict[int, IO[bytes]] = {}  # by file descriptor
    for rank, child in enumerate(children):
        for stream, is_stdout in ((child.stdout, True), (child.stderr, False)):
            if stream is None:
                raise RuntimeError(f"process {rank} was started without output pipes")
            selector.register(stream, selectors.EVENT_READ,
                              _Stream(rank, is_stdout, stdout, stderr))
            pipes[stream.fileno()] = stream
    failed = None
    while selector.get_map():
        for key, _ in selector.select(timeout=0.5):
            chunk = os.read(key.fd, 65536)
            key.data.write(chunk)
            if not chunk:
                selector.unregister(key.fileobj)
                pipes.pop(key.fd).close()
        if failed is None:
            failed = next((r for r, c in enumerate(children) if c.poll() not in (None, 0)),
                          None)
            if failed is not None:
                _stop(children)
    selector.close()
    for child in children:
        child.wait()
    if failed is None:
        failed = next((r for r, c in enumerate(children) if c.returncode != 0), None)
    if failed is None:
        return 0
    status = children[failed].returncode
    stderr.write(f"jaxintent: process {failed} of {len(children)} failed (exit status "
                 f"{status}); the others were stopped\n")
    return status


class _Stream:
    """Where one child stream's bytes go: decoded incrementally, then passed through or
    split into lines (a line left unfinished at the end is written with a newline)."""

    def __init__(self, rank: int, is_stdout: bool, stdout, stderr):
        self.rank, self.is_stdout, self.stdout, self.stderr = rank, is_stdout, stdout, stderr
        self.decoder = codecs.getincrementaldecoder("utf-8")(errors="replace")
        self.pending = ""

    def write(self, chunk: bytes) -> None:
        text = self.decoder.decode(chunk, final=not chunk)
        if self.rank == 0 and not self.is_stdout:
            self.stderr.write(text)
            self.stderr.flush()
            return
        text = self.pending + text
        if self.rank == 0:
            text = self._take_gloo(text, final=not chunk)
        *lines, self.pending = text.split("\n")
        if not chunk and self.pending:
            lines, self.pending = [*lines, self.pending], ""
        for line in lines:
            if self.rank == 0:
                self.stdout.write(line + "\n")
                self.stdout.flush()
            else:
                self._to_stderr(line)

    def _take_gloo(self, text: str, final: bool) -> str:
        """Moves each finished gloo message in process 0's standard output to ``stderr``
        and returns the rest. Gloo and Python write the same descriptor, so a message
        can land inside a line of the command's (``print`` writes the text and its
        newline apart): ``4[Gloo] Rank 0 is connected…\\n\\n`` leaves ``4\\n``; a line
        can also land inside the message, which then ends apart (``_GLOO_TAIL``)."""
        while (start := text.find(_GLOO)) >= 0:
            end = text.find("\n", start)
            if end < 0 and not final:
                break  # the rest of the message has not come yet
            end = len(text) if end < 0 else end
            self._to_stderr(text[start:end])
            text = text[:start] + text[end + 1:]
        while (tail := _GLOO_TAIL.search(text)) and (tail[1] or final):
            self._to_stderr(tail[0].rstrip("\n"))
            # Inside a line of the command's, the head took that line's newline with it.
            within = tail.start() > 0 and text[tail.start() - 1] != "\n"
            text = text[:tail.start()] + (tail[1] if within else "") + text[tail.end():]
        return text

    def _to_stderr(self, line: str) -> None:
        self.stderr.write(f"[rank {self.rank}] {line}\n")
        self.stderr.flush()


def _stop(children: list[subprocess.Popen]) -> None:
    for child in children:
        if child.poll() is None:
            child.terminate()
    deadline = time.monotonic() + _GRACE_S
    for child in children:
        try:
            child.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.kill()
