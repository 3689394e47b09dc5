"""The main job with ten times the paper's test set: 900 test and 900 calibration episodes.

The paper's 90 test episodes give accuracies to about ±6 % (95 % bootstrap interval);
900 bring that to about ±2 % and let the learned fusion be fitted on 900 calibration
episodes. Training data and classifiers are the default config's; only the number of
multimodal episodes changes (synthesising and classifying 1,800 sentences takes most of
the extra time on a CPU).
"""

from ml_collections import config_dict

from jaxintent.configs import default


def get_config() -> config_dict.ConfigDict:
    c = default.get_config()
    c.world.episodes_per_intention = 100
    c.world.calibration_episodes_per_intention = 100
    return c
