"""Forward and inverse kinematics of the handover arm, in JAX.

The arm is the Franka Emika Panda's modified Denavit-Hartenberg chain (Craig's
convention). ``arm.xml`` beside this file is the one copy of the model: :func:`load_arm`
compiles it with MuJoCo and reads the DH table, the tool transform and every limit back
from the compiled model, so the MJCF and these kinematics cannot drift apart.

Frames: the arm's base frame has x forward, z up, origin at the base. In the scene the
base stands at ``scenario.robot_base``, turned by ``scenario.robot_yaw`` about z.

Example:
  >>> import jax.numpy as jnp
  >>> from jaxintent.arm import kinematics
  >>> p, r = kinematics.forward_kinematics(jnp.asarray(kinematics.ARM.home))
  >>> [round(float(v), 3) for v in p]
  [0.307, 0.0, 0.487]
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

ARM_XML = Path(__file__).with_name("arm.xml")
NUM_JOINTS = 7
_NULL_SPACE_EPS = 1e-8  # m²: regularises J Jᵀ in the null-space projector only
# A minimum-jerk motion peaks at this multiple of its mean speed (s'(τ) = 30τ²(1 − τ)²).
MINIMUM_JERK_PEAK_SPEED = 15 / 8
# XLA:CPU (jaxlib 0.10.2) deadlocks running a vmapped IK of 8,192 or more targets in one
# call: every thread waits and the result never becomes ready (7,000 take 10 s on a 2-core
# CPU; `--xla_cpu_enable_concurrency_optimized_scheduler=false` also avoids it). On a CPU,
# :func:`in_cpu_blocks` runs such batches in blocks of this many rows.
CPU_IK_BLOCK = 4096


def minimum_jerk(tau):
    """Minimum-jerk position profile ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` on τ in [0, 1] (Flash &
    Hogan 1985): zero velocity and acceleration at both ends. Works on numpy and JAX."""
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def in_cpu_blocks(fn, *args):
    """``fn(*args)`` for a jitted, vmapped ``fn`` over the leading axis B of numpy ``args``;
    on a CPU, in blocks of :data:`CPU_IK_BLOCK` rows (see there why), the last one padded
    by repeating the last row so that one compilation serves every block. Other backends
    make one call. Returns ``fn``'s pytree with leading axis B."""
    b = len(args[0])
    block = CPU_IK_BLOCK if jax.default_backend() == "cpu" else b
    if b <= block:
        return fn(*map(jnp.asarray, args))
    parts = []
    for start in range(0, b, block):
        rows = np.minimum(np.arange(start, start + block), b - 1)
        parts.append(fn(*(jnp.asarray(x[rows]) for x in args)))
    return jax.tree.map(lambda *x: jnp.concatenate(x)[:b], *parts)


class ArmModel(NamedTuple):
    """Kinematic description of the arm (host constants, read from ``arm.xml``).

    Row i of the DH table describes joint i + 1: the link frame is
    ``RotX(alpha[i]) TransX(a[i]) RotZ(q[i]) TransZ(d[i])`` relative to the previous one.
    """

    dh_a: np.ndarray            # [7] a_{i-1} (m)
    dh_d: np.ndarray            # [7] d_i (m)
    dh_alpha: np.ndarray        # [7] alpha_{i-1} (rad)
    tool_position: np.ndarray   # [3] end-effector site in the link-7 frame (m)
    tool_rotation: np.ndarray   # [3, 3] end-effector site orientation in the link-7 frame
    joint_lower: np.ndarray     # [7] lower joint limits (rad)
    joint_upper: np.ndarray     # [7] upper joint limits (rad)
    velocity_limit: np.ndarray  # [7] joint velocity limits (rad/s)
    torque_limit: np.ndarray    # [7] actuator torque limits (N m)
    home: np.ndarray            # [7] the "home" keyframe: parking posture, start of reaches


def load_arm(path: str | Path = ARM_XML, site: str = "end_effector") -> ArmModel:
    """Compiles an arm MJCF with MuJoCo and reads its DH chain and limits.

    Args:
      path: MJCF file with bodies ``link1`` ... ``link7`` (one hinge each), a site ``site``
        on the last link's subtree, a custom numeric ``joint_velocity_limit`` [7],
        position actuators named ``joint1`` ... ``joint7`` and a keyframe ``home``.
      site: the end-effector site.

    Returns:
      The :class:`ArmModel`.

    Raises:
      ValueError: if a link body is not a modified-DH row (its quaternion is not a pure
        rotation about x, its position is not (a, -sin(alpha) d, cos(alpha) d), or its
        joint is not a hinge about z through the origin), or a named element is missing.
    """
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(path))

    def element(kind, name):
        index = mujoco.mj_name2id(m, kind, name)
        if index < 0:
            raise ValueError(f"{path}: no {kind.name[6:].lower()} named {name!r}")
        return index

    a, d, alpha = np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS)
    lower, upper = np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS)
    torque = np.zeros(NUM_JOINTS)
    parent = 0
    for i in range(NUM_JOINTS):
        name = f"link{i + 1}"
        body = element(mujoco.mjtObj.mjOBJ_BODY, name)
        if m.body_jntnum[body] != 1:
            raise ValueError(f"{path}: body {name!r} must hold exactly one joint")
        if i > 0 and m.body_parentid[body] != parent:
            raise ValueError(f"{path}: body {name!r} must be the child of link{i}")
        parent = body
        joint = m.body_jntadr[body]
        if (m.jnt_type[joint] != mujoco.mjtJoint.mjJNT_HINGE
                or not np.allclose(m.jnt_axis[joint], (0, 0, 1))
                or not np.allclose(m.jnt_pos[joint], 0)):
            raise ValueError(f"{path}: the joint of {name!r} must be a hinge about z "
                             "through the body origin (a modified-DH joint)")
        w, x, y, z = m.body_quat[body]
        if abs(y) > 1e-9 or abs(z) > 1e-9:
            raise ValueError(f"{path}: body {name!r} quat must rotate about x only "
                             f"(modified DH), got {m.body_quat[body]}")
        alpha[i] = 2 * np.arctan2(x, w)
        pos = m.body_pos[body]
        a[i] = pos[0]
        d[i] = np.cos(alpha[i]) * pos[2] - np.sin(alpha[i]) * pos[1]
        if not np.allclose(pos[1:], (-np.sin(alpha[i]) * d[i], np.cos(alpha[i]) * d[i]),
                           atol=1e-9):
            raise ValueError(f"{path}: body {name!r} pos must be (a, -sin(alpha) d, "
                             f"cos(alpha) d) for a modified-DH row, got {pos}")
        lower[i], upper[i] = m.jnt_range[joint]
        actuator = element(mujoco.mjtObj.mjOBJ_ACTUATOR, f"joint{i + 1}")
        torque[i] = m.actuator_forcerange[actuator, 1]

    # The end-effector site relative to link 7, through any fixed bodies in between.
    site_id = element(mujoco.mjtObj.mjOBJ_SITE, site)
    data = mujoco.MjData(m)
    mujoco.mj_kinematics(m, data)
    r7 = data.xmat[parent].reshape(3, 3)
    tool_position = r7.T @ (data.site_xpos[site_id] - data.xpos[parent])
    tool_rotation = r7.T @ data.site_xmat[site_id].reshape(3, 3)

    velocity = m.numeric_data[m.numeric_adr[element(mujoco.mjtObj.mjOBJ_NUMERIC,
                                                     "joint_velocity_limit")]:][:NUM_JOINTS]
    home = m.key_qpos[element(mujoco.mjtObj.mjOBJ_KEY, "home")].copy()
    return ArmModel(dh_a=a, dh_d=d, dh_alpha=alpha, tool_position=tool_position,
                    tool_rotation=tool_rotation, joint_lower=lower, joint_upper=upper,
                    velocity_limit=velocity.copy(), torque_limit=torque, home=home)


ARM: ArmModel = load_arm()


def _rot_x(angle):
    c, s = jnp.cos(angle), jnp.sin(angle)
    one, zero = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([one, zero, zero]), jnp.stack([zero, c, -s]),
                      jnp.stack([zero, s, c])])


def _rot_z(angle):
    c, s = jnp.cos(angle), jnp.sin(angle)
    one, zero = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([c, -s, zero]), jnp.stack([s, c, zero]),
                      jnp.stack([zero, zero, one])])


@jax.jit
def forward_kinematics(q: jax.Array, base_position=(0.0, 0.0, 0.0), base_yaw=0.0,
                       arm: ArmModel = ARM) -> tuple[jax.Array, jax.Array]:
    """End-effector pose for joint angles ``q``.

    Composes the modified-DH transforms
    ``T = B · Π_i RotX(alpha_i) TransX(a_i) RotZ(q_i) TransZ(d_i) · T_tool``,
    with ``B`` the base pose (translation ``base_position``, rotation ``base_yaw`` about z).
    Write for one configuration; ``jax.vmap`` for many.

    Args:
      q: [7] joint angles (rad).
      base_position: [3] base position in the scene (``scenario.robot_base``).
      base_yaw: base rotation about z (``scenario.robot_yaw``).
      arm: the arm (default: ``arm.xml``).

    Returns:
      ``(position [3], rotation [3, 3])`` of the end-effector site in the scene frame.
    """
    dtype = jnp.result_type(q)
    rotation = _rot_z(jnp.asarray(base_yaw, dtype))
    position = jnp.asarray(base_position, dtype)
    for i in range(NUM_JOINTS):
        rx = _rot_x(jnp.asarray(arm.dh_alpha[i], dtype))
        # TransX(a) then RotX(alpha): the joint origin sits at a along the old x axis.
        position = position + rotation @ jnp.asarray([arm.dh_a[i], 0.0, 0.0], dtype)
        rotation = rotation @ rx @ _rot_z(q[i])
        position = position + rotation[:, 2] * arm.dh_d[i]
    position = position + rotation @ jnp.asarray(arm.tool_position, dtype)
    rotation = rotation @ jnp.asarray(arm.tool_rotation, dtype)
    return position, rotation


class IKResult(NamedTuple):
    """Result of :func:`inverse_kinematics` (add a leading batch axis under ``vmap``)."""

    q: jax.Array        # [7] joint angles, within the joint limits
    error: jax.Array    # [] distance from the end effector to the target (m)
    success: jax.Array  # [] bool, error <= tolerance


@jax.jit(static_argnames="iterations")
def inverse_kinematics(target_position: jax.Array, q0: jax.Array, base_position=(0., 0., 0.),
                       base_yaw=0.0, *, posture: jax.Array | None = None,
                       iterations: int = 100, damping: float = 0.05,
                       posture_gain: float = 0.1, max_step: float = 0.1,
                       tolerance: float = 1e-3, arm: ArmModel = ARM) -> IKResult:
    """Position-only inverse kinematics by damped least squares within the joint limits.

    Each of a fixed number of iterations (so the function is ``vmap``- and ``jit``-friendly)
    takes the damped least-squares step (Wampler 1986; Buss 2004)
    ``dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e + (I - J⁺ J) k (q_posture - q)``,
    with ``e`` the position error (clipped to ``max_step`` metres), ``J`` the [3, 7]
    position Jacobian and ``J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹`` (the projector ``I - J⁺ J`` uses an
    all but undamped ``J⁺``). The second term uses the arm's redundancy to stay near
    ``posture``, so that nearby targets give nearby solutions. The joints are clipped
    into their limits after every step. Orientation is not controlled (position only).

    Args:
      target_position: [3] target of the end-effector site, scene frame.
      q0: [7] initial joint angles.
      base_position, base_yaw: the base pose, as in :func:`forward_kinematics`.
      posture: [7] posture the null-space term pulls towards (default ``q0``).
      iterations: number of steps (static).
      damping: λ (m); trades accuracy near singularities for bounded steps.
      posture_gain: k, the null-space pull per step.
      max_step: largest Cartesian error used in one step (m).
      tolerance: error (m) under which the target counts as reached.
      arm: the arm.

    Returns:
      :class:`IKResult`; ``success`` is False for targets the arm cannot reach (or not
      within ``iterations``): the joints then hold the closest configuration found.
    """
    q0 = jnp.asarray(q0)
    target = jnp.asarray(target_position, q0.dtype)
    posture = q0 if posture is None else jnp.asarray(posture, q0.dtype)
    lower = jnp.asarray(arm.joint_lower, q0.dtype)
    upper = jnp.asarray(arm.joint_upper, q0.dtype)

    def position(q):
        return forward_kinematics(q, base_position, base_yaw, arm)[0]

    def step(_, q):
        error = target - position(q)
        norm = jnp.linalg.norm(error)
        error = error * jnp.minimum(1.0, max_step / jnp.maximum(norm, 1e-12))
        jac = jax.jacfwd(position)(q)
        eye = jnp.eye(3, dtype=q.dtype)
        pinv = jac.T @ jnp.linalg.solve(jac @ jac.T + damping**2 * eye, eye)
        # The projector uses an all but undamped pseudo-inverse: with the damped one the
        # posture pull leaks into the task space and leaves a steady error of about
        # λ² / σ² of that pull. Its eigenvalues stay in [0, 1] even at singularities.
        exact = jac.T @ jnp.linalg.solve(jac @ jac.T + _NULL_SPACE_EPS * eye, eye)
        null = jnp.eye(NUM_JOINTS, dtype=q.dtype) - exact @ jac
        dq = pinv @ error + null @ (posture_gain * (posture - q))
        return jnp.clip(q + dq, lower, upper)

    q = jax.lax.fori_loop(0, iterations, step, jnp.clip(q0, lower, upper))
    error = jnp.linalg.norm(target - position(q))
    return IKResult(q=q, error=error, success=error <= tolerance)
