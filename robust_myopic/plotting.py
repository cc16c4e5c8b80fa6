"""Figures drawn from run records (matplotlib, Agg backend)."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ._io import atomic_write_bytes
from .sim.record import RunRecord

__all__ = [
    "obstacle_outline",
    "plot_codegen",
    "plot_comparison",
    "plot_component",
    "plot_growth",
    "plot_landing",
    "plot_memory",
    "plot_panels",
    "plot_plane",
    "plot_validation",
    "save_figure",
]


def obstacle_outline(obstacle: dict[str, Any] | None, samples: int = 200) -> list[np.ndarray]:
    """Polylines outlining a 2-D obstacle description (for plotting)."""
    if obstacle is None:
        return []
    kind = obstacle.get("type")
    if kind == "union":
        return [line for m in obstacle["members"] for line in obstacle_outline(m, samples)]
    if kind in ("ball", "halfball"):
        c = np.asarray(obstacle["center"], dtype=float)
        r = float(obstacle["radius"])
        if c.size != 2:
            return []
        if kind == "ball":
            th = np.linspace(0, 2 * np.pi, samples)
            return [c + r * np.c_[np.cos(th), np.sin(th)]]
        n = np.asarray(obstacle["normal"], dtype=float)
        base = np.arctan2(n[1], n[0])
        th = np.linspace(base - np.pi / 2, base + np.pi / 2, samples)
        arc = c + r * np.c_[np.cos(th), np.sin(th)]
        return [np.vstack([arc, arc[:1]])]
    return []


def save_figure(fig: Any, path: str | Path, dpi: int = 120) -> Path:
    """Save a figure as PNG atomically and close it."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return atomic_write_bytes(path, buffer.getvalue())


def _draw_plane(ax: Any, records: Sequence[RunRecord], title: str) -> None:
    drawn = False
    for rec in records:
        if not drawn:
            for line in obstacle_outline(rec.obstacle):
                ax.plot(line[:, 0], line[:, 1], "k--", lw=1.2)
            ax.plot(*rec.target[:2], "k*", ms=10)
            drawn = True
        p = rec.positions
        ax.plot(p[:, 0], p[:, 1], "b-", lw=1.4)
        if np.any(rec.obs_errors):
            o = rec.observed_positions
            ax.plot(o[:, 0], o[:, 1], "r--", lw=0.9)
        if rec.collided and rec.first_collision_time is not None:
            k = int(np.searchsorted(rec.times, rec.first_collision_time))
            ax.plot(p[k, 0], p[k, 1], "rx", ms=7)
    ax.set_xlabel("$x_1$ (m)")
    ax.set_ylabel("$x_2$ (m)")
    ax.set_title(title)
    ax.set_aspect("equal", adjustable="box")
    ax.grid(alpha=0.3)


def plot_plane(records: Sequence[RunRecord], path: str | Path, title: str = "") -> Path:
    """Paper Fig. s1: paths in the x1–x2 plane with the dashed obstacle."""
    fig, ax = plt.subplots(figsize=(8, 4))
    _draw_plane(ax, records, title)
    return save_figure(fig, path)


def plot_component(records: Sequence[RunRecord], component: int, path: str | Path,
                   title: str = "", limit: float | None = None) -> Path:
    """State ``component`` of every run over time (truth solid, observations dashed) with the
    dashed line ``limit`` (a one-dimensional obstacle's boundary) and the target level."""
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for rec in records:
        line = ax.plot(rec.times, rec.states[:, component], lw=1.3,
                       label=f"{rec.controller} {rec.error_model} e={rec.error or 0:g}")[0]
        if np.any(rec.obs_errors):
            ax.plot(rec.obs_times, rec.observations[:, component], "--", lw=0.7,
                    color=line.get_color())
    if limit is not None:
        ax.axhline(limit, color="k", ls="--", lw=1.2)
    if records:
        ax.axhline(float(records[0].target[0]), color="k", ls=":", lw=0.9)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"state {component}")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    return save_figure(fig, path)


def plot_comparison(
    left: Sequence[RunRecord], right: Sequence[RunRecord], path: str | Path,
    titles: tuple[str, str] = ("nominal myopic control", "robust myopic control"),
) -> Path:
    """Paper Fig. s2: true paths solid blue, observed dashed red; left vs right."""
    fig, axes = plt.subplots(1, 2, figsize=(14, 4.2))
    _draw_plane(axes[0], left, titles[0])
    _draw_plane(axes[1], right, titles[1])
    xlim = (min(a.get_xlim()[0] for a in axes), max(a.get_xlim()[1] for a in axes))
    ylim = (min(a.get_ylim()[0] for a in axes), max(a.get_ylim()[1] for a in axes))
    for a in axes:
        a.set_xlim(*xlim)
        a.set_ylim(*ylim)
    return save_figure(fig, path)


def plot_panels(rows: Sequence[Sequence[tuple[str, Sequence[RunRecord]]]], path: str | Path
                ) -> Path:
    """A grid of x1–x2 planes, one row per scene and one ``(title, records)`` panel per column
    (as Fig. s2: true paths solid blue, observed dashed red, collisions marked); the panels of
    a row share their axes."""
    n_cols = max((len(r) for r in rows), default=1)
    fig, axes = plt.subplots(max(len(rows), 1), n_cols, figsize=(7 * n_cols, 4.2 * len(rows)),
                             squeeze=False)
    for line, panels in zip(axes, rows, strict=False):
        for ax, (title, records) in zip(line, panels, strict=False):
            _draw_plane(ax, records, title)
        xlim = (min(a.get_xlim()[0] for a in line), max(a.get_xlim()[1] for a in line))
        ylim = (min(a.get_ylim()[0] for a in line), max(a.get_ylim()[1] for a in line))
        for a in line:
            a.set_xlim(*xlim)
            a.set_ylim(*ylim)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_validation(results: Sequence[Any], formulations: Sequence[str], path: str | Path) -> Path:
    """Validation figure: gap distribution and certified-vs-exact per formulation."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for name in formulations:
        gaps = np.sort([g for r in results if (g := r.gap(name)) is not None])
        if gaps.size:
            axes[0].step(np.maximum(gaps, 1e-7), np.arange(1, gaps.size + 1) / gaps.size,
                         where="post", label=name)
        pts = np.array([(o.exact, o.certified) for r in results
                        if (o := r.outcomes[name]).status == "optimal" and np.isfinite(o.exact)])
        if pts.size:
            axes[1].plot(-pts[:, 0], -pts[:, 1], ".", ms=3, label=name)
    axes[0].set_xscale("log")
    axes[0].set_xlabel("relative optimality gap (clipped at 1e-7)")
    axes[0].set_ylabel("fraction of problems")
    axes[0].grid(alpha=0.3)
    axes[0].legend()
    lim = axes[1].get_xlim()
    axes[1].plot(lim, lim, "k--", lw=0.8)
    axes[1].set_xscale("log")
    axes[1].set_yscale("log")
    axes[1].set_xlabel("-(exact worst case at u)")
    axes[1].set_ylabel("-(certified value)  (above the diagonal = conservative)")
    axes[1].grid(alpha=0.3)
    axes[1].legend()
    return save_figure(fig, path)


def plot_landing(
    records: Sequence[RunRecord], vertices: np.ndarray, faces: np.ndarray, path: str | Path,
    title: str = "",
) -> Path:
    """3-D view: the body mesh near the landing site, the obstacle, true (solid) and observed
    (dashed) trajectories."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(8, 6.5))
    ax = fig.add_subplot(projection="3d")
    first = records[0]
    target = np.asarray(first.target, dtype=float)
    pts = [r.positions for r in records] + [target[None]]
    if first.obstacle is not None and first.obstacle.get("type") == "ball":
        c = np.asarray(first.obstacle["center"], dtype=float)
        pts.append(c[None] + float(first.obstacle["radius"]) * np.vstack([np.eye(3), -np.eye(3)]))
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0) - 10.0, allp.max(axis=0) + 10.0
    centers = vertices[faces].mean(axis=1)
    near = np.all((centers[:, :2] >= lo[:2] - 20) & (centers[:, :2] <= hi[:2] + 20), axis=1)
    near &= centers[:, 2] > lo[2] - 60
    mesh = Poly3DCollection(vertices[faces[near]], facecolor=(0.75, 0.72, 0.68), alpha=0.5,
                            edgecolor=(0.5, 0.5, 0.5), linewidth=0.15)
    ax.add_collection3d(mesh)
    if first.obstacle is not None and first.obstacle.get("type") == "ball":
        c = np.asarray(first.obstacle["center"], dtype=float)
        r = float(first.obstacle["radius"])
        uu, vv = np.mgrid[0:2 * np.pi:24j, 0:np.pi / 2:10j]
        ax.plot_wireframe(c[0] + r * np.cos(uu) * np.sin(vv), c[1] + r * np.sin(uu) * np.sin(vv),
                          c[2] + r * np.cos(vv), color="k", linewidth=0.5)
    for rec in records:
        p = rec.positions
        ax.plot(p[:, 0], p[:, 1], p[:, 2], "b-", lw=1.3)
        if np.any(rec.obs_errors):
            o = rec.observed_positions
            ax.plot(o[:, 0], o[:, 1], o[:, 2], "r--", lw=0.8)
        marker = "rx" if rec.collided else "g."
        ax.plot(*p[-1], marker, ms=8)
    ax.plot(*target, "k*", ms=12)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2] - 10.0, hi[2])
    ax.set_box_aspect((hi - lo) / np.max(hi - lo) + 0.05)
    ax.view_init(elev=28, azim=-110)
    return save_figure(fig, path)


_FAMILY_LABELS = {"inputs": "inputs m", "states": "state dimension n",
                  "uncertain": "uncertain scalars K", "obstacles": "obstacles"}


def plot_growth(scaling: dict[str, dict[str, Any]], path: str | Path) -> Path:
    """Log-log latency against problem size for each scaling family, with fitted exponents."""
    families = list(scaling)
    fig, axes = plt.subplots(1, len(families), figsize=(4.2 * len(families), 3.8), squeeze=False)
    for ax, family in zip(axes[0], families, strict=True):
        for name, data in scaling[family].items():
            x = np.asarray(data["sizes"], dtype=float)
            y = np.asarray(data["wall_median_s"], dtype=float)
            if x.size == 0:
                continue
            exp = data.get("exponent")
            label = f"{name} (slope {exp:.2f})" if exp is not None else name
            ax.loglog(x, y, "o-", label=label, ms=4)
        ax.set_xlabel(_FAMILY_LABELS.get(family, family))
        ax.set_ylabel("latency (s)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    return save_figure(fig, path)


def plot_codegen(section: dict[str, Any], path: str | Path) -> Path:
    """Per-cycle solve times of the generated C solver beside Clarabel's (bench ``codegen``)."""
    runs = list(section.get("per_cycle", {}))
    fig, axes = plt.subplots(1, max(1, len(runs)), figsize=(5.0 * max(1, len(runs)), 3.8),
                             squeeze=False)
    labels = {"floor_s": "Clarabel setup + solve (floor)", "cvxpy_s": "cvxpy Problem.solve",
              "direct_s": "package Clarabel re-solve", "wrapper_s": "generated, Python wrapper",
              "c_s": "generated C alone"}
    for ax, run in zip(axes[0], runs, strict=False):
        data = section["per_cycle"][run]
        for key, label in labels.items():
            ax.semilogy(np.arange(len(data[key])), np.asarray(data[key], dtype=float) * 1e3,
                        ".-", label=label, ms=3, lw=0.8)
        ratio = section[run].get("c_floor_ratio")
        ax.set_title(f"{run}: C / floor = {ratio:.2f} (median)" if ratio else run, fontsize=9)
        ax.set_xlabel("cycle")
        ax.set_ylabel("time per solve (ms)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_memory(records: Sequence[RunRecord], component: int, path: str | Path,
                title: str = "") -> Path:
    """The consistent set of state ``component`` over time, relative to the truth: the
    observation box (grey) and the set after the intersection (blue) of every cycle's latest
    sample; the truth is inside when the band contains 0. One panel per run with memory."""
    runs = [r for r in records if any(c.consistent_set for c in r.cycles)]
    fig, axes = plt.subplots(len(runs) or 1, 1, figsize=(9, 2.4 * max(len(runs), 1)),
                             squeeze=False)
    for ax, rec in zip(axes[:, 0], runs, strict=False):
        rows = [(c.t, c.consistent_set) for c in rec.cycles if c.consistent_set]
        t = np.array([r[0] for r in rows])
        truth = np.array([np.interp(tt, rec.times, rec.states[:, component]) for tt in t])
        observed = np.array([np.interp(tt, rec.obs_times, rec.observations[:, component])
                             for tt in t])
        before = np.array([s["width_before"][component] for _, s in rows]) / 2
        center = np.array([s["center"][component] for _, s in rows]) - truth
        after = np.array([s["width_after"][component] for _, s in rows]) / 2
        ax.fill_between(t, observed - truth - before, observed - truth + before, color="0.85",
                        step="mid", label="observation box")
        ax.fill_between(t, center - after, center + after, color="tab:blue", alpha=0.6,
                        step="mid", label="consistent set (memory)")
        ax.axhline(0.0, color="k", lw=0.8, label="truth")
        ax.set_ylabel(f"state {component} - truth")
        ax.set_title(f"{rec.scenario} {rec.error_model} e = {rec.error}", fontsize=9)
    axes[-1, 0].set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=7, loc="upper right")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)
