"""Saving figures built with the object API."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure


def save(fig: Figure, path: str | Path, *, dpi: int = 120) -> Path:
    """Writes ``fig`` to ``path``, creating its parent folders.

    Args:
      fig: a figure from one of the ``jaxintent.plots`` functions (or any other).
      path: image file; its suffix picks the format (``.png``, ``.pdf``, ``.svg``).
      dpi: resolution of raster formats.

    Returns:
      ``path`` as a :class:`~pathlib.Path`.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
