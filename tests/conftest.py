"""Strict settings for the whole suite (after equinox's tests/conftest.py)."""

import os
import shutil
import tempfile

import jax

# Silent broadcasting of mismatched ranks hides shape bugs; make it an error.
jax.config.update("jax_numpy_rank_promotion", "raise")


def pytest_configure(config):
    """The commands' world cache (jaxintent.world.cache) and JAX's compilation cache in a
    folder of this session's own, shared by the xdist workers (they inherit the
    environment of the process that starts them), never the user's ~/.cache; and serial
    world synthesis, since the workers already keep every core busy."""
    if not hasattr(config, "workerinput"):
        os.environ.setdefault("JAXINTENT_WORKERS", "1")
        config._world_cache = tempfile.mkdtemp(prefix="jaxintent-test-cache-")
        os.environ["JAXINTENT_CACHE"] = config._world_cache
        # XLA's executables too, for every test process and the processes they start:
        # many end-to-end tests compile the same steps (a speech training step, an SVM
        # fit) at the same shapes, and a compiled one is read back instead. A folder the
        # environment names is used instead (.ci/run shares one with the wheel smoke).
        os.environ.setdefault("JAX_COMPILATION_CACHE_DIR",
                              os.path.join(config._world_cache, "xla"))
        os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0.5"
    # This process imported JAX before the variables were set.
    jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
    jax.config.update("jax_persistent_cache_min_compile_time_secs",
                      float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))


def pytest_unconfigure(config):
    folder = getattr(config, "_world_cache", None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)
