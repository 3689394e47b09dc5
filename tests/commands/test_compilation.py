"""The commands' compilation cache: beside the world cache, per CPU, never over a user's."""

import jax

from jaxintent.commands import _compilation


def test_the_commands_keep_executables_beside_the_world_cache(monkeypatch, tmp_path):
    before = jax.config.jax_compilation_cache_dir
    try:
        # The test session sets a folder of its own (tests/conftest.py): left as it is.
        assert _compilation.enable() is None
        assert jax.config.jax_compilation_cache_dir == before
        monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR")
        jax.config.update("jax_compilation_cache_dir", None)
        monkeypatch.setenv("JAXINTENT_CACHE", "off")
        assert _compilation.enable() is None and jax.config.jax_compilation_cache_dir is None
        monkeypatch.setenv("JAXINTENT_CACHE", str(tmp_path))
        folder = _compilation.enable()
        assert folder == tmp_path / "xla" / _compilation.machine()
        assert jax.config.jax_compilation_cache_dir == str(folder)
        assert len(_compilation.machine()) == 16
    finally:
        jax.config.update("jax_compilation_cache_dir", before)
