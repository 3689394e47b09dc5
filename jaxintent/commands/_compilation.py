"""The commands' persistent cache of XLA executables, beside the world cache.

Every command compiles the same training steps, fits and fusion models at the same
shapes; JAX can keep the compiled executables on disk and read them back (a res8-narrow
training step: 5.1 s to compile, 1.1 s to read back on a 2-core AMD EPYC). The commands
turn JAX's persistent compilation cache on in ``<cache>/xla/<machine>``, where
``<cache>`` is the world cache's folder (:func:`jaxintent.world.cache.default_dir`; off
with it, ``JAXINTENT_CACHE=off``) and ``<machine>`` a digest of this CPU's model and
instruction-set flags, so that a cache folder shared by machines of different CPUs (a
network home) never hands one of them code compiled for another. A cache folder the user
chose for JAX (``JAX_COMPILATION_CACHE_DIR``, or ``jax_compilation_cache_dir`` set before
the command runs) is left as it is. The library itself never turns it on.
"""

from __future__ import annotations

import hashlib
import os
import platform
from pathlib import Path


def enable() -> Path | None:
    """Turns the cache on (see the module docstring); returns its folder, or ``None``."""
    import jax

    from jaxintent.world.cache import default_dir

    # getattr: JAX defines its option attributes at run time; its type stubs omit them
    if (os.environ.get("JAX_COMPILATION_CACHE_DIR")
            or getattr(jax.config, "jax_compilation_cache_dir", None)):
        return None
    root = default_dir()
    if root is None:
        return None
    folder = root / "xla" / machine()
    jax.config.update("jax_compilation_cache_dir", str(folder))
    return folder


def machine() -> str:
    """A short digest of this machine's CPU: architecture, model and instruction-set flags."""
    described = [platform.machine(), platform.processor()]
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("model name", "flags", "Features", "CPU part")):
                described.append(line.split(":", 1)[1].strip())
                if line.startswith(("flags", "Features")):
                    break  # the first CPU's: the others are alike
    except OSError:
        pass
    return hashlib.sha256("\n".join(described).encode()).hexdigest()[:16]
