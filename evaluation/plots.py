"""The report's PNG plots (matplotlib, Agg backend): waypoint goals coloured by success, the skill
loop's lateness histogram, tracking error over time and a filmstrip of rendered frames."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from insactor.errors import UserError


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise UserError("the report's plots need matplotlib: pip install 'insactor[render]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_waypoint_goals(episodes: list[dict], variants: list[str], half_m: float, radius_m: float, path: Path) -> None:
    """One panel per row: each goal (green: success, red: not), a line to where the pelvis ended (x: fell)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(variants), figsize=(4 * len(variants), 4.3), squeeze=False)
    for ax, name in zip(axes[0], variants):
        mine = [e for e in episodes if e["variant"] == name]
        for e in mine:
            (gx, gy), (fx, fy) = e["goal_xy"], e["final_xy"]
            colour = "tab:green" if e["success"] else "tab:red"
            ax.plot([gx, fx], [gy, fy], color="0.75", lw=0.6, zorder=1)
            ax.add_patch(plt.Circle((gx, gy), radius_m, color=colour, alpha=0.15, zorder=1))
            ax.scatter([gx], [gy], color=colour, s=14, zorder=3)
            ax.scatter([fx], [fy], color="0.35", marker="x" if e["fell"] else ".", s=12, zorder=2)
        ax.scatter([0], [0], color="black", marker="*", s=60, zorder=4)
        rate = np.mean([e["success"] for e in mine]) if mine else float("nan")
        ax.set_title(f"{name}\nsuccess {rate:.2f} ({len(mine)} episodes)", fontsize=9)
        ax.set_xlim(-half_m * 5 / 3, half_m * 5 / 3)
        ax.set_ylim(-half_m * 5 / 3, half_m * 5 / 3)
        ax.set_aspect("equal")
        ax.plot([-half_m, half_m, half_m, -half_m, -half_m], [-half_m, -half_m, half_m, half_m, -half_m], color="0.5", lw=0.8, ls="--")
        ax.set_xlabel("x m")
    axes[0][0].set_ylabel("y m")
    fig.suptitle(f"Waypoint goals (green: final pelvis < {radius_m:.2g} m, red: not); grey: where the pelvis ended (x: fell); "
                 "star: start", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_lateness(bins: dict, summary: dict, period_us: float, path: Path) -> None:
    """The paced skill loop's lateness histogram (log counts), with the half-period overrun line."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    edges = np.asarray(bins["upper_edges_us"], dtype=float)
    ax.bar(np.maximum(edges, 1.0), bins["counts"], width=np.maximum(edges, 1.0) * 0.25, color="tab:blue")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.axvline(0.5 * period_us, color="tab:red", ls="--", lw=1)
    ax.text(0.5 * period_us, max(bins["counts"]), " overrun (half a period)", color="tab:red", fontsize=8, va="top")
    ax.set_xlabel("skill tick start lateness us (bin upper edge)")
    ax.set_ylabel("ticks")
    ax.set_title(f"Skill loop lateness, paced 30 Hz: p50 {summary['p50']:.0f} us, p99 {summary['p99']:.0f} us, max {summary['max']:.0f} us",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


MIN_TRACKING_EPISODES = 3
"""The median is drawn only at ticks where at least this many episodes still track a plan."""


def plot_tracking_error(series: dict[str, tuple[np.ndarray, np.ndarray]], dt_s: float, path: Path) -> None:
    """Per row, the median over episodes (and the 25-75% band) of root error and MPJPE against the
    plan, per tick, and how many episodes still track a plan (not holding, not fallen into the safe state)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    for name, (root, mpjpe) in series.items():
        tracking = np.sum(np.isfinite(root), axis=0)
        t = np.arange(root.shape[1]) * dt_s
        colour = None
        for ax, values in zip(axes, (root, mpjpe * 1000.0)):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # ticks where no episode tracked a plan
                lo, mid, hi = np.nanpercentile(values, [25, 50, 75], axis=0)
            few = tracking < MIN_TRACKING_EPISODES
            lo[few], mid[few], hi[few] = np.nan, np.nan, np.nan
            line, = ax.plot(t, mid, label=name, lw=1.2, color=colour)
            colour = line.get_color()
            ax.fill_between(t, lo, hi, color=colour, alpha=0.15)
        axes[2].plot(t, tracking / root.shape[0], label=name, color=colour, lw=1.2)
    axes[0].set_ylabel("root x, y error m")
    axes[1].set_ylabel("MPJPE mm (root-relative)")
    axes[2].set_ylabel("share of episodes tracking a plan")
    for ax in axes:
        ax.set_xlabel("time s")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Tracking error against the active plan frame (median, 25-75% band, where >= {MIN_TRACKING_EPISODES} episodes "
                 "still track; none while holding for the first plan or after a fall)", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_filmstrip(strips: list[tuple[str, list[np.ndarray], list[float]]], path: Path) -> None:
    """One row per instruction: its rendered frames, each titled with its time."""
    plt = _pyplot()
    cols = max(len(frames) for _, frames, _ in strips)
    fig, axes = plt.subplots(len(strips), cols, figsize=(2.2 * cols, 1.9 * len(strips) + 0.3), squeeze=False)
    for r, (title, frames, times_s) in enumerate(strips):
        for c in range(cols):
            ax = axes[r][c]
            ax.axis("off")
            if c < len(frames):
                ax.imshow(frames[c])
                ax.set_title(f"{times_s[c]:.1f} s", fontsize=7)
        axes[r][0].text(0, -0.25, title, transform=axes[r][0].transAxes, fontsize=8, va="top")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
