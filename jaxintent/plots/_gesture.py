"""Figure of a fitted mixture of interaction primitives."""

from __future__ import annotations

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
    conditioning and conditioned on the end points of ``num_conditioned``
    demonstrations, with the human end points they were conditioned on. Right: the
    joint trajectories of the first of those, mean ± 2σ.

    Args:
      params: a fitted mixture (``gesture.fit``).
      reaches: demonstrations to draw (the ones fitted on, or any others): wrist paths
        [T_i, 3] (m) and [N] labels; ``intention`` needs at least one.
      scenario: for the intentions' names and locations and the robot's base pose.
      intention: the intention whose conditioned handovers are drawn.
      num_conditioned: how many of its demonstrations to condition on.

    Returns:
      A figure of three panels.
    """
    colours = matplotlib.colormaps["tab10"]
    fig = Figure(figsize=(17, 5.5))
    axes = fig.subplots(1, 3)
    _human_panel(axes[0], params, reaches, scenario, colours)
    means, covs = _conditioned_panel(axes[1], params, reaches, scenario, colours,
                                     intention=intention, num_conditioned=num_conditioned)
    _joint_panel(axes[2], params, means, covs, colours)
    fig.tight_layout()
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
            ax.add_patch(Ellipse(mean[t, :2], width, height, angle=angle, fill=False,
                                 color=colour, lw=0.8))
        loc = scenario.locations[k]
        ax.plot(loc[0], loc[1], "x", color=colour, ms=8, mew=2)
    ax.plot(*scenario.wrist_rest[:2], "ko", ms=5)
    ax.set(title="Human primitives, mean ± 2σ; demos; locations (x)",
           xlabel="x (m)", ylabel="y (m)", aspect="equal")
    ax.legend(fontsize=7, loc="best")


def _conditioned_panel(ax, params, reaches, scenario, colours, *, intention,
                       num_conditioned):
    """The robot's end-effector paths for ``intention``, unconditioned and conditioned.

    Returns:
      ``(means, covs)``: the conditioned joint trajectories' means and covariances.
    """
    demos = [h for h, label in zip(reaches.human, reaches.labels, strict=True)
             if label == intention][:num_conditioned]
    ends = jnp.asarray(np.stack([d[-1] for d in demos]), params.mean.dtype)
    means, covs = jax.vmap(gesture.condition_on_end_point, in_axes=(None, None, 0))(
        params, jnp.asarray(intention), ends)
    prior_mean, _ = gesture.promp.trajectory_distribution(
        gesture.robot_primitive(params, intention), params.phase)

    def tool_path(q):
        return jax.vmap(lambda qt: kinematics.forward_kinematics(
            qt, scenario.robot_base, scenario.robot_yaw)[0])(q)

    unconditioned = np.asarray(tool_path(prior_mean))
    ax.plot(unconditioned[:, 0], unconditioned[:, 1], "k--", lw=2, label="unconditioned mean")
    for i, q in enumerate(means):
        xyz = np.asarray(tool_path(q))
        colour = colours(i % 10)
        ax.plot(xyz[:, 0], xyz[:, 1], color=colour, lw=1.5,
                label="conditioned" if i == 0 else None)
        ax.plot(ends[i, 0], ends[i, 1], "o", color=colour, mfc="none", ms=9,
                label="human end point" if i == 0 else None)
    ax.plot(*scenario.robot_base[:2], "ks", ms=8, label="robot base")
    ax.set(title=f"Robot end effector, '{scenario.intention_names[intention]}'",
           xlabel="x (m)", ylabel="y (m)", aspect="equal")
    ax.legend(fontsize=7)
    return means, covs


def _joint_panel(ax, params, means, covs, colours) -> None:
    """The first conditioned joint trajectory, mean ± 2σ."""
    mean = np.asarray(means[0])
    std = np.sqrt(np.diagonal(np.asarray(covs[0]), axis1=1, axis2=2))
    z = np.asarray(params.phase)
    for j in range(mean.shape[1]):
        colour = colours(j % 10)
        ax.plot(z, mean[:, j], color=colour, label=f"joint {j + 1}")
        ax.fill_between(z, mean[:, j] - 2 * std[:, j], mean[:, j] + 2 * std[:, j],
                        color=colour, alpha=0.2)
    ax.set(title="Conditioned joint trajectory, mean ± 2σ", xlabel="phase", ylabel="rad")
    ax.legend(fontsize=7, ncol=2)
