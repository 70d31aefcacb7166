"""The study's figures (the paper's Figs. 5, 8, 9, 10) and its HTML report."""

from __future__ import annotations

import base64
import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from sim.report.pages import render
from sim.study.evaluate import Evaluation
from sim.study.scores import COMPACT, means, paper_means


def write_report(ev: Evaluation, out_dir: str | Path) -> Path:
    """Draw the figures of an evaluation into ``out_dir`` and write ``report.html``."""
    out = Path(out_dir)
    figs = _figures(ev.results, ev.tradeoff, out, ev.case, ev.recorded)
    report = out / "report.html"
    if ev.recorded:
        report.write_text(_drive_page(ev.results[0], ev.tables, figs, ev.elapsed_s))
    else:
        report.write_text(_study_page(ev.results, ev.tables, figs, ev.elapsed_s))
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
    """Draws the study's figures into ``out``; returns them by file name (base64 PNGs)."""
    import matplotlib

    matplotlib.use("Agg")
    figs: dict[str, str] = {}
    r = results[case]
    ldm = r["cases"]["ldm"]
    half = 0.5 * float(r.get("lane_width_m", 3.7))
    where = (
        f"the sharpest curve of the drive, {r['driver']} (recorded)"
        if recorded
        else f"S-curve case study, {r['driver']} (synthetic)"
    )
    _keep(figs, out, "fig8_scurve_offsets.png", _fig8_offsets(r, ldm, half, where, recorded))
    _keep(figs, out, "fig9_scurve_curvature.png", _fig9_curvature(ldm, where))
    _keep(figs, out, "fig10_offset_curvature.png", _fig10_offset_curvature(results, recorded))
    if not tradeoff["nodes"]:
        return figs
    _keep(figs, out, "fig5_nodes_tradeoff.png", _fig5_tradeoff(tradeoff))
    return figs


def _keep(figs: dict[str, str], out: Path, name: str, fig: Any) -> None:
    """Lays out ``fig``, keeps it in ``figs`` (PNG), saves it as ``out / name`` and closes it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    figs[name] = _png(fig)
    fig.savefig(out / name, dpi=100)
    plt.close(fig)


def _fig8_offsets(
    r: dict[str, Any], ldm: dict[str, Any], half: float, where: str, recorded: bool
) -> Any:
    """Fig. 8: the human's and the models' lateral offsets through the case study."""
    import matplotlib.pyplot as plt

    s = np.array(ldm["s"])
    fig, ax = plt.subplots(figsize=(10, 4.2))
    ax.plot(s, ldm["reference"], color="k", lw=1.6, label="ref (human)")
    ax.plot(s, ldm["planned"], color="C0", lw=1.2, label="traj (LDM, planned)")
    if "eldm" in r["cases"]:
        eldm = r["cases"]["eldm"]
        ax.plot(eldm["s"], eldm["planned"], color="C2", lw=1.0, label="traj (ELDM, planned)")
    if recorded:
        mid = r["cases"]["midlane"]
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
    return fig


def _fig9_curvature(ldm: dict[str, Any], where: str) -> Any:
    """Fig. 9: the road's, the human's and the LDM-driven car's curvature and differences."""
    import matplotlib.pyplot as plt

    s = np.array(ldm["s"])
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
    return fig


def _fig10_offset_curvature(results: list[dict[str, Any]], recorded: bool) -> Any:
    """Fig. 10: near-node offset against origin-near curvature, a panel per driver."""
    import matplotlib.pyplot as plt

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
    return fig


def _fig5_tradeoff(tradeoff: dict[str, list[float]]) -> Any:
    """Fig. 5: fit to the mid-lane and planning time against the number of nodes."""
    import matplotlib.pyplot as plt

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
    return fig


NAMES = {
    "ldm": "LDM, the paper's fit (in-sample, no intercept, curve samples; G1 path)",
    "ldm_heldout": "LDM trained on the way back (held out)",
    "ldm_smooth": "LDM smooth (the paper's fit; g2 path, lane bound)",
    "eldm": "ELDM (in-sample)",
    "midlane": "mid-lane baseline",
    "plugin": "your planner (--planner)",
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


def _compact(results: list[dict[str, Any]], paper: bool) -> tuple[list[str], list[Any]]:
    """The first table: population means of :data:`sim.study.scores.COMPACT` per model
    (and the paper's own, ``paper``)."""
    header = [c.label for c in COMPACT]
    rows: list[Any] = []
    for model, name in NAMES.items():
        m = means(results, model, COMPACT)
        if m is not None:
            rows.append((name, [m[c.key] for c in COMPACT]))
    if paper:
        theirs = paper_means()
        cells = [theirs.get(c.key, "not reported") for c in COMPACT]
        rows.append(("the paper's LDM on its 15 real drivers", cells))
    return header, rows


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


def _calibration(results: list[dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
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
    return header, rows


MODEL_LABELS = {
    "ldm_heldout": "LDM, held out", "ldm_smooth": "smooth LDM", "ldm": "LDM", "eldm": "ELDM",
    "midlane": "mid-lane", "plugin": "your planner", "paper": "the paper (its drivers)",
}  # fmt: skip
STUDY_LABELS = {  # the study's own columns (sim/study/scores.py), not a run's metrics
    "avg_distance_m": "avg distance to the human [m]",
    "max_distance_m": "max distance to the human [m]",
    "avg_driven_distance_m": "avg distance, driven [m]",
    "max_driven_distance_m": "max distance, driven [m]",
    "side_correctness_pct": "side correctness [%]",
}


def column_label(metric: str) -> str:
    """A paper table's column heading: the catalog's label and unit (``*_pct`` is its
    ``*_ratio`` in %), else the study's own label, else the key."""
    from sim.config.catalog import BY_KEY

    if metric.endswith("_pct") and f"{metric[:-4]}_ratio" in BY_KEY:
        return f"{BY_KEY[metric[:-4] + '_ratio'].label} [%]"
    if metric in BY_KEY:
        return BY_KEY[metric].stored_heading
    return STUDY_LABELS.get(metric, metric)


def grouped(header: list[str], rows: list[list[Any]]) -> dict[str, Any]:
    """A paper table (columns ``<model>_<metric>``) as a two-row header: the models, each
    over its metrics' labels (the CSV keeps its keys)."""
    groups: list[list[Any]] = []
    labels: list[str] = []
    for key in header[1:]:
        model = next((m for m in MODEL_LABELS if key.startswith(m + "_")), "")
        metric = key[len(model) + 1 :] if model else key
        if not groups or groups[-1][0] != MODEL_LABELS.get(model, model):
            groups.append([MODEL_LABELS.get(model, model), 0])
        groups[-1][1] += 1
        labels.append(column_label(metric))
    return {"first": header[0], "groups": groups, "labels": labels, "rows": rows}


def _r2_note(results: list[dict[str, Any]]) -> str:
    """Why an R² is negative, where one is."""
    below = [r for r in results if any(v < 0.0 for v in r.get("r2", []))]
    if not below:
        return ""
    return (
        f"R² is below 0 for {len(below)} of {len(results)} drivers: the paper's fit has no "
        "intercept (Eq. 10), and R² compares its residuals with the offsets' spread about "
        "their mean. A driver who keeps a steady bias to one side of the mid-lane, whatever "
        "the curvature, is fitted worse than that mean: R² < 0 says the offsets are mostly "
        "the bias, not the curvature's (the standard errors say how well P is pinned)."
    )


def _study_page(
    results: list[dict[str, Any]], tables: dict[str, Any], figs: dict[str, str], elapsed: float
) -> str:
    families = sorted({r.get("family", "optimal_control") for r in results})
    per_family = [
        {
            "name": f,
            "count": _count(sum(r.get("family") == f for r in results)),
            "note": FAMILY_NOTES.get(f, ""),
            "table": _compact(
                [r for r in results if r.get("family", "optimal_control") == f], False
            ),
        }
        for f in families
    ]
    return render(
        "study.html.j2",
        n_drivers=len(results),
        families=families,
        source=str(results[0].get("curvature_source", "cubic")),
        elapsed=elapsed,
        compact=_compact(results, True),
        per_family=per_family,
        calibration=_calibration(results),
        r2_note=_r2_note(results),
        tables={k: grouped(*v) for k, v in tables.items()},
        figs=list(figs.items()),
        captions=CAPTIONS,
    )


def _drive_page(
    r: dict[str, Any], tables: dict[str, Any], figs: dict[str, str], elapsed: float
) -> str:
    """The report of one recorded drive (:func:`sim.study.evaluate.evaluate_recorded`)."""
    offsets = {
        "camera": "the drive's lane camera (-(left + right) / 2; x, y only place the drive)",
        "position": "the drive's x, y against the road",
    }.get(str(r["offsets"]), str(r["offsets"]))
    return render(
        "drive.html.j2",
        r=r,
        offsets=offsets,
        elapsed=elapsed,
        compact=_compact([r], False),
        calibration=_calibration([r]),
        r2_note=_r2_note([r]),
        tables={k: grouped(*v) for k, v in tables.items()},
        figs=list(figs.items()),
        captions=DRIVE_CAPTIONS,
    )


DRIVE_CAPTIONS = {
    "fig8_scurve_offsets.png": "Lateral offset from the mid-lane through the drive's sharpest "
    "curve: the human's (black), the LDM's and ELDM's planned paths and the mid-lane baseline "
    "as driven; solid lines the lane borders, dashed where the body's edge reaches them.",
    "fig9_scurve_curvature.png": "Curvature through the same curve: road (grey), human "
    "(black, yaw rate / speed) and the LDM-driven car (blue), and their differences.",
    "fig10_offset_curvature.png": "Near-node offset against the origin-near curvature at every "
    "planning cycle of the drive, with left- and right-curve regression lines.",
}
