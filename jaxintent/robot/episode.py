"""One handover episode: the plan, the reference the joints track, and what the run shows.

Once the gate has decided an intention k, the robot

1. **fetches the object** (intentions it carries an object for): from the ``home`` posture
   to a pre-grasp pose ``approach_height`` above the object, down to the object, a
   ``grasp_time`` pause while the gripper closes, and back up. Each segment is a
   minimum-jerk joint motion (``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``, Flash & Hogan 1985) between
   inverse-kinematics solutions, timed so that no joint exceeds ``velocity_fraction`` of
   its limit (a minimum-jerk profile peaks at 15/8 of its mean speed);
2. **hands it over** along the interaction primitive conditioned on the person's observed
   wrist end point (:func:`jaxintent.gesture.condition_on_end_point`): its mean joint
   trajectory ``m(z)`` over phase z, started from wherever step 1 ended by fading the
   offset out with the same minimum-jerk profile,
   ``q(z) = m(z) + (1 − s(z)) (q_lift − m(0))``, so the arm ends exactly on the
   conditioned handover pose. Phase runs over the demonstrations' mean duration for k,
   stretched where the conditioned trajectory would exceed the velocity margin. For an
   intention in ``offers_arm`` (help to stand up) step 1 is skipped: the arm is offered at
   the conditioned pose.

The **grasp is a kinematic attachment**: the object is not a simulated body. When the
gripper closes, the object whose centre lies within ``grasp_radius`` of the tool centre
point (the nearest, if several) is held, and from then on moves with the gripper; none
within reach means the grasp failed. Objects weigh a few hundred grams against 12-87 N m
drives, so leaving the payload out of the arm's dynamics changes its tracking little; in
exchange the model keeps 7 degrees of freedom and no equality constraint, which is what
makes MJX fast.

The reference is a closed-form function of time (:func:`reference`), evaluated per
control step by both backends: MuJoCo C gets it as open-loop controls, MJX evaluates it
inside its scan. :class:`Monitor` accumulates what the run shows step by step (the same
code on both backends) and :func:`outcome` turns it into the episode's result.

Everything here is written for one episode; ``jax.vmap`` over episodes. The code lives
in private modules (the controller, the plan and its reference, the monitor and the
outcome); this module is their public face.
"""

from jaxintent.robot._controller import (
    Controller,
    Limits,
    default_config,
    make_controller,
)
from jaxintent.robot._outcome import (
    ABSTAINED,
    INVALID,
    MISSED,
    OUTCOMES,
    SUCCESS,
    UNREACHABLE,
    WRONG_OBJECT,
    Monitor,
    Outcome,
    monitor_init,
    monitor_states,
    monitor_update,
    outcome,
    outcomes,
)
from jaxintent.robot._plan import (
    NUM_PICK_SEGMENTS,
    HandoverPlan,
    hold_plan,
    num_steps,
    plan_handover,
    plan_handovers,
    reference,
)

__all__ = [
    "ABSTAINED", "Controller", "HandoverPlan", "INVALID", "Limits", "MISSED", "Monitor",
    "NUM_PICK_SEGMENTS", "OUTCOMES", "Outcome", "SUCCESS", "UNREACHABLE", "WRONG_OBJECT",
    "default_config", "hold_plan", "make_controller", "monitor_init", "monitor_states",
    "monitor_update", "num_steps", "outcome", "outcomes", "plan_handover", "plan_handovers",
    "reference",
]
