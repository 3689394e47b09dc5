"""Strict settings for the whole suite (after equinox's tests/conftest.py)."""

import os
import shutil
import tempfile

import jax

# Silent broadcasting of mismatched ranks hides shape bugs; make it an error.
jax.config.update("jax_numpy_rank_promotion", "raise")


def pytest_configure(config):
    """The commands' world cache (jaxintent.world.cache) in a folder of this session's own,
    shared by the xdist workers (they inherit the environment of the process that starts
    them), never the user's ~/.cache; and serial world synthesis, since the workers
    already keep every core busy."""
    if hasattr(config, "workerinput"):
        return
    os.environ.setdefault("JAXINTENT_WORKERS", "1")
    config._world_cache = tempfile.mkdtemp(prefix="jaxintent-test-cache-")
    os.environ["JAXINTENT_CACHE"] = config._world_cache


def pytest_unconfigure(config):
    folder = getattr(config, "_world_cache", None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)
