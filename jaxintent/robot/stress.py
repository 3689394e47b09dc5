"""Deprecated alias of :mod:`jaxintent.stress` (the stress test is an application now).

Removed in 0.3; import ``jaxintent.stress`` instead.
"""

import warnings

from jaxintent.stress import *  # noqa: F403 -- the alias re-exports the whole public API
from jaxintent.stress import __all__  # noqa: F401

warnings.warn("jaxintent.robot.stress moved to jaxintent.stress; the alias will be removed in "
              "0.3", DeprecationWarning, stacklevel=2)
