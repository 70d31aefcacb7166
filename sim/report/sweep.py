"""The report of a sweep folder: tables, figures and one HTML page.

- ``rows.csv``: every run, its axis values, status and scalar metrics;
- ``best.csv``: the best configurations (smallest RMS tracking error among runs with no
  body violation, then the largest minimum border distance);
- one figure per metric against each numeric axis (``planner.period`` gives the paper's
  retrigger study), a line per value of the other axes (e.g. per driver or seed);
- heatmaps of metrics over pairs of node distances (from ``planner.node_distances``);
- ``report.html`` with all of it inline.
"""

from __future__ import annotations

import base64
import io
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np

from sim.batch.sweep import load_rows
from sim.config.catalog import BY_KEY, select
from sim.report.pages import render

#: the metrics of rows.csv and of each figure's nine panels
METRICS = tuple(
    m.key
    for m in select(
        "border_violation_ratio",
        "min_border_distance_m",
        "planned_min_border_distance_m",
        "rms_tracking_error_m",
        "max_tracking_error_m",
        "replans",
        "max_lateral_accel_mps2",
        "max_lateral_jerk_0p5s_mps3",
        "comfort_violation_ratio",
    )
)


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return base64.b64encode(buf.getvalue()).decode()


def node_pair_grid(
    nodes: np.ndarray, values: np.ndarray, i: int, j: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distinct distances of nodes ``i`` and ``j`` and the mean of ``values`` per pair.

    ``nodes`` is ``(runs, N)``; the grid is ``(len(xj), len(xi))``, NaN where no run has
    the pair.
    """
    xi, xj = np.unique(nodes[:, i]), np.unique(nodes[:, j])
    grid = np.full((xj.size, xi.size), np.nan)
    for a, b in itertools.product(range(xi.size), range(xj.size)):
        sel = (nodes[:, i] == xi[a]) & (nodes[:, j] == xj[b])
        if sel.any():
            grid[b, a] = float(values[sel].mean())
    return xi, xj, grid


#: a non-numeric axis's table: violations and comfort per value
PER_VALUE = select(
    "border_violation_ratio",
    "min_border_distance_m",
    "planned_min_border_distance_m",
    "max_lateral_accel_mps2",
    "max_lateral_jerk_0p5s_mps3",
    "comfort_violation_ratio",
)


def _label(value: Any) -> str:
    """A short label of an axis value (a map path: its file name)."""
    if isinstance(value, str) and value.endswith(".net.xml"):
        return Path(value).name[: -len(".net.xml")]
    return json.dumps(value)


def _per_value_tables(ok: Any, axes: list[str], folder: Path) -> list[dict[str, Any]]:
    """For each non-numeric axis (e.g. ``route.map``): violations and comfort per value
    (mean over the other axes), as ``per_<axis>.csv`` and HTML."""
    out = []
    for axis in axes:
        cols = [m.key for m in PER_VALUE if m.key in ok.columns]
        if not cols or not len(ok):
            continue
        table = ok.assign(value=ok[axis].map(_label)).groupby("value")[cols].mean()
        table.to_csv(folder / f"per_{axis.replace('.', '_')}.csv")
        labels = {m.key: m.stored_heading for m in PER_VALUE}
        table = table.rename(columns=labels)
        failing = int((ok.groupby(ok[axis].map(_label))["border_violation_ratio"].max() > 0).sum())
        out.append(
            {
                "axis": axis,
                "failing": failing,
                "count": len(table),
                "html": table.to_html(float_format=lambda v: f"{v:.4g}"),
            }
        )
    return out


NODE_COUNT = "number of nodes"


def sweep_report(folder: Path) -> Path:
    """Write the sweep report of ``folder``; returns the HTML page."""
    import matplotlib

    matplotlib.use("Agg")
    rows, names, ok = _read_sweep(folder)
    title = _sweep_name(folder)
    cols = [
        "key",
        "status",
        *names,
        *[m for m in METRICS if m in rows.columns],
        "elapsed_s",
        "error",
    ]
    best, best_cols = _write_tables(folder, rows, ok, cols)
    varying, numeric, derived_from = _x_axes(ok, names)
    figs = [_axis_figure(folder, ok, axis, varying, derived_from, title) for axis in numeric]
    figs += _node_heatmaps(folder, ok, names)
    failed = rows[rows["status"] != "ok"]
    per_value = _per_value_tables(ok, [n for n in varying if n not in numeric], folder)
    page = folder / "report.html"
    shown = best.head(10)[best_cols].rename(columns=_headings)
    table = shown.to_html(index=False, float_format=lambda v: f"{v:.4g}")
    fails = failed[["key", *names, "error"]].to_html(index=False) if len(failed) else ""
    page.write_text(
        render(
            "sweep.html.j2",
            name=title,
            best_by=BEST_BY,
            captions={name: _caption(name) for name, _ in figs},
            n_runs=len(rows),
            n_ok=len(ok),
            n_failed=len(failed),
            axes=str(names),
            best=table,
            per_value=per_value,
            failed=fails,
            figs=figs,
        )
    )
    return page


def _read_sweep(folder: Path) -> tuple[Any, list[str], Any]:
    """The sweep's rows (decoded axis values), the axes' names and the rows that ran (a copy)."""
    rows = load_rows(folder)
    axes = [c for c in rows.columns if c.startswith("axis.")]
    for a in axes:
        rows[a[5:]] = rows[a].map(json.loads)
    names = [a[5:] for a in axes]
    ok = rows[rows["status"] == "ok"].copy()
    return rows, names, ok


def _write_tables(folder: Path, rows: Any, ok: Any, cols: list[str]) -> tuple[Any, list[str]]:
    """Writes ``rows.csv`` and ``best.csv``; returns the best runs first and their columns."""
    rows[cols].to_csv(folder / "rows.csv", index=False)
    best = ok.copy()
    if len(best):
        best = best.sort_values(
            ["border_violation_ratio", "rms_tracking_error_m", "min_border_distance_m"],
            ascending=[True, True, False],
        )
    best_cols = [c for c in cols if c not in ("status", "error")]
    best.head(10)[best_cols].to_csv(folder / "best.csv", index=False)
    return best, best_cols


def _x_axes(ok: Any, names: list[str]) -> tuple[list[str], list[str], dict[str, str]]:
    """The varying axes, the numeric x axes and their sources (a node count: added to ``ok``)."""
    # plot against the axes that vary (a constant axis, e.g. the Fig. 5 sweep's
    # planner.zero_offsets, is no x axis); node lists of different lengths are plotted
    # against their count
    varying = [n for n in names if ok[n].map(json.dumps).nunique() > 1]
    numeric = [n for n in varying if ok[n].map(lambda v: isinstance(v, (int, float))).all()]
    derived_from: dict[str, str] = {}
    if "planner.node_distances" in varying and ok["planner.node_distances"].map(len).nunique() > 1:
        ok[NODE_COUNT] = ok["planner.node_distances"].map(len)
        numeric.append(NODE_COUNT)
        derived_from[NODE_COUNT] = "planner.node_distances"
    return varying, numeric, derived_from


BEST_BY = (
    "the fewest steps with the body over a border (border_violation_ratio), then the "
    "smallest RMS tracking error, then the largest least border distance"
)


def _sweep_name(folder: Path) -> str:
    """The sweep's own name (its sweep.json), else the folder's."""
    try:
        name = json.loads((folder / "sweep.json").read_text()).get("name")
    except (OSError, ValueError, AttributeError):
        name = None
    return str(name) if name else folder.name


def _headings(column: str) -> str:
    """A column's heading: a catalog metric's label and unit, else the key."""
    m = BY_KEY.get(column)
    return m.stored_heading if m is not None else column


def _caption(name: str) -> str:
    """A figure's caption from its file name."""
    if name.startswith("vs_"):
        return (f"Each metric of the sweep's runs against {name[3:-4].replace('_', '.')}, a "
                "line for each value of the other axes (its legend).")  # fmt: skip
    if name.startswith("heatmap_"):
        metric = name[8:-4]
        return f"{_headings(metric)} over each pair of the three node distances."
    return name


def _legend(others: list[str], label: Any) -> str:
    """A legend entry: the other axes' values, named (not the tuple pandas gives)."""
    values = label if isinstance(label, tuple) else (label,)

    def shown(v: str) -> str:
        value = json.loads(v)
        return value if isinstance(value, str) and not value.endswith(".net.xml") else _label(value)

    return ", ".join(f"{o} = {shown(v)}" for o, v in zip(others, values, strict=False))


def _axis_figure(
    folder: Path, ok: Any, axis: str, varying: list[str], derived_from: dict[str, str],
    title: str = "",
) -> tuple[str, str]:  # fmt: skip
    """Draws and saves the metrics against ``axis``, a line per other axes' value; (name, PNG)."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    others = [n for n in varying if n not in (axis, derived_from.get(axis))]
    fig, axs = plt.subplots(3, 3, figsize=(13, 9.5))
    for ax, metric in zip(axs.ravel(), METRICS, strict=True):
        if metric not in ok.columns:
            ax.axis("off")
            continue
        groups = ok.groupby([ok[o].map(json.dumps) for o in others]) if others else [("all", ok)]
        for label, g in groups:
            g = g.sort_values(axis)
            ax.plot(g[axis], g[metric], "o-", ms=3, label=_legend(others, label) if others
                    else "all runs")  # fmt: skip
        ax.set_xlabel(axis)
        if axis == NODE_COUNT:
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_title(f"{metric}\n{BY_KEY[metric].stored_heading}", fontsize=8)
        ax.grid(alpha=0.3)
    if others and len(ok.groupby([ok[o].map(json.dumps) for o in others])) <= 12:
        axs[0, 0].legend(fontsize=6)
    fig.suptitle(f"{title or folder.name}: metrics vs {axis}")
    fig.tight_layout()
    name = f"vs_{axis.replace('.', '_').replace(' ', '_')}.png"
    fig.savefig(folder / name, dpi=90)
    png = _png(fig)
    plt.close(fig)
    return name, png


def _node_heatmaps(folder: Path, ok: Any, names: list[str]) -> list[tuple[str, str]]:
    """Draws and saves heatmaps of metrics over pairs of three node distances; (name, PNG)s."""
    import matplotlib.pyplot as plt

    figs: list[tuple[str, str]] = []
    if "planner.node_distances" not in names or not len(ok):
        return figs
    nd = np.array(ok["planner.node_distances"].tolist(), dtype=object)
    lengths = {len(v) for v in nd}
    if lengths != {3}:
        return figs
    arr = np.array(nd.tolist(), dtype=float)
    for metric in ("rms_tracking_error_m", "min_border_distance_m"):
        if metric not in ok.columns:
            continue
        pairs = [
            (i, j)
            for i, j in ((0, 1), (0, 2), (1, 2))
            if np.unique(arr[:, i]).size > 1 and np.unique(arr[:, j]).size > 1
        ]
        if not pairs:
            continue
        fig, axs_ = plt.subplots(1, len(pairs), figsize=(4.5 * len(pairs), 3.8), squeeze=False)
        for ax, (i, j) in zip(axs_[0], pairs, strict=True):
            xi, xj, grid = node_pair_grid(arr, ok[metric].to_numpy(), i, j)
            im = ax.imshow(
                grid,
                origin="lower",
                aspect="auto",
                extent=(-0.5, xi.size - 0.5, -0.5, xj.size - 0.5),
            )
            ax.set_xticks(range(xi.size), [f"{v:g}" for v in xi])
            ax.set_yticks(range(xj.size), [f"{v:g}" for v in xj])
            ax.set_xlabel(f"node {i + 1} [m]")
            ax.set_ylabel(f"node {j + 1} [m]")
            fig.colorbar(im, ax=ax)
        fig.suptitle(f"{metric}\nover pairs of node distances", fontsize=9)
        fig.tight_layout()
        name = f"heatmap_{metric}.png"
        fig.savefig(folder / name, dpi=90)
        figs.append((name, _png(fig)))
        plt.close(fig)
    return figs
