"""A scenario: intentions, their keywords and locations, scene objects and placement habits.

The default, the kitchen of the original study, lives in ``configs/kitchen.py`` (a config,
not constants in code); a scenario of your own is a file of the same form
(``docs/scenarios.md``). This module gives a scenario a typed form, validated at the
boundary (every error names the field, ``scenario.intentions[2].location``), that every
other part reads, and the error for recordings that do not cover it
(:func:`check_covered`). A dataset carries its scenario in its manifest, so a dataset on
disk is self-describing.

Scene frame (metres): x points from the seated person across the table, y to the
person's left, z up; the floor is z = 0.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class Intention:
    """One thing the person may want.

    Attributes:
      name: identifier used in every result (``"tomato"``).
      keyword: the word a command sentence holds for it (``"tomato"``).
      location: [3] location of interest in the scene frame: where the person looks and
        reaches, and where the robot picks the object up.
      templates: command templates for this intention alone (each with one
        ``{keyword}`` slot); empty means the scenario's ``sentence_templates``.
    """

    name: str
    keyword: str
    location: tuple[float, float, float]
    templates: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class Scenario:
    """Everything the world generators and the classifiers share about the set-up.

    Attributes:
      intentions: the K intentions, in the order of every probability vector.
      objects: names of the scene objects that may stand in the working area.
      habits: [K, n_objects] probability that each object stands in the working area
        when the person has that intention.
      working_area_center: [2] centre of the working area on the table (x, y).
      working_area_radius: radius of the (circular) working area.
      table_height: z of the table top.
      eye_position: [3] the seated person's eye position (mean head pose).
      shoulder_position: [3] the person's right shoulder.
      wrist_rest: [3] where the person's right wrist rests before a reach.
      robot_base: [3] position of the robot's base; the arm faces ``robot_yaw``.
      robot_yaw: rotation of the robot base about z (radians).
      unknown_words: words that appear in command sentences but name no intention.
      sentence_templates: command templates, each with one ``{keyword}`` slot.

    The modalities (and their order in ``[..., M, K]`` arrays) are not part of the
    scenario: they are the registry's (``jaxintent.pipeline.registry``).
    """

    intentions: tuple[Intention, ...]
    objects: tuple[str, ...]
    habits: tuple[tuple[float, ...], ...]
    working_area_center: tuple[float, float]
    working_area_radius: float
    table_height: float
    eye_position: tuple[float, float, float]
    shoulder_position: tuple[float, float, float]
    wrist_rest: tuple[float, float, float]
    robot_base: tuple[float, float, float]
    robot_yaw: float
    unknown_words: tuple[str, ...]
    sentence_templates: tuple[str, ...]

    def __post_init__(self):
        k = len(_sequence(self.intentions, "scenario.intentions", "a list of intentions"))
        if k < 2:
            raise ValueError(f"scenario.intentions: needs at least 2 intentions, got {k}")
        for i, intention in enumerate(self.intentions):
            where = f"scenario.intentions[{i}]"
            _name(intention.name, f"{where}.name", "intention")
            _word(intention.keyword, f"{where}.keyword")
            _numbers(intention.location, f"{where}.location")
            _templates(intention.templates, f"{where}.templates")
        _unique(self.intention_names, "scenario.intentions", "names")
        _unique(self.keywords, "scenario.intentions", "keywords")
        n = len(_sequence(self.objects, "scenario.objects", "a list of object names"))
        if n < 1:
            raise ValueError("scenario.objects: needs at least one object (the scene-object "
                             "classifier reads which of them stand in the working area)")
        for j, name in enumerate(self.objects):
            _name(name, f"scenario.objects[{j}]", "object")
        _unique(self.objects, "scenario.objects", "names")
        _habits(self.habits, k, n)
        for j, word in enumerate(_sequence(self.unknown_words, "scenario.unknown_words",
                                           "a list of words")):
            _word(word, f"scenario.unknown_words[{j}]")
        clash = set(self.keywords) & set(self.unknown_words)
        if clash:
            raise ValueError(f"scenario.unknown_words: must not hold keywords, found "
                             f"{sorted(clash)}")
        _templates(self.sentence_templates, "scenario.sentence_templates")
        bare = [i.name for i in self.intentions if not i.templates]
        if bare and not self.sentence_templates:
            raise ValueError(f"scenario.sentence_templates: empty, and intentions {bare} "
                             "have no templates of their own")
        for field, (size, unit) in _GEOMETRY.items():
            _numbers(getattr(self, field), f"scenario.{field}", size, unit)
        if not self.working_area_radius > 0:
            raise ValueError(f"scenario.working_area_radius: must be positive (metres), got "
                             f"{self.working_area_radius}")

    @property
    def intention_names(self) -> tuple[str, ...]:
        return tuple(i.name for i in self.intentions)

    @property
    def keywords(self) -> tuple[str, ...]:
        return tuple(i.keyword for i in self.intentions)

    @property
    def locations(self) -> np.ndarray:
        """[K, 3] locations of interest, in intention order."""
        return np.asarray([i.location for i in self.intentions], dtype=np.float64)

    def templates_for(self, index: int) -> tuple[str, ...]:
        """Command templates for intention ``index``."""
        return self.intentions[index].templates or self.sentence_templates

    @property
    def num_intentions(self) -> int:
        return len(self.intentions)

    def intention_index(self, name: str) -> int:
        """Index of an intention by name; ``ValueError`` naming the known ones otherwise."""
        try:
            return self.intention_names.index(name)
        except ValueError:
            raise ValueError(
                f"unknown intention {name!r}; this scenario has {list(self.intention_names)}"
            ) from None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready form (the manifest stores it)."""
        d = dataclasses.asdict(self)
        d["intentions"] = [dataclasses.asdict(i) for i in self.intentions]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Scenario:
        """Builds a scenario from a mapping (a config section or a manifest entry).

        Raises:
          ValueError: naming the field at fault (``scenario.intentions[2].location``,
            ``scenario.habits``) and what it must hold.
        """
        d = dict(d)
        # Manifests of format version 1 stored the modality order in the scenario; it
        # belongs to the registry now and is ignored.
        d.pop("modalities", None)
        fields = {f.name for f in dataclasses.fields(cls)}
        missing = sorted(fields - set(d))
        if missing:
            raise ValueError(f"scenario is missing fields {missing}")
        unknown = sorted(set(d) - fields)
        if unknown:
            raise ValueError(f"scenario has unknown fields {unknown}; a scenario has "
                             f"{sorted(fields)}")
        intentions = _sequence(d.pop("intentions"), "scenario.intentions",
                               "a list of intentions")
        values = {name: _tuple(value) for name, value in d.items()}
        for field, (size, unit) in _GEOMETRY.items():
            values[field] = _numbers(values[field], f"scenario.{field}", size, unit)
        return cls(intentions=tuple(_intention(i, f"scenario.intentions[{n}]")
                                    for n, i in enumerate(intentions)), **values)


# What to do when recordings lack an intention of the scenario (see check_covered).
COVERAGE_FIX = (
    "Drop these intentions from the scenario (a scenario config that lists only the "
    "intentions recorded, see docs/scenarios.md; then import the recordings with it: "
    "jaxintent data import DIR --scenario my_scenario.py --out OUT) or record them.")


def uncovered(scenario: Scenario, counts: Any) -> list[str]:
    """The names of the intentions with no example: ``counts`` [K] examples per intention
    (``np.bincount(labels, minlength=K)``)."""
    counts = np.asarray(counts)
    if counts.shape != (scenario.num_intentions,):
        raise ValueError(f"uncovered: counts must be [{scenario.num_intentions}] (one per "
                         f"intention), got shape {counts.shape}")
    return [scenario.intention_names[i] for i in np.flatnonzero(counts == 0)]


def check_covered(gaps: Mapping[str, Sequence[str]], *, where: str = "") -> None:
    """Raises when recordings do not cover the scenario: some intention has no example.

    Args:
      gaps: what the recordings are (``"gesture demonstrations (reach/ files)"``) -> the
        intentions without any (:func:`uncovered`); empty lists are fine.
      where: who asks (``"gesture.fit"``), the message's prefix.

    Raises:
      ValueError: naming, for each kind of recording, the intentions missing, and the fix
        (:data:`COVERAGE_FIX`).
    """
    missing = [f"no {what} of {list(names)}" for what, names in gaps.items() if names]
    if missing:
        raise ValueError(f"{where + ': ' if where else ''}the recordings do not cover the "
                         f"scenario: {'; '.join(missing)}. Every intention of the scenario "
                         f"needs training examples of each modality. {COVERAGE_FIX}")


# The scene's numbers: field -> (how many, what they are); 0 is one bare number.
_GEOMETRY = {
    "working_area_center": (2, "x, y in metres"),
    "working_area_radius": (0, "metres"),
    "table_height": (0, "metres"),
    "eye_position": (3, "x, y, z in metres"),
    "shoulder_position": (3, "x, y, z in metres"),
    "wrist_rest": (3, "x, y, z in metres"),
    "robot_base": (3, "x, y, z in metres"),
    "robot_yaw": (0, "radians"),
}
_INTENTION_FIELDS = tuple(f.name for f in dataclasses.fields(Intention))


def _intention(d: Any, where: str) -> Intention:
    if not hasattr(d, "keys"):
        raise ValueError(f"{where}: must be a mapping with fields "
                         f"{list(_INTENTION_FIELDS)}, got {d!r}")
    d = dict(d)
    missing = [f for f in ("name", "keyword", "location") if f not in d]
    if missing:
        raise ValueError(f"{where}: is missing fields {missing}")
    unknown = sorted(set(d) - set(_INTENTION_FIELDS))
    if unknown:
        raise ValueError(f"{where}: has unknown fields {unknown}; an intention has "
                         f"{list(_INTENTION_FIELDS)}")
    return Intention(name=d["name"], keyword=d["keyword"],
                     location=_numbers(_tuple(d["location"]), f"{where}.location"),
                     templates=_tuple(d.get("templates", ())))


def _tuple(x: Any) -> Any:
    """Lists (nested ones too) as tuples; strings and numbers as they are."""
    if isinstance(x, np.ndarray):
        x = x.tolist()
    return tuple(_tuple(v) for v in x) if isinstance(x, list | tuple) else x


def _sequence(value: Any, where: str, what: str) -> Any:
    if not isinstance(value, list | tuple):
        raise ValueError(f"{where}: must be {what}, got {value!r}")
    return value


def _is_number(v: Any) -> bool:
    return (isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)
            and bool(np.isfinite(v)))


def _numbers(value: Any, where: str, size: int = 3, unit: str = "x, y, z in metres"):
    """``value`` as floats (a tuple of ``size``, or one number for ``size`` 0); a
    ``ValueError`` naming ``where`` otherwise."""
    if size == 0:
        if not _is_number(value):
            raise ValueError(f"{where}: must be a finite number ({unit}), got {value!r}")
        return float(value)
    if not (isinstance(value, tuple | list) and len(value) == size
            and all(_is_number(v) for v in value)):
        raise ValueError(f"{where}: must be {size} finite numbers ({unit}), got {value!r}")
    return tuple(float(v) for v in value)


def _habits(value: Any, k: int, n: int) -> None:
    shape: tuple[int, ...] | str | None
    try:
        shape = tuple(np.shape(value)) if isinstance(value, tuple | list) else None
    except ValueError:  # rows of different lengths
        shape = "rows of different lengths"
    if shape != (k, n):
        got = f"shape {shape}" if isinstance(shape, tuple) else (shape or repr(value))
        raise ValueError(f"scenario.habits: must be [{k}, {n}] (a row per intention, a "
                         f"column per object, in the order of scenario.objects), got {got}")
    for i, row in enumerate(value):
        for j, v in enumerate(row):
            if not (_is_number(v) and 0 <= v <= 1):
                raise ValueError(f"scenario.habits[{i}][{j}]: is a probability and must "
                                 f"lie in [0, 1], got {v!r}")


def _name(value: Any, where: str, what: str) -> None:
    # Names become file names (reach/<intention>_<n>.csv) and CSV cells (objects/ rows).
    if not isinstance(value, str) or not value:
        raise ValueError(f"{where}: must be a non-empty {what} name, got {value!r}")
    bad = sorted({c for c in value if c.isspace() or c in "/\\,"})
    if bad:
        raise ValueError(f"{where}: {value!r} holds {bad}; {what} names appear in file "
                         "names and CSV rows, so they hold no spaces, slashes or commas")


def _word(value: Any, where: str) -> None:
    # A keyword is one spoken word: the keyword spotter classifies one-second clips.
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{where}: must be a spoken word, a non-empty string, got {value!r}")
    if value.split() != [value]:
        raise ValueError(f"{where}: {value!r} must be one word without spaces (the keyword "
                         "spotter classifies one-second clips of single words)")


def _templates(value: Any, where: str) -> None:
    _sequence(value, where, "a list of sentences, each with one '{keyword}'")
    for j, t in enumerate(value):
        if not isinstance(t, str) or t.count("{keyword}") != 1:
            raise ValueError(f"{where}[{j}]: sentence template {t!r} must hold exactly one "
                             "'{keyword}'")


def _unique(values: tuple[str, ...], where: str, what: str) -> None:
    repeated = sorted({v for v in values if values.count(v) > 1})
    if repeated:
        raise ValueError(f"{where}: {what} must be unique; {repeated} appear more than once")
