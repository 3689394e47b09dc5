"""Which intentions of its scenario a dataset's training recordings cover."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from jaxintent.data.types import Dataset
from jaxintent.scenario import check_covered, uncovered

# The training parts, as the coverage error names them (with their importer folders).
TRAINING_PARTS = {
    "keywords": "keyword clips (keywords/<speaker>/<keyword>_<n>.wav)",
    "gesture": "gesture demonstrations (reach/ and robot/ files)",
    "gaze": "gaze recordings (gaze/ files)",
    "objects": "object scenes (objects/ files)",
}


def coverage(dataset: Dataset) -> dict[str, np.ndarray]:
    """Training examples per intention of each training part the dataset holds.

    Returns:
      part (``"keywords"``, ``"gesture"``, ``"gaze"``, ``"objects"``) -> [K] int counts in
      the scenario's intention order; keyword clips count under their intention's keyword.
    """
    scenario, k = dataset.scenario, dataset.scenario.num_intentions
    out = {}
    if dataset.keywords is not None:
        words = np.asarray(dataset.keywords.words).tolist()
        out["keywords"] = np.array([words.count(w) for w in scenario.keywords], np.int64)
    for part in ("gesture", "gaze", "objects"):
        data = getattr(dataset, part)
        if data is not None:
            out[part] = np.bincount(np.asarray(data.labels, np.int64), minlength=k)
    return out


def check_coverage(dataset: Dataset, parts: Sequence[str] = tuple(TRAINING_PARTS)) -> None:
    """Raises if a training part among ``parts`` lacks an intention of the scenario.

    Checked before any classifier trains, so that a dataset recorded for fewer intentions
    than its scenario holds fails at once, naming every part's missing intentions, and not
    after the keyword spotter's training. Parts the dataset does not hold, and parts other
    than the four training parts, are skipped.

    Raises:
      ValueError: naming the intentions missing in each part and the fix
        (``jaxintent.scenario.COVERAGE_FIX``).
    """
    counts = coverage(dataset)
    scenario = dataset.scenario
    gaps = {}
    for part in parts:
        if part in counts:
            missing = uncovered(scenario, counts[part])
            if part == "keywords":
                said = dict(zip(scenario.intention_names, scenario.keywords, strict=True))
                missing = [n if said[n] == n else f"{n} (said {said[n]!r})" for n in missing]
            gaps[TRAINING_PARTS[part]] = missing
    check_covered(gaps, where="dataset")
