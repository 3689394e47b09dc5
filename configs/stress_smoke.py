"""The stress test at smoke size: ``jaxintent stress --config stress_smoke``.

The smoke world's classifiers (train them once with ``jaxintent reproduce --config smoke``
and pass ``--classifiers runs/smoke``, or let the command train them), observation pools
of one world episode per intention and sensor condition, and 50 test episodes. Its numbers
mean nothing: it shows what the stress test writes, in under a minute on a 2-core CPU once
the classifiers are trained, and checks an installation (CI runs it from the built wheel).
"""

from ml_collections import config_dict

from jaxintent.apps import stress
from jaxintent.configs import smoke
from jaxintent.robot import episode, gate


def get_config() -> config_dict.ConfigDict:
    c = smoke.get_config()
    c.robot = episode.default_config()
    c.gate = gate.default_config()
    c.stress = stress.default_config()
    c.stress.episodes = 50
    c.stress.draws.calibration_episodes = 50
    c.stress.pool.per_intention = 1
    c.stress.simulation.video_episodes = 1
    return c
