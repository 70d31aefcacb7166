"""The study's figures (the paper's Figs. 5, 8, 9, 10) and its HTML report."""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from sim.study.evaluate import PAPER, Evaluation


def write_report(ev: Evaluation, out_dir: str | Path) -> Path:
    """Draw the figures of an evaluation into ``out_dir`` and write ``report.html``."""
    out = Path(out_dir)
    figs = _figures(ev.results, ev.tradeoff, out, ev.case, ev.recorded)
    report = out / "report.html"
    if ev.recorded:
        report.write_text(_drive_report_html(ev.results[0], ev.tables, figs, ev.elapsed_s))
    else:
        report.write_text(_report_html(ev.results, ev.tables, figs, ev.elapsed_s))
    return report


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return base64.b64encode(buf.getvalue()).decode()


BODY_LIMIT = 0.907  # [m] the car's half width with mirrors: its edge at the border (dashed)


def _figures(
    results: list[dict[str, Any]],
    tradeoff: dict[str, list[float]],
    out: Path,
    case: int,
    recorded: bool = False,
) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs: dict[str, str] = {}
    r = results[case]
    ldm = r["models"]["ldm"]["scurve"]
    half = 0.5 * float(r.get("lane_width_m", 3.7))
    where = (
        f"the sharpest curve of the drive, {r['driver']} (recorded)"
        if recorded
        else f"S-curve case study, {r['driver']} (synthetic)"
    )
    s = np.array(ldm["s"])
    fig, ax = plt.subplots(figsize=(10, 4.2))
    ax.plot(s, ldm["reference"], color="k", lw=1.6, label="ref (human)")
    ax.plot(s, ldm["planned"], color="C0", lw=1.2, label="traj (LDM, planned)")
    if "eldm" in r["models"]:
        eldm = r["models"]["eldm"]["scurve"]
        ax.plot(eldm["s"], eldm["planned"], color="C2", lw=1.0, label="traj (ELDM, planned)")
    if recorded:
        mid = r["models"]["midlane"]["scurve"]
        ax.plot(
            mid["s"],
            mid["driven"],
            color="C1",
            lw=0.8,
            label="mid-lane baseline, driven",
        )
    for sign in (1.0, -1.0):
        ax.axhline(sign * half, color="0.3", lw=1.2)
        ax.axhline(sign * (half - BODY_LIMIT), color="0.3", lw=0.8, ls="--")
    ax.axhline(0.0, color="0.7", lw=0.6)
    ax.set_ylim(-half - 0.25, half + 0.25)
    ax.set_xlabel("station s [m]")
    ax.set_ylabel("offset from mid-lane [m] (+ left)")
    ax.set_title(
        f"Fig. 8: {where}: lateral offsets"
        + ("" if recorded else "; cor = lane borders, dashed = body limit")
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
    a1.set_title(f"Fig. 9: {where}: curvature")
    fig.tight_layout()
    figs["fig9_scurve_curvature.png"] = _png(fig)
    fig.savefig(out / "fig9_scurve_curvature.png", dpi=100)
    plt.close(fig)

    n = len(results)
    cols = min(5, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(3.0 * cols, 2.5 * rows) if n > 1 else (8.0, 4.5),
        sharex=True,
        sharey=True,
        squeeze=False,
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
        "Fig. 10: near-node offset vs. origin-near curvature, per planning cycle of\n"
        f"the {'recorded' if recorded else 'training'} drive; lines: regression over left "
        "(red) and right (blue) curves"
    )
    fig.tight_layout()
    figs["fig10_offset_curvature.png"] = _png(fig)
    fig.savefig(out / "fig10_offset_curvature.png", dpi=100)
    plt.close(fig)

    if not tradeoff["nodes"]:
        return figs
    fig, ax = plt.subplots(figsize=(6.5, 4))
    e = np.array(tradeoff["error_m"]) * 1e3
    t = np.array(tradeoff["time_s"]) * 1e6
    ax.plot(tradeoff["nodes"], e, "o-", color="C0", label="mean distance from the mid-lane")
    ax.set_xlabel("number of node points")
    ax.set_ylabel("mean distance from the mid-lane [mm]", color="C0")
    ax.set_yscale("log")
    ax2 = ax.twinx()
    ax2.plot(tradeoff["nodes"], t, "s-", color="C3", label="planning step (median of least of 5)")
    ax2.set_ylabel("planning step [µs]", color="C3")
    ax.set_title("Fig. 5: fit to the mid-lane vs. calculation time")
    ax.grid(alpha=0.3)
    fig.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, 0.88))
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


NAMES = {
    "ldm": "LDM, the paper's fit (in-sample, no intercept, curve samples; G1 path)",
    "ldm_heldout": "LDM trained on the way back (held out)",
    "ldm_smooth": "LDM smooth (the paper's fit; g2 path, lane bound)",
    "eldm": "ELDM (in-sample)",
    "midlane": "mid-lane baseline",
}
COLUMNS = (  # (label with unit, key in the driver's model record, scale)
    ("avg distance, station-aligned [m]", "avg_distance_m", 1.0),
    ("avg distance, index-aligned (the authors') [m]", "avg_distance_index_m", 1.0),
    ("side correctness [%]", "side_correctness", 100.0),
    ("border violation, body [%]", "border_violation_ratio", 100.0),
    ("min border distance, body [m]", "min_border_distance_m", 1.0),
    ("min border distance, body on the plan [m]", "planned_min_border_distance_m", 1.0),
    ("max a_y [m/s²]", "max_lateral_accel_mps2", 1.0),
)


def _paper_means() -> dict[str, float]:
    """The paper's Tables 1 and 2 averaged over its 15 real drivers, in the display units."""
    cols = np.array(list(PAPER.values()), dtype=float)  # violation %, border m, dist m, side %
    return {
        "border_violation_ratio": float(cols[:, 0].mean()),
        "min_border_distance_m": float(cols[:, 1].mean()),
        "avg_distance_m": float(cols[:, 2].mean()),
        "side_correctness": float(cols[:, 3].mean()),
    }


FAMILY_NOTES = {
    "optimal_control": "a preferred offset linear in the curvature ahead (cut per 1/m, left and "
    "right apart), a side bias and lane wandering, through a linear smoother: the ELDM's "
    "hypothesis class (left/right matrices and a constant), and the LDM's when the bias is "
    "zero and left equals right. It cannot tell whether people are linear; it can tell "
    "whether the LDM recovers a linear driver from the planner's own inputs.",
    "min_curvature": "no cutting preference at all: the path only straightens the road within "
    "its smoothing length, inside the lane. Still a linear smoother of curvature, so the "
    "LDM's linear structure is close to it; a test of whether 'cutting' is just smoothing.",
    "two_point": "Salvucci & Gray's near and far point with a perception delay and noise: no "
    "offset model at all, cutting from looking ahead and from a lagging rate controller. "
    "Neither LDM nor ELDM shares its hypothesis class: the fairest test here of the paper's "
    "claim that a linear curvature model fits how people drive.",
}


def _means(results: list[dict[str, Any]], model: str) -> dict[str, float] | None:
    recs = [r["models"][model] for r in results if model in r["models"]]
    if not recs:
        return None
    return {key: float(np.mean([x[key] for x in recs])) * scale for _, key, scale in COLUMNS}


def _compact(results: list[dict[str, Any]], paper: bool) -> str:
    head = "".join(f"<th>{html.escape(label)}</th>" for label, _, _ in COLUMNS)
    rows = []
    for model, name in NAMES.items():
        m = _means(results, model)
        if m is None:
            continue
        cells = "".join(f"<td>{m[key]:.4g}</td>" for _, key, _ in COLUMNS)
        rows.append(f"<tr><th>{html.escape(name)}</th>{cells}</tr>")
    if paper:
        means = _paper_means()
        cells = "".join(
            f"<td>{means[key]:.4g}</td>" if key in means else "<td>not reported</td>"
            for _, key, _ in COLUMNS
        )
        rows.append(f"<tr><th>the paper's LDM on its 15 real drivers</th>{cells}</tr>")
    return f"<table><thead><tr><th></th>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


CAPTIONS = {
    "fig8_scurve_offsets.png": "Fig. 8 (the paper's case study): lateral offset from the mid-lane "
    "through the S-curve, the human's (black) and the LDM's and ELDM's planned paths; solid "
    "lines the lane borders, dashed where the body's edge reaches them.",
    "fig9_scurve_curvature.png": "Fig. 9: curvature through the S-curve, road (grey), human "
    "(black) and the LDM-driven car (blue), and their differences from the road.",
    "fig10_offset_curvature.png": "Fig. 10: near-node offset against the origin-near "
    "curvature at every planning cycle of each driver's drive, with left- and right-curve "
    "regression lines: a side preference shows as an offset at zero curvature.",
    "fig5_nodes_tradeoff.png": "Fig. 5: with N equidistant nodes on the mid-lane, the mean "
    "distance of the fitted path from the camera's mid-lane (absolute, mm) and the median wall "
    "time of one planning step (µs) over 120 positions.",
}


def _count(n: int) -> str:
    return f"{n} driver" if n == 1 else f"{n} drivers"


def _calibration(results: list[dict[str, Any]]) -> str:
    """Per driver: the fitted P (m per 1e-3 1/m) with its standard errors, R² per node and
    the condition number of the curvature inputs."""
    header = ["driver", "family", "cond(U)", "R² near / mid / far"]
    header += [f"P{i + 1}{j + 1}" for i in range(3) for j in range(3)]
    rows = []
    for r in results:
        P = np.asarray(r["P"], dtype=float) * 1e-3
        se = np.asarray(r["P_std_error"], dtype=float) * 1e-3
        cells = [f"{p:.3f} ± {e:.3f}" for p, e in zip(P.ravel(), se.ravel(), strict=True)]
        r2 = " / ".join(f"{v:.2f}" for v in r["r2"])
        rows.append([r["driver"], r["family"], f"{r['condition']:.0f}", r2, *cells])
    return _html_table(header, rows)


def _report_html(
    results: list[dict[str, Any]], tables: dict[str, Any], figs: dict[str, str], elapsed: float
) -> str:
    families = sorted({r.get("family", "optimal_control") for r in results})
    source = str(results[0].get("curvature_source", "cubic"))
    per_family = "".join(
        f"<h3>{html.escape(f)} ({_count(sum(r.get('family') == f for r in results))})</h3>"
        f"<p>{html.escape(FAMILY_NOTES.get(f, ''))}</p>"
        + _compact([r for r in results if r.get("family", "optimal_control") == f], False)
        for f in families
    )
    imgs = "".join(
        f'<figure><img src="data:image/png;base64,{b64}" alt="{html.escape(name)}">'
        f"<figcaption>{html.escape(CAPTIONS.get(name, name))}</figcaption></figure>"
        for name, b64 in figs.items()
    )
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>ldmsim: the paper's evaluation</title>
<style>body{{font-family:sans-serif;max-width:1250px;margin:2em auto;padding:0 1em}}
table{{border-collapse:collapse;font-size:12px;margin:1em 0}}td,th{{border:1px solid #ccc;
padding:2px 5px;text-align:right}}th{{background:#eee}}tbody th{{text-align:left}}
img{{max-width:100%}}figcaption{{font-size:13px;color:#333;margin:.3em 0 1.5em}}
.wide{{overflow-x:auto}}
.warn{{background:#fff3cd;padding:.8em;border:1px solid #e0c36b}}</style></head><body>
<h1>Curve Trajectory Model: the paper's evaluation, reproduced in ldmsim</h1>
<p class="warn"><b>The drivers here are synthetic</b> ({len(results)} of them, families:
{html.escape(", ".join(families))}; sim/study/human.py, sim/study/two_point.py). The paper's
15 drives are not public, and the Main Road 62 here is a reconstruction whose curves between
the ten evaluation curves are synthetic (maps/m62/README.md). The last row of the first table
is the paper's own LDM on its real drivers, for reference only: not the same drivers.</p>
<h2>LDM, ELDM and mid-lane against the paper (population means)</h2>
<p>Each model drives the forward direction in closed loop (pure pursuit, kinematic bicycle,
a clean camera) and is scored on the ten evaluation curves against the driver's own drive.
<b>Station-aligned</b> average distance compares the planned and the human path at the same
station (the right comparison in closed loop); <b>index-aligned</b> compares them at the
same sample, as the authors' code did (their Table 2); the two differ by the longitudinal
drift of the two drives. Curvature inputs: {html.escape(source)}. Run time {elapsed:.0f} s.</p>
{_compact(results, True)}
<h2>Per family of synthetic drivers</h2>
<p>What each family can and cannot tell about the LDM:</p>{per_family}
<h2>Calibration: P and its uncertainty</h2>
<p>The paper's LDM fit per driver (in sample, curve samples, no intercept), in m per
1e-3 1/m as the paper prints it, ± one standard error (ordinary least squares, per node);
cond(U) is the condition number of the scaled curvature inputs: the larger, the less the
data can tell the columns of P apart (about 630 for the camera's cubic on the M62).</p>
<div class="wide">{_calibration(results)}</div>
<h2>Table 1: safety</h2><div class="wide">{_html_table(*tables["table1"])}</div>
<h2>Table 2: human-likeness</h2><div class="wide">{_html_table(*tables["table2"])}</div>
<h2>Table 3: comfort and the planned path's safety</h2>
<p>On the evaluation curves: the body placed on the planned path (the paper's definition
of border violation), the largest lateral acceleration and 0.5 s moving average of lateral
jerk, the share of time beyond UN Regulation 79's lane-keeping limits (3 m/s², 5 m/s³).</p>
<div class="wide">{_html_table(*tables["table3"])}</div>
<h2>Figures</h2>{imgs}
</body></html>
"""


def _drive_report_html(
    r: dict[str, Any], tables: dict[str, Any], figs: dict[str, str], elapsed: float
) -> str:
    """The report of one recorded drive (:func:`sim.study.evaluate.evaluate_recorded`)."""
    imgs = "".join(
        f'<figure><img src="data:image/png;base64,{b64}" alt="{html.escape(name)}">'
        f"<figcaption>{html.escape(DRIVE_CAPTIONS.get(name, name))}</figcaption></figure>"
        for name, b64 in figs.items()
    )
    offsets = {
        "camera": "the drive's lane camera (-(left + right) / 2; x, y only place the drive)",
        "position": "the drive's x, y against the road",
    }.get(str(r["offsets"]), str(r["offsets"]))
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>ldmsim: {html.escape(r["driver"])}</title>
<style>body{{font-family:sans-serif;max-width:1250px;margin:2em auto;padding:0 1em}}
table{{border-collapse:collapse;font-size:12px;margin:1em 0}}td,th{{border:1px solid #ccc;
padding:2px 5px;text-align:right}}th{{background:#eee}}tbody th{{text-align:left}}
img{{max-width:100%}}figcaption{{font-size:13px;color:#333;margin:.3em 0 1.5em}}
.wide{{overflow-x:auto}}</style></head><body>
<h1>LDM, ELDM and the baselines against a recorded driver: {html.escape(r["driver"])}</h1>
<p>The models are calibrated on this drive (in sample, the paper's Eq. 10: curve samples, no
intercept), then each drives its road in closed loop (pure pursuit, kinematic bicycle, a
clean camera) and is scored against the human who drove it on {html.escape(r["scored_on"])}.
The human's offsets from the mid-lane come from {html.escape(offsets)}; curvature inputs:
{html.escape(str(r["curvature_source"]))}; lane width {float(r["lane_width_m"]):.2f} m.
In-sample: the fit has seen this drive, so the distances are a lower bound of what a new
drive of the same person would give. Run time {elapsed:.1f} s.</p>
{_compact([r], False)}
<h2>Calibration: P and its uncertainty</h2>
<p>In m per 1e-3 1/m, ± one standard error; cond(U): the condition number of the scaled
curvature inputs.</p>
<div class="wide">{_calibration([r])}</div>
<h2>Table 1: safety</h2><div class="wide">{_html_table(*tables["table1"])}</div>
<h2>Table 2: human-likeness</h2><div class="wide">{_html_table(*tables["table2"])}</div>
<h2>Table 3: comfort and the planned path's safety</h2>
<div class="wide">{_html_table(*tables["table3"])}</div>
<h2>Figures</h2>{imgs}
</body></html>
"""


DRIVE_CAPTIONS = {
    "fig8_scurve_offsets.png": "Lateral offset from the mid-lane through the drive's sharpest "
    "curve: the human's (black), the LDM's and ELDM's planned paths and the mid-lane baseline "
    "as driven; solid lines the lane borders, dashed where the body's edge reaches them.",
    "fig9_scurve_curvature.png": "Curvature through the same curve: road (grey), human "
    "(black, yaw rate / speed) and the LDM-driven car (blue), and their differences.",
    "fig10_offset_curvature.png": "Near-node offset against the origin-near curvature at every "
    "planning cycle of the drive, with left- and right-curve regression lines.",
}
