"""Experiment configs: locked ``ml_collections.ConfigDict`` objects with command-line overrides.

A config is a Python file defining ``get_config()``. The ones shipped in ``configs/`` are
installed as ``jaxintent.configs`` and can be named without a path (``"default"``,
``"smoke"``, ``"paper"``, ``"stress"``); any other file is named by its path.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
from collections.abc import Sequence
from pathlib import Path

from ml_collections import config_dict

ConfigDict = config_dict.ConfigDict


def load_config(spec: str | Path, overrides: Sequence[str] = ()) -> ConfigDict:
    """Loads a config by name or path, applies ``key.path=value`` overrides and locks it.

    Args:
      spec: a shipped config's name (``"default"``) or a path to a ``.py`` file with
        ``get_config()``; ``configs/default.py`` is accepted for the shipped one too.
      overrides: strings ``"speech.epochs=3"``; values are Python literals (a bare word
        is taken as a string). Keys must already exist: a typo is an error, not a new key.

    Returns:
      The locked config (fields can be changed, none added).
    """
    config = _get_config(spec)
    config.lock()
    apply_overrides(config, overrides)
    return config


def add_config_arguments(parser, default: str = "default", example: str = "seed=1") -> None:
    """Adds the ``--config NAME|FILE`` and repeatable ``--set KEY=VALUE`` options that every
    ``jaxintent`` subcommand reads its config with (``args.config``, ``args.overrides``)."""
    parser.add_argument("--config", default=default,
                        help="a shipped config name (see configs/) or a .py file defining "
                        f"get_config() (default: {default})")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE",
                        help=f"override a config field, e.g. {example} (repeatable)")


def apply_overrides(config: ConfigDict, overrides: Sequence[str]) -> ConfigDict:
    """Sets ``key.path=value`` entries in place; raises ``ValueError`` on unknown keys."""
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(f"override {item!r} must look like key.path=value")
        try:
            value = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            value = raw
        *parents, leaf = key.split(".")
        node = config
        for p in parents:
            if p not in node:
                raise ValueError(f"override {item!r}: config has no section {p!r}")
            node = node[p]
        if leaf not in node:
            raise ValueError(
                f"override {item!r}: config section has no field {leaf!r}; "
                f"known: {sorted(node.keys())}")
        old = node[leaf]
        if isinstance(old, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        try:
            node[leaf] = value
        except TypeError as e:
            raise ValueError(f"override {item!r}: {e}") from None
    return config


def _get_config(spec: str | Path) -> ConfigDict:
    path = Path(spec)
    if path.suffix == ".py" and path.exists() and path.resolve().parent != _shipped_dir():
        module_spec = importlib.util.spec_from_file_location(f"_jaxintent_config_{path.stem}", path)
        module = importlib.util.module_from_spec(module_spec)
        module_spec.loader.exec_module(module)
    else:
        name = path.stem if path.suffix == ".py" else str(spec)
        if name not in available_configs():
            raise ValueError(
                f"config {str(spec)!r} is neither a file nor a shipped config "
                f"(shipped: {available_configs()})")
        module = importlib.import_module(f"jaxintent.configs.{name}")
    if not hasattr(module, "get_config"):
        raise ValueError(f"config {str(spec)!r} defines no get_config()")
    return module.get_config()


def _shipped_dir() -> Path:
    # Found, not imported: the shipped configs compose the modalities and the robot, which
    # sit above this core module (configs are looked up by name, like plugins).
    spec = importlib.util.find_spec("jaxintent.configs")
    return Path(spec.origin).resolve().parent


def available_configs() -> list[str]:
    """Names of the configs shipped in ``jaxintent.configs``."""
    return sorted(p.stem for p in _shipped_dir().glob("*.py")
                  if not p.stem.startswith("_") and p.stem != "kitchen")
