"""Deprecated alias of :mod:`jaxintent.arm.kinematics` (the arm is a layer of its own now).

Removed in 0.3; import ``jaxintent.arm.kinematics`` instead.
"""

import warnings

from jaxintent.arm.kinematics import *  # noqa: F403 -- the alias re-exports the public API

warnings.warn("jaxintent.robot.kinematics moved to jaxintent.arm.kinematics; the alias will "
              "be removed in 0.3", DeprecationWarning, stacklevel=2)
