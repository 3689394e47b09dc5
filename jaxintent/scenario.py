"""The kitchen scenario: intentions, their locations, scene objects and placement habits.

The values live in ``configs/kitchen.py`` (a config, not constants in code); this module
gives them a typed, validated form that every other part reads. A dataset carries its
scenario in its manifest, so a dataset on disk is self-describing.

Scene frame (metres): x points from the seated person across the table, y to the
person's left, z up; the floor is z = 0.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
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
        k, n = len(self.intentions), len(self.objects)
        if k < 2:
            raise ValueError(f"scenario needs at least 2 intentions, got {k}")
        names = [i.name for i in self.intentions]
        if len(set(names)) != k:
            raise ValueError(f"scenario intention names must be unique, got {names}")
        keywords = [i.keyword for i in self.intentions]
        if len(set(keywords)) != k:
            raise ValueError(f"scenario keywords must be unique, got {keywords}")
        clash = set(keywords) & set(self.unknown_words)
        if clash:
            raise ValueError(f"scenario unknown_words must not hold keywords: {sorted(clash)}")
        habits = np.asarray(self.habits, dtype=float)
        if habits.shape != (k, n):
            raise ValueError(f"scenario habits must be [{k}, {n}] (intentions x objects), "
                             f"got shape {habits.shape}")
        if not np.all((habits >= 0) & (habits <= 1)):
            raise ValueError("scenario habits are probabilities and must lie in [0, 1]")
        for t in self.sentence_templates + sum((i.templates for i in self.intentions), ()):
            if t.count("{keyword}") != 1:
                raise ValueError(f"sentence template {t!r} must hold exactly one '{{keyword}}'")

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
        """Builds a scenario from a mapping (a config section or a manifest entry)."""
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
            raise ValueError(f"scenario has unknown fields {unknown}")

        def tup(x):
            return tuple(tup(v) for v in x) if isinstance(x, list | tuple) else x

        intentions = tuple(
            Intention(name=str(i["name"]), keyword=str(i["keyword"]),
                      location=tuple(float(v) for v in i["location"]),
                      templates=tuple(str(t) for t in i.get("templates", ())))
            for i in d.pop("intentions")
        )
        return cls(intentions=intentions, **{k: tup(v) for k, v in d.items()})
