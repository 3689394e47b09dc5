"""Dataset types, the on-disk format (``save`` / ``load``), validated WAV I/O, the
importer of plain folders of recordings (``from_folders``, and ``to_folders``, its
inverse) and the episode clock
(:mod:`jaxintent.data.clock`: when each recording was made, what was seen by when)."""

from jaxintent.data import clock
from jaxintent.data._export import to_folders
from jaxintent.data._import import from_folders
from jaxintent.data.io import FORMAT_VERSION, check_dataset, load, save, summary
from jaxintent.data.outputs import ClassifierOutputs, load_outputs, save_outputs
from jaxintent.data.types import (
    GAZE_RATE,
    SAMPLE_RATE,
    TRACKER_RATE,
    Clock,
    Dataset,
    Episodes,
    GazeRecordings,
    KeywordClips,
    ObjectPlacements,
    Reaches,
    Sentences,
)
from jaxintent.data.wav import read_wav, write_wav

__all__ = [
    "FORMAT_VERSION", "GAZE_RATE", "SAMPLE_RATE", "TRACKER_RATE", "ClassifierOutputs",
    "Clock", "Dataset", "Episodes", "GazeRecordings", "KeywordClips", "ObjectPlacements",
    "Reaches", "Sentences", "check_dataset", "clock", "from_folders", "load", "load_outputs",
    "read_wav", "save", "save_outputs", "summary", "to_folders", "write_wav",
]
