"""Figures. matplotlib is used here and nowhere else."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim.world.road import Road

# tab10 without its grey, which is the colour of the route itself
CURVE_COLOURS = [
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#bcbd22",
    "#17becf",
    "#000000",
]


def map_figure(road: Road, out: str | Path, title: str | None = None) -> Path:
    """The route with the evaluation curves marked and numbered, curvature along ``s`` below."""
    out_path = Path(out)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig, (ax_map, ax_k) = plt.subplots(
        2, 1, figsize=(10, 11), gridspec_kw={"height_ratios": [3, 1.2]}
    )
    x0, y0 = float(road.x[0]), float(road.y[0])
    km = 1e-3
    ax_map.plot((road.x - x0) * km, (road.y - y0) * km, color="0.55", lw=2.0, label="route")
    for i, c in enumerate(road.curves):
        sel = (road.s >= c.s_start) & (road.s <= c.s_end)
        col = CURVE_COLOURS[i % len(CURVE_COLOURS)]
        ax_map.plot((road.x[sel] - x0) * km, (road.y[sel] - y0) * km, color=col, lw=4.0)
        mid = int(np.flatnonzero(sel)[sel.sum() // 2])
        nx, ny = road.centre.nx[mid], road.centre.ny[mid]
        ax_map.annotate(
            str(c.number),
            ((road.x[mid] - x0) * km, (road.y[mid] - y0) * km),
            xytext=(22 * nx, 22 * ny),
            textcoords="offset points",
            ha="center",
            va="center",
            fontsize=11,
            fontweight="bold",
            color=col,
            arrowprops={"arrowstyle": "-", "color": col, "lw": 0.8},
        )
        ax_k.axvspan(c.s_start * km, c.s_end * km, color=col, alpha=0.18, lw=0)
        ax_k.text(
            (c.s_start + c.s_end) / 2 * km,
            0.0046,
            str(c.number),
            ha="center",
            color=col,
            fontweight="bold",
        )
    ax_map.plot(0.0, 0.0, "o", color="k")
    ax_map.annotate("start", (0.0, 0.0), xytext=(6, -12), textcoords="offset points")
    ax_map.plot((road.x[-1] - x0) * km, (road.y[-1] - y0) * km, "s", color="k")
    ax_map.annotate(
        "end",
        ((road.x[-1] - x0) * km, (road.y[-1] - y0) * km),
        xytext=(6, 6),
        textcoords="offset points",
    )
    ax_map.set_aspect("equal")
    ax_map.set_xlabel("east of start [km]")
    ax_map.set_ylabel("north of start [km]")
    ax_map.grid(alpha=0.3)
    k_max = float(np.max(np.abs(road.curvature)))
    s_max = float(road.s[int(np.argmax(np.abs(road.curvature)))])
    ax_map.set_title(
        title
        or f"{Path(road.source).name} ({road.direction}): {road.length / 1000:.2f} km, "
        f"evaluation curves numbered"
    )
    ax_k.plot(road.s * km, road.curvature, color="k", lw=1.0)
    ax_k.axhline(0.0, color="0.5", lw=0.6)
    ax_k.plot(s_max * km, road.curvature_at(s_max), "v", color="C3")
    ax_k.annotate(
        f"max |κ| = {k_max:.5f} 1/m" + (f" (R = {1 / k_max:.0f} m)" if k_max > 1e-9 else ""),
        (s_max * km, float(road.curvature_at(s_max))),
        xytext=(8, -4),
        textcoords="offset points",
        color="C3",
        fontsize=9,
    )
    ax_k.set_xlim(0.0, road.length * km)
    ax_k.set_ylim(-0.005, 0.005)
    ax_k.set_xlabel("station s along the lane [km]")
    ax_k.set_ylabel("curvature κ [1/m]\n(+ left)")
    ax_k.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path


def _load_run(run_dir: Path) -> tuple[Any, Road, dict[str, Any]]:
    from sim.run.folder import read_run, run_road

    folder = read_run(run_dir)
    return folder.frame, run_road(folder), folder.scenario


def _drawn_curve(run_dir: Path, road: Road, frame: Any, number: int) -> Any:
    """The evaluation curve ``number`` of the run's road, which the run must have driven."""
    from sim.config.errors import RoadError, UserError

    try:
        c = road.curve(number)
    except RoadError as exc:  # the road names its net; say which run asked
        raise UserError(f"{run_dir}: {exc}") from None
    s = frame["s"].to_numpy()
    if not np.any((s >= c.s_start - 150.0) & (s <= c.s_end + 150.0)):
        raise UserError(
            f"{run_dir}: the run drove stations {s.min():.0f}-{s.max():.0f} m, not curve "
            f"{number} ({c.s_start:.0f}-{c.s_end:.0f} m)"
        )
    return c


def run_figures(run_dir: Path, curve: int | None = None, out: Path | None = None) -> list[Path]:
    """Offset (Fig. 8 style) and curvature (Fig. 9 style) figures of a run folder.

    One figure for the whole run and, with ``curve``, one zoomed on that evaluation curve.
    """
    frame, road, scenario = _load_run(run_dir)
    out_dir = out or run_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [_offset_curvature_figure(frame, road, scenario, None, out_dir / "run.png")]
    if curve is not None:
        c = _drawn_curve(run_dir, road, frame, curve)
        paths.append(
            _offset_curvature_figure(
                frame, road, scenario, (c.s_start, c.s_end, c.number), out_dir / f"curve{curve}.png"
            )
        )
    return paths


def _offset_curvature_figure(
    frame: Any,
    road: Road,
    scenario: dict[str, Any],
    window: tuple[float, float, int] | None,
    path: Path,
) -> Path:
    s = frame["s"].to_numpy()
    sel = np.ones(s.size, dtype=bool)
    if window is not None:
        margin = 150.0
        sel = (s >= window[0] - margin) & (s <= window[1] + margin)
    s = s[sel]
    scale, unit = (1.0, "m") if window is not None else (1e-3, "km")
    half = 0.5 * road.lane_width
    body = half - 0.5 * float(scenario["vehicle"]["width"])
    kappa_road = road.curvature_at(s)
    v = np.maximum(frame["v"].to_numpy()[sel], 0.1)
    kappa_driven = frame["yaw_rate"].to_numpy()[sel] / v
    fig, axes = plt.subplots(
        3, 1, figsize=(11, 9), sharex=True, gridspec_kw={"height_ratios": [2, 2, 1]}
    )
    ax = axes[0]
    ax.plot(s * scale, frame["path_d"].to_numpy()[sel], color="C0", lw=1.2, label="planned (traj)")
    ax.plot(s * scale, frame["d"].to_numpy()[sel], color="C1", lw=1.0, label="driven")
    for sign in (1.0, -1.0):
        ax.axhline(sign * half, color="k", lw=1.4)
        ax.axhline(sign * body, color="k", lw=0.8, ls="--")
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.text(s[0] * scale, half + 0.05, "centre line (cor)", fontsize=8, va="bottom")
    ax.text(s[0] * scale, -half - 0.05, "road edge (cor)", fontsize=8, va="top")
    ax.set_ylim(-half - 0.4, half + 0.4)
    ax.set_ylabel("offset from mid-lane [m]\n(+ left)")
    ax.legend(loc="upper right", fontsize=8, ncols=3)
    ax.set_title(
        f"{scenario['name']}"
        + (f": curve {window[2]}" if window else "")
        + "  (dashed: where the body's edge reaches the border)"
    )
    ax = axes[1]
    ax.plot(s * scale, kappa_road, color="k", lw=1.4, label="road (cor)")
    if "path_curvature" in frame:
        ax.plot(
            s * scale,
            frame["path_curvature"].to_numpy()[sel],
            color="C0",
            lw=1.0,
            label="planned (traj), at the car",
        )
    ax.plot(s * scale, kappa_driven, color="C1", lw=1.0, label="driven")
    ax.set_ylabel("curvature [1/m]")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[2]
    ax.plot(s * scale, kappa_driven - kappa_road, color="C3", lw=1.0)
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_ylabel("driven - road\n[1/m]")
    ax.set_xlabel(f"station s [{unit}]")
    for a in axes:
        a.grid(alpha=0.3)
        if window is None:
            for c in road.curves:
                a.axvspan(c.s_start * scale, c.s_end * scale, color="0.85", lw=0, zorder=0)
        else:
            a.axvspan(window[0] * scale, window[1] * scale, color="0.9", lw=0, zorder=0)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
