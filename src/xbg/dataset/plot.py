"""``xbg inspect --plot``: joint, current and walking signals of one episode over time,
above a strip of its RGB and depth frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from xbg.dataset.reader import Dataset, Episode


def plot_episode(ds: Dataset, ep: Episode, out: Path, *, n_strip: int = 8) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = ds.spec
    t = ep.load("timestamp_s")
    t = t - t[0]
    fig = plt.figure(figsize=(14, 11), constrained_layout=True)
    grid = fig.add_gridspec(5, n_strip, height_ratios=[2, 2, 1.4, 1, 1])
    panels = [
        ("joint_pos_rad", "joint positions [rad]", spec.joint_names),
        ("motor_current", f"motor currents (low-passed) [{spec.current_unit}]", spec.current_joints),
        ("walk_goal", "walking goal [-1, 1]", spec.walk_names),
    ]
    for row, (name, title, labels) in enumerate(panels):
        ax = fig.add_subplot(grid[row, :])
        x = ep.load(name)
        for j in range(x.shape[1]):
            ax.plot(t, x[:, j], lw=0.8, label=labels[j])
        ax.set_title(title, fontsize=9, loc="left")
        ax.legend(fontsize=6, ncol=min(7, x.shape[1]), loc="upper right")
        ax.grid(alpha=0.3)
    ax.set_xlabel("time [s]")
    frames = np.linspace(0, ep.n_frames - 1, n_strip).round().astype(int)
    for i, k in enumerate(frames):
        ax_rgb = fig.add_subplot(grid[3, i])
        ax_rgb.imshow(np.asarray(ep["rgb"][int(k)]))
        ax_rgb.set_title(f"{t[k]:.1f} s", fontsize=7)
        ax_depth = fig.add_subplot(grid[4, i])
        ax_depth.imshow(np.asarray(ep["depth_mm"][int(k)]), cmap="viridis", vmin=0, vmax=4000)
        for a in (ax_rgb, ax_depth):
            a.axis("off")
    fig.suptitle(f"{ep.episode_id} — {ep.meta.get('behaviour', 'unknown')}", fontsize=10)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
