"""The real pipeline at tiny size, for the test suite (runs in seconds, not minutes)."""

from ml_collections import config_dict

from jaxintent.configs import default


def get_config() -> config_dict.ConfigDict:
    c = default.get_config()
    c.world.episodes_per_intention = 2
    # The SVM's 5-fold Platt fit needs at least 5 examples per intention.
    c.world.gaze.recordings_per_intention = 10
    c.world.objects.placements_per_intention = 10
    c.world.gesture.demos_per_intention = 6
    c.world.gesture.ik_iterations = 60
    c.gesture.time_samples = 40
    # 4 speakers (2 train, 1 dev, 1 test) x 20 words x 2 repetitions in 2 styles, plus
    # windows of 2 sentences each; two short epochs.
    c.world.speech.female_speakers = 2
    c.world.speech.male_speakers = 2
    c.world.speech.styles_per_speaker = 2
    c.world.speech.repetitions = 2
    c.world.speech.training_sentences = 2
    c.world.speech.noise_per_kind = 1
    c.world.speech.noise_seconds = 2.0
    c.speech.epochs = 2
    c.speech.batch_size = 32
    c.world.calibration_episodes_per_intention = 2
    return c
