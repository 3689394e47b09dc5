"""The 7-DoF handover arm: its MJCF (``arm.xml``) and JAX forward/inverse kinematics.

A layer of its own because the gesture demonstrations, the simulated world and the robot
all use the same arm; it imports only the core (and MuJoCo, to compile ``arm.xml`` once
and read its DH chain and limits back).
"""

from jaxintent.arm import kinematics
from jaxintent.arm.kinematics import ARM, ARM_XML, ArmModel, load_arm

__all__ = ["ARM", "ARM_XML", "ArmModel", "kinematics", "load_arm"]
