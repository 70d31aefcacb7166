"""The report of a search folder (``ldmsim search``): figures, tables and one HTML page.

- ``history.png``: the objective of every trial and the best so far (optuna's figure);
- ``importances.png``: the parameters' importances (optuna's default evaluator);
- ``boundary.png``: the objective's metric over the two most important parameters, every
  trial a dot, failed trials a cross, the worst a star, and the line where the metric
  crosses the bound (``--bound``, else the search file's ``bound`` or its ``violate``);
- the worst trial's worst curve: ``worst_curve<N>.png`` (offset and curvature, as
  ``ldmsim plot``) and ``worst_curve<N>.gif`` (as ``ldmsim render``), from a run of
  ``worst/01_*/scenario.toml`` into ``report/worst_run/``;
- ``trials.csv``: every trial, its parameters, status, objective and main metrics;
- ``report.html`` with all of it inline.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sim.batch.search import (
    STUDY,
    SearchError,
    bound_of,
    importances,
    open_study,
    quiet_optuna,
    rank_rows,
)
from sim.batch.sweep import load_rows
from sim.config.bounds import Bound
from sim.config.catalog import select
from sim.report.pages import render
from sim.report.sweep import _png

#: the trials table's metrics beside the objective
COLUMNS = (
    *(
        m.key
        for m in select(
            "min_border_distance_m",
            "border_violation_ratio",
            "planned_min_border_distance_m",
            "max_lateral_accel_mps2",
            "max_friction_use",
        )
    ),
    "end_reason",
    *(m.key for m in select("end_station_m")),
)


def _bound(text: str | None, meta: dict[str, Any]) -> Bound | None:
    if text is not None:
        try:
            return bound_of(text)
        except ValueError as exc:
            raise SearchError(f"--bound {text!r}: {exc}") from None
    if meta.get("bound"):
        key, op, value = meta["bound"]
        return Bound(str(key), str(op), float(value))
    return None


def search_report(
    folder: Path,
    bound_text: str | None = None,
    animate: Callable[..., Path] | None = None,
) -> Path:
    """Write the report of a search folder; returns ``report.html``. ``animate`` draws the
    worst curve's animation (``sim.ecosystem.highway.render_run``; the command line gives
    it: the report does not reach up to the ecosystem layer)."""
    import matplotlib

    matplotlib.use("Agg")
    meta = _read_meta(folder)
    bound = _bound(bound_text, meta)
    if not (folder / STUDY).is_file():
        raise SearchError(f"{folder / STUDY}: not found: the search's study is gone (its rows "
                          "are in runs/; `ldmsim search --resume` needs it too)")  # fmt: skip
    study = open_study(folder / STUDY, None, 1, create=False)
    params = [str(p) for p in meta.get("space", [])]
    rows = _read_trials(folder, params)
    ok = rows[rows["status"] == "ok"]
    out = folder / "report"
    out.mkdir(exist_ok=True)
    figs, rated = _search_figures(study, rows, ok, params, meta, bound, out)
    worst_figs, worst_text = _worst_curve(folder, out, animate)
    figs += worst_figs
    cols = ["trial", "status", *params, "objective", *[c for c in COLUMNS if c in rows], "error"]
    rows[[c for c in cols if c in rows]].to_csv(out / "trials.csv", index=False)
    page = out / "report.html"
    page.write_text(
        _search_page(folder, meta, rows, ok, params, cols, rated, bound, worst_text, figs),
        encoding="utf-8",
    )
    return page


def _read_meta(folder: Path) -> dict[str, Any]:
    """The search's ``search.json``, checked (a dict with a ``metric``)."""
    meta_path = folder / "search.json"
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SearchError(f"{meta_path}: not a search's search.json ({exc})"[:300]) from None
    if not isinstance(meta, dict) or "metric" not in meta:
        raise SearchError(f"{meta_path}: not a search's search.json (no 'metric')")
    return meta


def _read_trials(folder: Path, params: list[str]) -> Any:
    """The search's rows by trial, with a column of decoded values per parameter."""
    rows = load_rows(folder)
    for p in params:
        col = f"axis.{p}"
        rows[p] = (
            rows[col].map(lambda v: json.loads(v) if isinstance(v, str) else None)
            if col in rows
            else None
        )
    return rows.sort_values("trial", kind="stable")


def _search_figures(
    study: Any, rows: Any, ok: Any, params: list[str], meta: dict[str, Any],
    bound: Bound | None, out: Path,
) -> tuple[list[tuple[str, str]], dict[str, float]]:  # fmt: skip
    """Draws the history, importances and boundary figures; returns them and the importances."""
    import matplotlib.pyplot as plt

    figs: list[tuple[str, str]] = []

    def keep(fig: Any, name: str) -> None:
        fig.tight_layout()
        fig.savefig(out / name, dpi=90)
        figs.append((name, _png(fig)))
        plt.close(fig)

    import optuna.visualization.matplotlib as ovm

    with quiet_optuna():
        if len(ok):
            ax = ovm.plot_optimization_history(study, target_name=str(meta.get("objective")))
            fig: Any = ax.figure
            fig.set_size_inches(11, 4.2)
            keep(fig, "history.png")
        rated = importances(study)
        if rated:
            ax = ovm.plot_param_importances(study)
            fig = ax.figure
            fig.set_size_inches(8, 0.6 * len(rated) + 1.5)
            keep(fig, "importances.png")
    order = list(rated) or params
    numeric = [
        p for p in order if len(ok) and ok[p].map(lambda v: isinstance(v, (int, float))).all()
    ]
    metric = str(meta["metric"])
    if len(numeric) >= 1 and len(ok) and metric in rows.columns:
        fig = _boundary(rows, numeric[:2], metric, bound, meta)
        keep(fig, "boundary.png")
    return figs, rated


def _search_page(
    folder: Path, meta: dict[str, Any], rows: Any, ok: Any, params: list[str], cols: list[str],
    rated: dict[str, float], bound: Bound | None, worst_text: str, figs: list[tuple[str, str]],
) -> str:  # fmt: skip
    """The HTML of ``report.html``: the search, its worst and failed trials and the figures."""
    metric = str(meta["metric"])
    failed = rows[rows["status"] != "ok"]
    worst_rows = _ranked(rows, meta).head(10)
    fmt = lambda v: f"{v:.4g}"  # noqa: E731
    return render(
        "search.html.j2",
        name=meta.get("name", folder.name),
        objective=meta.get("objective"),
        sampler=meta.get("sampler"),
        n_trials=len(rows),
        n_ok=len(ok),
        n_failed=len(failed),
        params=params,
        importances=[(k, f"{v:.3f}") for k, v in rated.items()],
        bound=None if bound is None else f"{bound.key} {bound.op} {bound.value:g}",
        broken=None
        if bound is None or metric != bound.key
        else int((~ok[metric].map(bound.holds)).sum()),
        worst=worst_rows[[c for c in cols if c in worst_rows and c != "error"]].to_html(
            index=False, float_format=fmt
        ),
        failed=failed[[c for c in ("trial", *params, "error") if c in failed]].to_html(index=False)
        if len(failed)
        else "",
        worst_text=worst_text,
        figs=figs,
        captions=_captions(figs, metric, params),
    )


def _captions(figs: list[tuple[str, str]], metric: str, params: list[str]) -> dict[str, str]:
    """Each figure's caption in words (they were their file names)."""
    out = {
        "history.png": "The objective of each trial in the order they ran (dots) and the "
        "best so far (line).",
        "importances.png": "How much of the objective's variation each parameter explains "
        "(optuna's fANOVA importances).",
        "boundary.png": f"{metric} of every trial over {' and '.join(params[:2])}: the colour "
        "is the metric, the red line the bound, the star the worst trial, crosses failed "
        "trials.",
        "run.png": "The worst trial run again along its whole route: the planned and the "
        "driven offset from the mid-lane with the lane's borders (solid) and where the body's "
        "edge reaches them (dashed), and the road's, planned and driven curvature.",
    }
    for name, _ in figs:
        if name.startswith("curve") and name.endswith(".png"):
            out[name] = f"The same through evaluation curve {name[5:-4]}, the worst trial's worst."
    return out


def _ranked(rows: Any, meta: dict[str, Any]) -> Any:
    return rank_rows(rows, str(meta.get("direction", "minimize")))


def _boundary(
    rows: Any, params: list[str], metric: str, bound: Bound | None, meta: dict[str, Any]
) -> Any:
    import matplotlib.pyplot as plt
    import matplotlib.tri as mtri

    ok = rows[(rows["status"] == "ok") & rows[metric].notna()]
    bad = rows[rows["status"] != "ok"]
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    x = ok[params[0]].astype(float).to_numpy()
    z = ok[metric].astype(float).to_numpy()
    if len(params) == 1:  # one parameter: the metric against it
        ax.scatter(x, z, c=z, cmap="viridis", s=25)
        if bound is not None and bound.key == metric:
            ax.axhline(
                bound.value, color="red", lw=1.5, label=f"{bound.key} {bound.op} {bound.value:g}"
            )
            ax.legend(fontsize=8)
        ax.set_xlabel(params[0])
        ax.set_ylabel(metric)
        ax.set_title(f"{meta.get('name')}: {metric}", fontsize=10)
        ax.grid(alpha=0.3)
        return fig
    y = ok[params[1]].astype(float).to_numpy()
    logx, logy = _log_axis(x), _log_axis(y)
    sc = ax.scatter(x, y, c=z, cmap="viridis", s=28, edgecolor="k", linewidth=0.3, zorder=3)
    fig.colorbar(sc, ax=ax, label=metric)
    if len(bad) and params[0] in bad and params[1] in bad:
        fx = (
            bad[params[0]]
            .map(lambda v: v if isinstance(v, (int, float)) else math.nan)
            .astype(float)
        )
        fy = (
            bad[params[1]]
            .map(lambda v: v if isinstance(v, (int, float)) else math.nan)
            .astype(float)
        )
        ax.scatter(fx, fy, marker="x", color="grey", s=30, label="failed trial", zorder=3)
    worst = _ranked(rows, meta)
    if len(worst):
        w = worst.iloc[0]
        ax.scatter([float(w[params[0]])], [float(w[params[1]])], marker="*", s=260, color="red",
                   edgecolor="k", zorder=4, label=f"worst (trial {int(w['trial'])})")  # fmt: skip
    if bound is not None and bound.key == metric and len(ok) >= 4:
        u = np.log(x) if logx else x
        v = np.log(y) if logy else y
        # the boundary between the trials, on their Delaunay triangles (in the axes' scale)
        su, sv = (u - u.min()) / max(np.ptp(u), 1e-12), (v - v.min()) / max(np.ptp(v), 1e-12)
        try:
            tri = mtri.Triangulation(su, sv)
            lines = ax.tricontour(
                mtri.Triangulation(x, y, tri.triangles), z, levels=[bound.value], colors="red",
                linewidths=1.8, zorder=2,
            )  # fmt: skip
            if lines.allsegs and any(len(s) for s in lines.allsegs[0]):
                ax.plot([], [], color="red", label=f"{bound.key} = {bound.value:g} (the bound)")
        except (ValueError, RuntimeError):  # collinear trials: no triangles, no line
            pass
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.margins(0.06)
    ax.autoscale_view()
    ax.set_xlabel(params[0])
    ax.set_ylabel(params[1])
    ax.set_title(
        f"{meta.get('name')}: {metric} over the two most important parameters", fontsize=10
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


def _log_axis(v: np.ndarray) -> bool:
    """Whether values spread over more than a decade (drawn on a log axis)."""
    return bool(v.size and v.min() > 0 and v.max() / v.min() > 10.0)


def _worst_curve(
    folder: Path, out: Path, animate: Callable[..., Path] | None
) -> tuple[list[tuple[str, str]], str]:
    """The worst trial run again into ``out/worst_run`` and its worst curve drawn."""
    from sim.config import scenario as scenario_io
    from sim.run.runner import run_scenario

    found = sorted((folder / "worst").glob("01_*/scenario.toml"))
    if not found:
        return [], "no worst trial (no trial finished)"
    sc = scenario_io.load(found[0])
    run_dir = out / "worst_run"
    metrics = run_scenario(sc, output=run_dir, force=True).metrics
    curve = metrics.get("worst_curve")
    figs: list[tuple[str, str]] = []
    from sim.report.plots import run_figures

    paths = run_figures(run_dir, curve, out)
    for p in paths:
        figs.append((p.name, _b64(p)))
    from sim.run.metrics import end_line

    text = (
        f"{found[0].parent.name}: {end_line(metrics)}; worst curve {curve}; "
        f"min border distance {metrics['min_border_distance_m']:.3f} m"
    )
    if animate is not None:
        gif = animate(run_dir, out / f"worst_curve{curve or ''}.gif", curve=curve)
        text += f"; animation {gif.name}"
    return figs, text


def _b64(path: Path) -> str:
    import base64

    return base64.b64encode(path.read_bytes()).decode()
