"""Test sentences built from the tiny world's isolated clips."""

import numpy as np


def clip_of(clips, word, speaker):
    """The first clip of ``word`` said by ``speaker``: [16000] int16."""
    return clips.audio[(clips.words == word) & (clips.speakers == speaker)][0]


def sentence_of(clips, keyword, speaker):
    """'please <keyword> the': isolated clips laid end to end (3 s)."""
    return np.concatenate([clip_of(clips, w, speaker) for w in ("please", keyword, "the")])
