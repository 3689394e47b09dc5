"""Figure of a fitted mixture of interaction primitives."""

from __future__ import annotations

import textwrap
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from jaxintent import gesture
from jaxintent.arm import kinematics

if TYPE_CHECKING:
    from jaxintent.data.types import Reaches
    from jaxintent.scenario import Scenario


def gesture_primitives(params: gesture.MoIPParams, reaches: Reaches, scenario: Scenario, *,
                       intention: int = 0, num_conditioned: int = 4) -> Figure:
    """Three panels of the learned interaction primitives.

    Left: each intention's human primitive in the table plane (mean wrist path and 2σ
    ellipses at ten phases) over the demonstrations. Middle: for ``intention``, the
    robot's end-effector path (forward kinematics of the mean joint trajectory) without
    conditioning and conditioned on the wrist end points of ``num_conditioned``
    demonstrations, with those end points and, where ``reaches`` holds robot
    demonstrations, each demonstration's handover point (forward kinematics of its last
    joint configuration). Right: the joint trajectories of the first of those, mean ± 2σ.

    The conditioned paths do not end at the wrist end points they were conditioned on,
    and should not: the robot was taught to hand over where the person's hand is, a
    fixed offset beyond the wrist along the reach (``world.gesture.handover_offset`` and
    ``handover_height``, 10 cm and 2 cm in the default world). The caption under the
    figure gives the measured gaps: to the wrist (that offset), to the demonstrations'
    handover points (the model's error), and how far the observation noise R lets the
    posterior wrist end point move from the observation.

    Args:
      params: a fitted mixture (``gesture.fit``).
      reaches: demonstrations to draw (the ones fitted on, or any others): wrist paths
        [T_i, 3] (m) and [N] labels, robot joint paths [T'_i, 7] (rad) if known;
        ``intention`` needs at least one.
      scenario: for the intentions' names and locations and the robot's base pose.
      intention: the intention whose conditioned handovers are drawn.
      num_conditioned: how many of its demonstrations to condition on.

    Returns:
      A figure of three panels with a caption.
    """
    colours = matplotlib.colormaps["tab10"]
    fig = Figure(figsize=(17, 6.4), layout="constrained")
    axes = fig.subplots(1, 3, width_ratios=(1, 1, 1.1))
    _human_panel(axes[0], params, reaches, scenario, colours)
    means, covs, caption = _conditioned_panel(axes[1], params, reaches, scenario, colours,
                                              intention=intention,
                                              num_conditioned=num_conditioned)
    _joint_panel(axes[2], params, intention, means, covs, colours)
    fig.supxlabel(caption, fontsize=9, ha="center")
    return fig


def _human_panel(ax, params, reaches, scenario, colours) -> None:
    """Each intention's human primitive in the table plane over its demonstrations."""
    phase = jnp.linspace(0.0, 1.0, 100)
    for k, name in enumerate(scenario.intention_names):
        colour = colours(k % 10)
        for x in (h for h, label in zip(reaches.human, reaches.labels, strict=True)
                  if label == k):
            ax.plot(x[:, 0], x[:, 1], color=colour, lw=0.5, alpha=0.35)
        mean, cov = gesture.promp.trajectory_distribution(gesture.human_primitive(params, k),
                                                          phase)
        mean, cov = np.asarray(mean), np.asarray(cov)
        ax.plot(mean[:, 0], mean[:, 1], color=colour, lw=2, label=name)
        for t in np.linspace(0, len(phase) - 1, 10).astype(int):
            values, vectors = np.linalg.eigh(cov[t, :2, :2])
            angle = np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1]))
            width, height = 4 * np.sqrt(np.maximum(values[::-1], 0))  # 2σ each side
            ax.add_patch(Ellipse((float(mean[t, 0]), float(mean[t, 1])), width, height,
                                 angle=angle, fill=False, color=colour, lw=0.8))
        loc = scenario.locations[k]
        ax.plot(loc[0], loc[1], "x", color=colour, ms=8, mew=2)
    ax.plot(*scenario.wrist_rest[:2], "ko", ms=5)
    ax.set(title="Human primitives (colour: intention), mean ± 2σ;\n"
                 "thin: demonstrations; x: object locations; dot: wrist rest",
           xlabel="x (m)", ylabel="y (m)", aspect="equal")
    ax.title.set_fontsize(10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="intention",
              title_fontsize=7)


def _conditioned_panel(ax, params, reaches, scenario, colours, *, intention,
                       num_conditioned):
    """The robot's end-effector paths for ``intention``, unconditioned and conditioned.

    Returns:
      ``(means, covs, caption)``: the conditioned joint trajectories' means and
      covariances, and the figure's caption with the measured end-point gaps.
    """
    chosen = [i for i, label in enumerate(reaches.labels) if label == intention]
    chosen = chosen[:num_conditioned]
    ends = jnp.asarray(np.stack([reaches.human[i][-1] for i in chosen]), params.mean.dtype)
    means, covs = jax.vmap(gesture.condition_on_end_point, in_axes=(None, None, 0))(
        params, jnp.asarray(intention), ends)
    prior_mean, _ = gesture.promp.trajectory_distribution(
        gesture.robot_primitive(params, intention), params.phase)

    def tool(q):
        return kinematics.forward_kinematics(q, scenario.robot_base, scenario.robot_yaw)[0]

    def tool_path(q):
        return jax.vmap(tool)(q)

    unconditioned = np.asarray(tool_path(prior_mean))
    ax.plot(unconditioned[:, 0], unconditioned[:, 1], "k--", lw=2, label="unconditioned mean")
    handovers = (None if reaches.robot is None else np.stack(
        [np.asarray(tool(jnp.asarray(reaches.robot[i][-1], params.mean.dtype)))
         for i in chosen]))
    end_points = np.asarray(ends)
    colour = colours(intention % 10)  # colour means the intention, in every panel
    tips = []
    for i, q in enumerate(means):
        xyz = np.asarray(tool_path(q))
        tips.append(xyz[-1])
        ax.plot(xyz[:, 0], xyz[:, 1], color=colour, lw=1.5,
                label="conditioned mean paths" if i == 0 else None)
        ax.plot(end_points[i, 0], end_points[i, 1], "o", color=colour, mfc="none", ms=9,
                label="wrist end points conditioned on" if i == 0 else None)
        if handovers is not None:
            ax.plot(handovers[i, 0], handovers[i, 1], "+", color="k", ms=10, mew=1.5,
                    label="their demonstrations' handover points" if i == 0 else None)
            # The taught offset: from the wrist end point to where the robot hands over.
            ax.annotate("", handovers[i, :2], end_points[i, :2],
                        arrowprops={"arrowstyle": "->", "color": "0.4", "lw": 0.8})
    ax.plot(*scenario.robot_base[:2], "ks", ms=8, label="robot base")
    ax.set(title=f"Robot end effector for '{scenario.intention_names[intention]}', "
                 f"conditioned on {len(chosen)} wrist end points" +
                 ("\narrows: the taught handover offset" if handovers is not None else ""),
           xlabel="x (m)", ylabel="y (m)", aspect="equal")
    ax.title.set_fontsize(10)
    ax.legend(fontsize=7, loc="best")
    return means, covs, _caption(params, intention, end_points, np.stack(tips), handovers)


def _caption(params, intention, ends, tips, handovers) -> str:
    """What the middle panel's gaps are, measured: the handover offset, not an error."""
    wrist_gap = 100 * np.linalg.norm(tips - ends, axis=1)  # cm
    # The posterior mean of the wrist end point itself: how far R lets it leave y.
    prim = gesture.human_primitive(params, intention)
    h = gesture.promp.observation_matrix(jnp.ones((), params.mean.dtype), params.centers,
                                         params.width, gesture.HUMAN_DOFS)
    gain, _ = gesture.conditioning_gain(prim.cov, h, params.noise_cov)
    prior_end = np.asarray(h @ prim.mean)
    posterior_end = prior_end + (ends - prior_end) @ np.asarray(h @ gain).T
    pull = 1000 * np.linalg.norm(posterior_end - ends, axis=1)  # mm
    noise = 1000 * float(np.sqrt(np.asarray(params.noise_cov)[0, 0]))
    text = (f"Middle: the conditioned paths end {wrist_gap.min():.1f}–{wrist_gap.max():.1f} "
            "cm (in 3-D) from the wrist end points they were conditioned on (o). That gap is "
            "taught, not a conditioning error: the robot's demonstrations hand the object over "
            "beyond the wrist along the reach and a little higher, where the person's hand is "
            "(world.gesture.handover_offset and handover_height)")
    if handovers is not None:
        miss = 1000 * np.linalg.norm(tips - handovers, axis=1)  # mm
        text += (f", and the paths end {miss.mean():.0f} mm on average (at most "
                 f"{miss.max():.0f} mm) from their demonstrations' handover points (+)")
    text += (f". The observation noise R ({noise:.0f} mm per axis) moves the posterior "
             f"wrist end point only {pull.mean():.1f} mm from the observed one.")
    return "\n".join(textwrap.wrap(text, 190))


def _joint_panel(ax, params, intention, means, covs, colours) -> None:
    """The first conditioned joint trajectory, mean ± 2σ, each joint labelled at its end."""
    mean = np.asarray(means[0])
    std = np.sqrt(np.diagonal(np.asarray(covs[0]), axis1=1, axis2=2))
    z = np.asarray(params.phase)
    colour = colours(intention % 10)
    for j in range(mean.shape[1]):
        ax.plot(z, mean[:, j], color=colour)
        ax.fill_between(z, mean[:, j] - 2 * std[:, j], mean[:, j] + 2 * std[:, j],
                        color=colour, alpha=0.2)
    # Labels at the right ends, pushed apart where joints end at nearly the same angle:
    # the mean of the spacings pushed upwards and downwards keeps every gap and centres
    # each crowded group on its lines.
    low, high = float((mean - 2 * std).min()), float((mean + 2 * std).max())
    gap = 0.035 * (high - low)
    order = np.argsort(mean[-1])
    up, down = mean[-1, order].copy(), mean[-1, order].copy()
    for i in range(1, len(up)):
        up[i] = max(up[i], up[i - 1] + gap)
    for i in range(len(down) - 2, -1, -1):
        down[i] = min(down[i], down[i + 1] - gap)
    at = (up + down) / 2
    for j, y in zip(order, at, strict=True):
        ax.text(z[-1] + 0.02, y, f"joint {j + 1}", va="center", ha="left", fontsize=7)
    ax.set_xlim(z[0], z[-1] + 0.16)
    ax.set_ylim(min(low, float(at.min())) - gap, max(high, float(at.max())) + gap)
    ax.set(title="First conditioned joint trajectory, mean ± 2σ",
           xlabel="phase (0 start, 1 handover)", ylabel="joint angle (rad)")
    ax.title.set_fontsize(10)
