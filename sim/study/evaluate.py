"""The paper's evaluation, end to end, on a population of drivers.

For each driver: calibrate LDM (curve samples only, as the authors, with an intercept that
the LDM then drops, see :func:`planner.calibration.fit_ldm`) and ELDM on the
*backward* drive (training), run the LDM, the ELDM and the mid-lane baseline in closed
loop on the *forward* direction of the map (pure pursuit, kinematic bicycle, a clean
camera), and score them on the ten evaluation curves only against the driver's forward
drive (the reference):

- Table 1 (safety): border violations and minimum border distance, with the body's
  corners (ours) and the authors' lateral-only check on the planned path;
- Table 2 (human-likeness): average and maximum distance planned-to-human and
  driven-to-human (at the same station: the lateral distance between the paths), and
  side correctness (both on the same side of the mid-lane, with a 0.05 m dead zone where
  both inside it also counts as correct).

The paper's own Table 1 and 2, measured on real drivers, are reproduced beside ours.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controllers.pure_pursuit import PurePursuit
from planner.calibration import CalibrationError, fit_eldm, fit_ldm
from planner.clothoid import G1Fitter, sample_chain
from planner.ldm import (
    DEFAULT_NODES,
    ExtendedOffsets,
    LDMParams,
    LDMPlanner,
    LinearOffsets,
    lane_geometry,
)
from planner.midlane import MidlanePlanner
from planner.types import Planner, VehicleState, poly_eval
from sim.config import drive_file as drive_io
from sim.run.loop import LoopConfig, run
from sim.run.metrics import corridor
from sim.study.calibrate import planning_samples
from sim.study.drivers import read_population
from sim.world.road import Road
from sim.world.sensor import LaneSensor, SensorParams
from sim.world.vehicle import KINEMATIC, VehicleParams

FloatArray = NDArray[np.float64]
MODELS = ("ldm", "eldm", "midlane")
DEAD_ZONE = 0.05  # [m] side correctness
S_CURVE = (2, 3)

# The paper's Table 1 and 2 (real drivers, lane width 3.70 m): border violation [%],
# minimum border distance [m], average distance [m], side correctness [%].
PAPER = {
    1: (0.0, 0.458, 0.0204, 66.56),
    2: (0.0, 0.422, 0.0702, 59.96),
    3: (0.0, 0.627, 0.0529, 52.57),
    4: (0.0, 0.313, 0.0458, 52.79),
    5: (0.0, 0.156, 0.0391, 55.45),
    6: (0.0, 0.578, 0.0185, 64.79),
    7: (0.0, 0.143, 0.0519, 56.42),
    8: (0.0, 0.448, 0.0842, 52.44),
    9: (0.0, 0.473, 0.0379, 59.17),
    10: (0.0, 0.38, 0.0482, 45.1),
    11: (0.0, 0.439, 0.023, 68.32),
    12: (0.0, 0.025, 0.071, 60.78),
    13: (0.19, 0.0, 0.0577, 53.28),
    14: (0.0, 0.439, 0.0343, 55.4),
    15: (0.0, 0.438, 0.029, 53.0),
}


def side_correctness(a: FloatArray, b: FloatArray, dead_zone: float = DEAD_ZONE) -> float:
    """Share of samples where ``a`` and ``b`` are on the same side (dead zone counts as 0)."""
    side_a = np.where(np.abs(a) < dead_zone, 0, np.sign(a))
    side_b = np.where(np.abs(b) < dead_zone, 0, np.sign(b))
    return float(np.mean(side_a == side_b))


def _curve_mask(road: Road, s: FloatArray) -> NDArray[np.bool_]:
    sel = np.zeros(s.size, dtype=bool)
    for c in road.curves:
        sel |= (s >= c.s_start) & (s <= c.s_end)
    return sel


def _planner(model: str, ldm: Any, eldm: Any) -> Planner:
    if model == "midlane":
        return MidlanePlanner()
    params = LDMParams()
    if model == "ldm":
        return LDMPlanner(params, LinearOffsets(ldm.P), 150.0)
    return LDMPlanner(params, ExtendedOffsets(eldm.P_left, eldm.P_right, eldm.straight), 150.0)


def evaluate_driver(net: str, folder: str, record: dict[str, Any]) -> dict[str, Any]:
    """Calibrate, validate and score one driver (module docstring)."""
    roads = {d: Road.from_net(net, d) for d in ("forward", "backward")}
    train = drive_io.load_checked(Path(folder) / record["backward"])
    ref = drive_io.load_checked(Path(folder) / record["forward"])
    samples = planning_samples(roads["backward"], train, DEFAULT_NODES)
    ldm = fit_ldm(samples.U, samples.D, curves_only=True, intercept=True)
    try:
        eldm = fit_eldm(samples.U, samples.D)
    except CalibrationError:
        eldm = None
    road = roads["forward"]
    s_h, d_h = road.to_frenet(ref.x, ref.y)
    order = np.argsort(s_h)
    s_h, d_h = s_h[order], d_h[order]
    k_h = (ref.columns["yaw_rate"] / ref.columns["speed"])[order]
    out: dict[str, Any] = {
        "driver": record["name"],
        "P": ldm.P.tolist(),
        "r2": np.nan_to_num(ldm.quality.r2).tolist(),
        "condition": ldm.quality.condition,
        "fig10": {"kappa_on": samples.U[0].tolist(), "delta_near": samples.D[0].tolist()},
        "models": {},
    }
    c_lo = min(road.curve(n).s_start for n in S_CURVE) - 150.0
    c_hi = max(road.curve(n).s_end for n in S_CURVE) + 150.0
    for model in MODELS:
        if model == "eldm" and eldm is None:
            continue
        planner = _planner(model, ldm, eldm)
        sensor = LaneSensor(road, SensorParams(), np.random.default_rng(0))
        result = run(road, planner, PurePursuit(), KINEMATIC, VehicleParams(), sensor, LoopConfig())
        cor = corridor(result, road)
        d_ref = np.interp(result.s, s_h, d_h)
        sel = _curve_mask(road, result.s)
        planned = np.abs(result.path_d - d_ref)[sel]
        driven = np.abs(result.d - d_ref)[sel]
        body = cor.border_distance[sel]
        lat = cor.lateral_only_margin[sel]
        rec: dict[str, Any] = {
            "avg_distance_m": float(planned.mean()),
            "max_distance_m": float(planned.max()),
            "avg_driven_distance_m": float(driven.mean()),
            "max_driven_distance_m": float(driven.max()),
            "side_correctness": side_correctness(result.path_d[sel], d_ref[sel]),
            "border_violation_ratio": float(np.mean(body < 0.0)),
            "min_border_distance_m": float(body.min()),
            "lateral_only_violation_ratio": float(np.mean(lat < 0.0)),
            "lateral_only_min_border_distance_m": float(lat.min()),
            "replans": int(getattr(planner, "replans", 0)),
            "planner_fallbacks": int(getattr(planner, "fallbacks", 0)),
        }
        win = (result.s >= c_lo) & (result.s <= c_hi)
        rec["scurve"] = {
            "s": result.s[win].tolist(),
            "planned": result.path_d[win].tolist(),
            "driven": result.d[win].tolist(),
            "reference": d_ref[win].tolist(),
            "kappa_driven": (result.yaw_rate / np.maximum(result.v, 0.1))[win].tolist(),
            "kappa_reference": np.interp(result.s[win], s_h, k_h).tolist(),
            "kappa_road": road.curvature_at(result.s[win]).tolist(),
        }
        out["models"][model] = rec
    return out


def node_tradeoff(net: str, max_nodes: int = 10, stations: int = 120) -> dict[str, list[float]]:
    """The paper's Fig. 5: mid-lane fit error and planning time for 1..10 node points.

    Nodes equidistant within the 150 m preview take zero offset (on the mid-lane); the
    error is the mean distance between the fitted clothoid chain and the mid-lane
    polynomial, the time one planning step (geometry, fits, sampling), both averaged over
    ``stations`` positions along the first half of the route.
    """
    road = Road.from_net(net)
    cam = LaneSensor(road, SensorParams(), np.random.default_rng(0))
    fitter = G1Fitter()
    positions = np.linspace(100.0, road.length / 2, stations)
    lanes = []
    for s0 in positions:
        x, y = road.to_xy(s0, 0.0)
        st = VehicleState(float(x), float(y), float(road.heading_at(s0)), 25.0, 0.0)
        cam.reset(float(s0))
        lanes.append(cam.fit(st, 0))
    err, tim = [], []
    for n in range(1, max_nodes + 1):
        dist = np.linspace(150.0 / n, 150.0, n) - 1e-6
        e, t_all = [], []
        for lane in lanes:
            t0 = time.perf_counter()
            geo = lane_geometry(lane, 0.0, 0.0, dist)
            segs = []
            x0, y0, th0 = 0.0, float(lane.mid[0]), math.atan(float(lane.mid[1]))
            for xi, yi, hi in zip(
                geo.x.tolist(), geo.y.tolist(), geo.heading.tolist(), strict=True
            ):
                seg = fitter.fit(x0, y0, th0, xi, yi, hi)
                segs.append(seg)
                x0, y0, th0 = xi, yi, hi
            smp = sample_chain(segs, 1.0)  # type: ignore[arg-type]
            t_all.append(time.perf_counter() - t0)
            e.append(float(np.mean(np.abs(smp.y - poly_eval(lane.mid, smp.x)))))
        err.append(float(np.mean(e)))
        tim.append(float(np.median(t_all)))
    return {"nodes": list(range(1, max_nodes + 1)), "error_m": err, "time_s": tim}


# -- outputs ----------------------------------------------------------------------------


def _write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def _tables(results: list[dict[str, Any]], out: Path) -> dict[str, Any]:
    models = [m for m in MODELS if all(m in r["models"] for r in results)]
    h1 = ["driver"]
    h2 = ["driver"]
    for m in models:
        h1 += [
            f"{m}_border_violation_pct",
            f"{m}_min_border_distance_m",
            f"{m}_lateral_only_violation_pct",
            f"{m}_lateral_only_min_border_distance_m",
        ]
        h2 += [
            f"{m}_avg_distance_m",
            f"{m}_max_distance_m",
            f"{m}_avg_driven_distance_m",
            f"{m}_max_driven_distance_m",
            f"{m}_side_correctness_pct",
        ]
    h1 += ["paper_border_violation_pct", "paper_min_border_distance_m"]
    h2 += ["paper_avg_distance_m", "paper_side_correctness_pct"]
    rows1, rows2 = [], []
    for i, r in enumerate(results, start=1):
        row1: list[Any] = [r["driver"]]
        row2: list[Any] = [r["driver"]]
        for m in models:
            x = r["models"][m]
            row1 += [
                100 * x["border_violation_ratio"],
                x["min_border_distance_m"],
                100 * x["lateral_only_violation_ratio"],
                x["lateral_only_min_border_distance_m"],
            ]
            row2 += [
                x["avg_distance_m"],
                x["max_distance_m"],
                x["avg_driven_distance_m"],
                x["max_driven_distance_m"],
                100 * x["side_correctness"],
            ]
        paper = PAPER.get(i)
        row1 += [paper[0], paper[1]] if paper else ["", ""]
        row2 += [paper[2], paper[3]] if paper else ["", ""]
        rows1.append(row1)
        rows2.append(row2)

    def mean_row(rows: list[list[Any]]) -> list[Any]:
        cols = list(zip(*rows, strict=True))[1:]
        return ["mean"] + [
            float(np.mean([v for v in c if v != ""])) if any(v != "" for v in c) else ""
            for c in cols
        ]

    rows1.append(mean_row(rows1))
    rows2.append(mean_row(rows2))
    _write_csv(out / "table1.csv", h1, rows1)
    _write_csv(out / "table2.csv", h2, rows2)
    return {"table1": (h1, rows1), "table2": (h2, rows2)}


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return base64.b64encode(buf.getvalue()).decode()


def _figures(
    results: list[dict[str, Any]], tradeoff: dict[str, list[float]], out: Path, case: int
) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs: dict[str, str] = {}
    r = results[case]
    ldm = r["models"]["ldm"]["scurve"]
    s = np.array(ldm["s"])
    fig, ax = plt.subplots(figsize=(10, 4.2))
    ax.plot(s, ldm["reference"], color="k", lw=1.6, label="ref (human)")
    ax.plot(s, ldm["planned"], color="C0", lw=1.2, label="traj (LDM, planned)")
    if "eldm" in r["models"]:
        eldm = r["models"]["eldm"]["scurve"]
        ax.plot(eldm["s"], eldm["planned"], color="C2", lw=1.0, label="traj (ELDM, planned)")
    for sign in (1.0, -1.0):
        ax.axhline(sign * 1.85, color="0.3", lw=1.2)
        ax.axhline(sign * (1.85 - 0.907), color="0.3", lw=0.8, ls="--")
    ax.axhline(0.0, color="0.7", lw=0.6)
    ax.set_ylim(-2.1, 2.1)
    ax.set_xlabel("station s [m]")
    ax.set_ylabel("offset from mid-lane [m] (+ left)")
    ax.set_title(
        f"Fig. 8: S-curve case study, {r['driver']} (synthetic): lateral offsets; "
        "cor = lane borders, dashed = body limit"
    )
    ax.legend(fontsize=8, ncols=3, loc="lower left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    figs["fig8_scurve_offsets.png"] = _png(fig)
    fig.savefig(out / "fig8_scurve_offsets.png", dpi=100)
    plt.close(fig)

    fig, (a1, a2) = plt.subplots(
        2, 1, figsize=(10, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]}
    )
    kr = np.array(ldm["kappa_road"])
    a1.plot(s, kr, color="0.6", lw=2.4, label="cor (road)")
    a1.plot(s, ldm["kappa_reference"], color="k", lw=1.0, label="ref (human)")
    a1.plot(s, ldm["kappa_driven"], color="C0", lw=1.0, label="traj (LDM, driven)")
    a1.set_ylabel("curvature [1/m]")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.plot(s, np.array(ldm["kappa_reference"]) - kr, color="k", lw=1.0, label="ref - cor")
    a2.plot(s, np.array(ldm["kappa_driven"]) - kr, color="C0", lw=1.0, label="traj - cor")
    a2.axhline(0.0, color="0.7", lw=0.6)
    a2.set_ylabel("difference [1/m]")
    a2.set_xlabel("station s [m]")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    a1.set_title(f"Fig. 9: S-curve case study, {r['driver']} (synthetic): curvature")
    fig.tight_layout()
    figs["fig9_scurve_curvature.png"] = _png(fig)
    fig.savefig(out / "fig9_scurve_curvature.png", dpi=100)
    plt.close(fig)

    n = len(results)
    cols = 5
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(3.0 * cols, 2.5 * rows), sharex=True, sharey=True, squeeze=False
    )
    for ax, rr in zip(axes.ravel(), results, strict=False):
        k = np.array(rr["fig10"]["kappa_on"]) * 1e3
        d = np.array(rr["fig10"]["delta_near"])
        ax.scatter(k, d, s=2, color="0.5")
        for side, colour in ((k > 0.05, "C3"), (k < -0.05, "C0")):
            if side.sum() > 5:
                a, b = np.polyfit(k[side], d[side], 1)
                xs = np.linspace(k[side].min(), k[side].max(), 2)
                ax.plot(xs, a * xs + b, color=colour, lw=1.5)
        ax.axhline(0.0, color="0.7", lw=0.5)
        ax.axvline(0.0, color="0.7", lw=0.5)
        ax.set_title(rr["driver"], fontsize=9)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.supxlabel("κ_on [1e-3 1/m] (+ left)")
    fig.supylabel("near-node offset Δy_n [m]")
    fig.suptitle(
        "Fig. 10: near-node offset vs. origin-near curvature, per planning cycle of "
        "the training drive; lines: regression over left (red) and right (blue) curves"
    )
    fig.tight_layout()
    figs["fig10_offset_curvature.png"] = _png(fig)
    fig.savefig(out / "fig10_offset_curvature.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.5, 4))
    e = np.array(tradeoff["error_m"])
    t = np.array(tradeoff["time_s"])
    ax.plot(tradeoff["nodes"], e / e.max(), "o-", label="mean error distance (normalised)")
    ax.plot(tradeoff["nodes"], t / t.max(), "s-", label="planning time (normalised)")
    ax.set_xlabel("number of node points")
    ax.set_ylabel("normalised by maximum")
    ax.set_title("Fig. 5: loss vs. calculation time")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    figs["fig5_nodes_tradeoff.png"] = _png(fig)
    fig.savefig(out / "fig5_nodes_tradeoff.png", dpi=100)
    plt.close(fig)
    return figs


def _html_table(header: list[str], rows: list[list[Any]]) -> str:
    def cell(v: Any) -> str:
        return f"{v:.4g}" if isinstance(v, float) else html.escape(str(v))

    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def evaluate_population(
    drivers_dir: str | Path, out_dir: str | Path, workers: int | None = None
) -> Path:
    """Run the whole evaluation; returns the path of ``report.html``."""
    net, records = read_population(drivers_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    folder = str(Path(drivers_dir).resolve())
    t0 = time.perf_counter()
    n_workers = workers or min(len(records), os.cpu_count() or 1)
    if n_workers > 1:
        with ProcessPoolExecutor(max_workers=n_workers) as pool:
            results = list(
                pool.map(
                    evaluate_driver, [str(net)] * len(records), [folder] * len(records), records
                )
            )
    else:
        results = [evaluate_driver(str(net), folder, r) for r in records]
    tradeoff = node_tradeoff(str(net))
    tables = _tables(results, out)
    summary = {
        r["driver"]: {
            m: {
                k: r["models"][m][k]
                for k in (
                    "avg_distance_m",
                    "max_distance_m",
                    "side_correctness",
                    "border_violation_ratio",
                    "min_border_distance_m",
                )
            }
            for m in r["models"]
        }
        for r in results
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "calibration.json").write_text(
        json.dumps(
            [
                {
                    "driver": r["driver"],
                    "P_m_per_inv_m": r["P"],
                    "r2": r["r2"],
                    "input_condition": r["condition"],
                }
                for r in results
            ],
            indent=2,
        )
        + "\n"
    )
    (out / "fig5_nodes_tradeoff.json").write_text(json.dumps(tradeoff, indent=2) + "\n")
    cut_rank = np.argsort([r["models"]["ldm"]["avg_distance_m"] for r in results])
    case = int(cut_rank[len(cut_rank) // 2])
    figs = _figures(results, tradeoff, out, case)
    elapsed = time.perf_counter() - t0
    report = out / "report.html"
    report.write_text(_report_html(results, tables, figs, elapsed))
    return report


def _report_html(
    results: list[dict[str, Any]], tables: dict[str, Any], figs: dict[str, str], elapsed: float
) -> str:
    mean1 = dict(zip(tables["table1"][0], tables["table1"][1][-1], strict=True))
    mean2 = dict(zip(tables["table2"][0], tables["table2"][1][-1], strict=True))
    lines = []
    for m in ("ldm", "eldm", "midlane"):
        if f"{m}_avg_distance_m" in mean2:
            lines.append(
                f"<li><b>{m.upper()}</b>: average distance planned-human "
                f"{mean2[f'{m}_avg_distance_m']:.3f} m, side correctness "
                f"{mean2[f'{m}_side_correctness_pct']:.1f} %, border violation "
                f"{mean1[f'{m}_border_violation_pct']:.3f} %, minimum border distance "
                f"{mean1[f'{m}_min_border_distance_m']:.3f} m (population means)</li>"
            )
    imgs = "".join(
        f'<figure><img src="data:image/png;base64,{b64}" alt="{html.escape(name)}">'
        f"<figcaption>{html.escape(name)}</figcaption></figure>"
        for name, b64 in figs.items()
    )
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>ldmsim: the paper's evaluation</title>
<style>body{{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}}
table{{border-collapse:collapse;font-size:12px;margin:1em 0}}td,th{{border:1px solid #ccc;
padding:2px 5px;text-align:right}}th{{background:#eee}}img{{max-width:100%}}
.warn{{background:#fff3cd;padding:.8em;border:1px solid #e0c36b}}</style></head><body>
<h1>Curve Trajectory Model: the paper's evaluation, reproduced in ldmsim</h1>
<p class="warn"><b>The drivers here are synthetic.</b> The paper's 15 drives are not
public; these {len(results)} drivers come from ldmsim's optimal-control human model
(sim/human.py) with seeded traits, on a reconstruction of Main Road 62 whose curves
between the ten evaluation curves are synthetic (maps/m62/README.md). The columns marked
<i>paper</i> are the paper's Tables 1 and 2, <b>measured on real drivers</b>, shown for
reference only: they are not the same drivers.</p>
<p>Per driver: LDM (curve samples only) and ELDM calibrated on the way back (training
drive), validated in closed loop (pure pursuit, kinematic bicycle) on the way out, scored
on the ten evaluation curves against the driver's own path. Run time {elapsed:.0f} s.</p>
<ul>{"".join(lines)}</ul>
<h2>Table 1: safety</h2>{_html_table(*tables["table1"])}
<h2>Table 2: human-likeness</h2>{_html_table(*tables["table2"])}
<h2>Figures</h2>{imgs}
</body></html>
"""
