"""The study's figures (the paper's Figs. 5, 8, 9, 10) and its HTML report."""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from sim.study.evaluate import Evaluation


def write_report(ev: Evaluation, out_dir: str | Path) -> Path:
    """Draw the figures of an evaluation into ``out_dir`` and write ``report.html``."""
    out = Path(out_dir)
    figs = _figures(ev.results, ev.tradeoff, out, ev.case)
    report = out / "report.html"
    report.write_text(_report_html(ev.results, ev.tables, figs, ev.elapsed_s))
    return report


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


def _report_html(
    results: list[dict[str, Any]], tables: dict[str, Any], figs: dict[str, str], elapsed: float
) -> str:
    mean1 = dict(zip(tables["table1"][0], tables["table1"][1][-1], strict=True))
    mean2 = dict(zip(tables["table2"][0], tables["table2"][1][-1], strict=True))
    lines = []
    mean3 = dict(zip(tables["table3"][0], tables["table3"][1][-1], strict=True))
    names = {"ldm": "LDM (paper: G1)", "ldm_smooth": "LDM smooth (g2, lane)"}
    for m in ("ldm", "ldm_smooth", "eldm", "midlane"):
        if f"{m}_avg_distance_m" in mean2:
            lines.append(
                f"<li><b>{names.get(m, m.upper())}</b>: average distance planned-human "
                f"{mean2[f'{m}_avg_distance_m']:.3f} m, side correctness "
                f"{mean2[f'{m}_side_correctness_pct']:.1f} %, border violation "
                f"{mean1[f'{m}_border_violation_pct']:.3f} %, minimum border distance "
                f"{mean1[f'{m}_min_border_distance_m']:.3f} m (planned: "
                f"{mean3[f'{m}_planned_min_border_distance_m']:.3f} m); max a_y "
                f"{mean3[f'{m}_max_lateral_accel_mps2']:.2f} m/s², 0.5 s jerk "
                f"{mean3[f'{m}_max_lateral_jerk_0p5s_mps3']:.2f} m/s³, beyond UN R79 "
                f"{mean3[f'{m}_comfort_violation_pct']:.2f} % of the time "
                "(population means)</li>"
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
(sim/study/human.py) with seeded traits, on a reconstruction of Main Road 62 whose curves
between the ten evaluation curves are synthetic (maps/m62/README.md). The columns marked
<i>paper</i> are the paper's Tables 1 and 2, <b>measured on real drivers</b>, shown for
reference only: they are not the same drivers.</p>
<p>Per driver: LDM (curve samples only) and ELDM calibrated on the way back (training
drive), validated in closed loop (pure pursuit, kinematic bicycle) on the way out, scored
on the ten evaluation curves against the driver's own path. Run time {elapsed:.0f} s.</p>
<ul>{"".join(lines)}</ul>
<h2>Table 1: safety</h2>{_html_table(*tables["table1"])}
<h2>Table 2: human-likeness</h2>{_html_table(*tables["table2"])}
<h2>Table 3: comfort and the planned path's safety</h2>
<p>On the evaluation curves: the body placed on the planned path (the paper's definition
of border violation), the largest lateral acceleration and 0.5 s moving average of lateral
jerk, the share of time beyond UN Regulation 79's lane-keeping limits (3 m/s², 5 m/s³).</p>
{_html_table(*tables["table3"])}
<h2>Figures</h2>{imgs}
</body></html>
"""
