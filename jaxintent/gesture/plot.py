"""Figure of a fitted mixture: human primitives with demonstrations, conditioned handovers."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxintent.data.types import Reaches
from jaxintent.gesture import interaction, promp
from jaxintent.arm import kinematics
from jaxintent.scenario import Scenario


def plot_primitives(params: interaction.MoIPParams, reaches: Reaches, scenario: Scenario,
                    path: str | Path, *, intention: int = 0, num_conditioned: int = 4) -> Path:
    """Writes a three-panel figure of the learned interaction primitives.

    Left: each intention's human primitive in the table plane (mean wrist path and 2σ
    ellipses at ten phases) over the demonstrations. Middle: for ``intention``, the
    robot's end-effector path (forward kinematics of the mean joint trajectory) without
    conditioning and conditioned on the end points of ``num_conditioned``
    demonstrations, with the human end points they were conditioned on. Right: the
    joint trajectories of the first of those, mean ± 2σ.

    Args:
      params: a fitted mixture.
      reaches: demonstrations to draw (the ones fitted on, or any others).
      scenario: for the intentions' names and locations and the robot's base pose.
      path: output image file (the suffix picks the format, e.g. ``.png`` or ``.pdf``).
      intention: the intention whose conditioned handovers are drawn.
      num_conditioned: how many of its demonstrations to condition on.

    Returns:
      The path written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    path = Path(path)
    colours = plt.get_cmap("tab10")
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.5))
    ax = axes[0]
    phase = jnp.linspace(0.0, 1.0, 100)
    for k, name in enumerate(scenario.intention_names):
        colour = colours(k % 10)
        for x in (h for h, label in zip(reaches.human, reaches.labels, strict=True)
                  if label == k):
            ax.plot(x[:, 0], x[:, 1], color=colour, lw=0.5, alpha=0.35)
        mean, cov = promp.trajectory_distribution(interaction.human_primitive(params, k), phase)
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

    # Conditioned handovers for one intention.
    demos = [h for h, label in zip(reaches.human, reaches.labels, strict=True)
             if label == intention][:num_conditioned]
    ends = jnp.asarray(np.stack([d[-1] for d in demos]), params.mean.dtype)
    means, covs = jax.vmap(interaction.condition_on_end_point, in_axes=(None, None, 0))(
        params, jnp.asarray(intention), ends)
    prior_mean, _ = promp.trajectory_distribution(
        interaction.robot_primitive(params, intention), params.phase)

    def tool_path(q):
        return jax.vmap(lambda qt: kinematics.forward_kinematics(
            qt, scenario.robot_base, scenario.robot_yaw)[0])(q)

    ax = axes[1]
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

    ax = axes[2]
    mean, std = np.asarray(means[0]), np.sqrt(np.diagonal(np.asarray(covs[0]), axis1=1,
                                                          axis2=2))
    z = np.asarray(params.phase)
    for j in range(mean.shape[1]):
        ax.plot(z, mean[:, j], color=colours(j), label=f"joint {j + 1}")
        ax.fill_between(z, mean[:, j] - 2 * std[:, j], mean[:, j] + 2 * std[:, j],
                        color=colours(j), alpha=0.2)
    ax.set(title="Conditioned joint trajectory, mean ± 2σ", xlabel="phase", ylabel="rad")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
