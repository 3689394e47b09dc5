"""``manifest.json``: its constants, how ``save`` builds it and how ``load`` checks it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from jaxintent.data._json import read_json
from jaxintent.data.types import SAMPLE_RATE, Dataset
from jaxintent.scenario import Scenario

FORMAT = "jaxintent-dataset"
# 2: episodes may carry a clock (clock_* keys in episodes.npz); a version-1 dataset has
# none and reads as the synchronous timeline.
FORMAT_VERSION = 2
MANIFEST = "manifest.json"
REQUIRED_FIELDS = ("format", "format_version", "scenario", "sample_rates", "parts")
EPISODE_SPLITS = {"episodes": "test", "calibration": "calibration"}


def build_manifest(d: Dataset, parts: dict[str, Any]) -> dict[str, Any]:
    """The manifest of ``d``, whose parts were written as the file index ``parts``."""
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "scenario": d.scenario.to_dict(),
        "intentions": list(d.scenario.intention_names),
        "sample_rates": {"speech": SAMPLE_RATE,
                         "gesture": _rate(d, "gesture"), "gaze": _rate(d, "gaze")},
        "parts": parts,
        "provenance": d.provenance,
    }


def _rate(d: Dataset, modality: str) -> float | None:
    splits = [e for e in (d.episodes, d.calibration) if e is not None]
    for part in (getattr(d, modality), *(getattr(e, modality) for e in splits)):
        if part is not None:
            return float(part.sample_rate)
    return None


def read_manifest(root: Path) -> tuple[dict[str, Any], Scenario]:
    """Reads and checks ``root/manifest.json``; returns it and its scenario.

    Raises:
      ValueError: naming the manifest and the field at fault.
    """
    manifest_path = root / MANIFEST
    if not root.exists():
        raise ValueError(f"{root}: does not exist")
    if not root.is_dir():
        raise ValueError(f"{root}: is a file; a dataset is a directory with a {MANIFEST}")
    if not manifest_path.is_file():
        raise ValueError(f"{root}: not a jaxintent dataset (no {MANIFEST})")
    manifest = read_json(manifest_path, what="a dataset manifest")
    if not isinstance(manifest, dict):
        raise ValueError(f"{manifest_path}: expected a JSON object, got "
                         f"{type(manifest).__name__}")
    missing = [f for f in REQUIRED_FIELDS if f not in manifest]
    if missing:
        raise ValueError(f"{manifest_path}: missing fields {missing} (required: "
                         f"{list(REQUIRED_FIELDS)})")
    if manifest["format"] != FORMAT:
        raise ValueError(f"{manifest_path}: 'format' must be {FORMAT!r}, got "
                         f"{manifest['format']!r}")
    version = manifest["format_version"]
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise ValueError(f"{manifest_path}: format_version {version!r} is newer than this "
                         f"jaxintent reads ({FORMAT_VERSION}); upgrade jaxintent")
    try:
        scenario = Scenario.from_dict(manifest["scenario"])
    except (ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{manifest_path}: field 'scenario': {e}") from None
    for field in ("sample_rates", "parts"):
        if not isinstance(manifest[field], dict):
            raise ValueError(f"{manifest_path}: field {field!r} must be an object, got "
                             f"{type(manifest[field]).__name__}")
    rate = manifest["sample_rates"].get("speech", SAMPLE_RATE)
    if rate != SAMPLE_RATE:
        raise ValueError(f"{manifest_path}: sample_rates.speech must be {SAMPLE_RATE}, got "
                         f"{rate}")
    return manifest, scenario
