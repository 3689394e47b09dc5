"""experiments/speech_diagnosis.py on the smoke config: it runs, and it measures what it
says (the held-out groups really are the sentence voices)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from jaxintent.config import load_config

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_the_diagnosis_measures_the_held_out_voices(tmp_path):
    subprocess.run([sys.executable, str(ROOT / "experiments" / "speech_diagnosis.py"),
                    "--config", "smoke", "--sentences", "1", "--repetitions", "1",
                    "--set", "speech.epochs=1", "--out", str(tmp_path)],
                   check=True, capture_output=True, timeout=600)
    result = json.loads((tmp_path / "diagnosis.json").read_text())
    assert (tmp_path / "windows.png").stat().st_size > 0
    world = load_config("smoke").world.speech
    for group, fields in (("test", ("sentence_female_voices", "sentence_male_voices")),
                          ("calibration", ("calibration_female_voices",
                                           "calibration_male_voices"))):
        speakers = result["isolated"][f"{group} sentence voices"]["per_speaker"]
        voices = {key.split("(")[1].rstrip(")") for key in speakers}
        assert voices == {v for f in fields for v in world[f]}, group
    keyword_voices = set(world.female_voices) | set(world.male_voices)
    for split in ("dev", "test"):
        speakers = result["isolated"][f"keyword speakers, {split}"]["per_speaker"]
        assert {key.split("(")[1].rstrip(")") for key in speakers} <= keyword_voices
    k = len(result["predicted_counts"])
    assert sum(result["predicted_counts"].values()) == k  # one sentence per intention
    for row in [*result["isolated"].values(), *result["sentences"].values()]:
        assert 0 <= row["interval"]["low"] <= row["accuracy"] <= row["interval"]["high"] <= 1
    assert set(result["window_hop_ms"]) == {"50", "100", "150", "200", "250"}
