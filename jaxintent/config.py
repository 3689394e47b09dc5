"""Experiment configs: locked ``ml_collections.ConfigDict`` objects with command-line overrides.

A config is a Python file defining ``get_config()``. The ones shipped in ``configs/`` are
installed as ``jaxintent.configs`` and can be named without a path (``"default"``,
``"smoke"``, ``"paper"``, ``"stress"``); any other file is named by its path.

A config's ``scenario`` section (the intentions, keywords, locations and objects) is
checked when the config loads, and may come from another file: a scenario file defines
``get_scenario()`` (as ``configs/kitchen.py`` does) or is a config whose ``scenario`` is
taken (see ``docs/scenarios.md``).
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
from collections.abc import Sequence
from pathlib import Path

from ml_collections.config_dict import ConfigDict


def load_config(spec: str | Path, overrides: Sequence[str] = (), *,
                scenario: str | Path | None = None) -> ConfigDict:
    """Loads a config by name or path, applies ``key.path=value`` overrides and locks it.

    Args:
      spec: a shipped config's name (``"default"``) or a path to a ``.py`` file with
        ``get_config()``; ``configs/default.py`` is accepted for the shipped one too.
      overrides: strings ``"speech.epochs=3"``; values are Python literals (a bare word
        is taken as a string). Keys must already exist: a typo is an error, not a new key.
      scenario: replaces the config's ``scenario`` section with another file's
        (:func:`load_scenario`) before the overrides apply.

    Returns:
      The locked config (fields can be changed, none added).

    Raises:
      ValueError: for an unknown config, a bad override, or a ``scenario`` section that is
        not a valid scenario (naming the field, e.g. ``scenario.habits``).
    """
    config = _get_config(spec)
    if scenario is not None:
        config.scenario = load_scenario(scenario)
    config.lock()
    apply_overrides(config, overrides)
    if "scenario" in config:
        _check_scenario(config.scenario, scenario if scenario is not None else spec)
    return config


def load_scenario(spec: str | Path) -> ConfigDict:
    """A scenario section from a file (or shipped module) by name or path.

    Args:
      spec: a ``.py`` file (or a shipped module's name, ``"kitchen"``) that defines
        ``get_scenario()``, or else ``get_config()``, whose ``scenario`` is taken.

    Returns:
      The scenario section (checked: ``ValueError`` naming the field at fault).
    """
    module = _module(spec, [*available_configs(), "kitchen"], "scenario")
    if hasattr(module, "get_scenario"):
        section = module.get_scenario()
    elif hasattr(module, "get_config"):
        section = module.get_config().get("scenario")
        if section is None:
            raise ValueError(f"{spec}: its config has no scenario section")
    else:
        raise ValueError(f"scenario {str(spec)!r} defines neither get_scenario() nor "
                         "get_config()")
    section = ConfigDict(section.to_dict() if isinstance(section, ConfigDict) else section)
    _check_scenario(section, spec)
    return section


def _check_scenario(section: ConfigDict, source: str | Path) -> None:
    from jaxintent.scenario import Scenario

    try:
        Scenario.from_dict(section.to_dict())
    except ValueError as e:
        named = str(source) if Path(source).suffix == ".py" else f"config {str(source)!r}"
        raise ValueError(f"{named}: {e}") from None


def add_config_arguments(parser, default: str = "default", example: str = "seed=1", *,
                         scenario: bool = False) -> None:
    """Adds the ``--config NAME|FILE`` and repeatable ``--set KEY=VALUE`` options that every
    ``jaxintent`` subcommand reads its config with (``args.config``, ``args.overrides``);
    with ``scenario``, also ``--scenario FILE`` (``args.scenario``, for
    :func:`load_config`'s ``scenario``)."""
    parser.add_argument("--config", default=default,
                        help="a shipped config name (see configs/) or a .py file defining "
                        f"get_config() (default: {default})")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE",
                        help=f"override a config field, e.g. {example} (repeatable)")
    if scenario:
        parser.add_argument("--scenario", default=None, metavar="FILE",
                            help="run on the scenario (intentions, keywords, locations, "
                            "objects) of a .py file defining get_scenario() or a config "
                            "(default: the config's own; see docs/scenarios.md and "
                            "`jaxintent world scenario`)")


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
    module = _module(spec, available_configs(), "config")
    if not hasattr(module, "get_config"):
        raise ValueError(f"config {str(spec)!r} defines no get_config()")
    return module.get_config()


def _module(spec: str | Path, shipped: list[str], what: str):
    """The module of a ``.py`` file, or of a shipped config named in ``shipped``."""
    path = Path(spec)
    if path.suffix == ".py" and path.exists() and path.resolve().parent != _shipped_dir():
        module_spec = importlib.util.spec_from_file_location(f"_jaxintent_config_{path.stem}", path)
        if module_spec is None or module_spec.loader is None:
            raise ValueError(f"{what} {str(spec)!r}: cannot be imported as a Python module")
        module = importlib.util.module_from_spec(module_spec)
        module_spec.loader.exec_module(module)
        return module
    name = path.stem if path.suffix == ".py" else str(spec)
    if name not in shipped:
        raise ValueError(f"{what} {str(spec)!r} is neither a file nor a shipped config "
                         f"(shipped: {shipped})")
    return importlib.import_module(f"jaxintent.configs.{name}")


def _shipped_dir() -> Path:
    # Found, not imported: the shipped configs compose the modalities and the robot, which
    # sit above this core module (configs are looked up by name, like plugins).
    spec = importlib.util.find_spec("jaxintent.configs")
    if spec is None or spec.origin is None:
        raise ImportError("jaxintent.configs is not installed: reinstall jaxintent (its "
                          "wheel ships configs/ as jaxintent.configs)")
    return Path(spec.origin).resolve().parent


def available_configs() -> list[str]:
    """Names of the configs shipped in ``jaxintent.configs``."""
    return sorted(p.stem for p in _shipped_dir().glob("*.py")
                  if not p.stem.startswith("_") and p.stem != "kitchen")
