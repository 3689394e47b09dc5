"""Saving figures built with the object API, and text shared by several figures."""

from __future__ import annotations

from collections.abc import Mapping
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


def key(abbreviations: Mapping[str, str] | None) -> str:
    """``"Sp speech · Ge gesture"``: the legend of the short subset names, or ``""``."""
    return " · ".join(f"{short} {full}" for short, full in (abbreviations or {}).items())


def with_key(text: str, abbreviations: Mapping[str, str] | None) -> str:
    """``text`` and, on a line of its own, the key of the abbreviations (if any)."""
    note = key(abbreviations)
    return f"{text}\n{note}" if note else text
