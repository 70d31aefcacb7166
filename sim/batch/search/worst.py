"""What a search leaves behind: its trials ranked, and ``worst/``, the worst trials as
standalone scenario folders whose ``[expect]`` fails on exactly that trial."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from sim.batch.search.spec import SearchSpec
from sim.batch.sweep import load_rows
from sim.config.bounds import metric_value


def ranked(spec: SearchSpec, rows: Any) -> Any:
    """The ok rows, the search's extreme first (lowest objective, or highest when
    maximising)."""
    return rank_rows(rows, spec.objective.direction)


def rank_rows(rows: Any, direction: str) -> Any:
    """The ok rows of a search folder by objective, lowest first (highest for
    ``maximize``), ties by trial number."""
    ok = rows[(rows["status"] == "ok") & rows["objective"].notna()].copy()
    ok["objective"] = ok["objective"].astype(float)
    return ok.sort_values(
        ["objective", "trial"], ascending=[direction != "maximize", True], kind="stable"
    )


def expectation(spec: SearchSpec, value: float, metric_x: float) -> tuple[str, str] | None:
    """The ``[expect]`` bound that fails on exactly this trial: the search's bound where
    the trial breaks it, else one strict bound past the trial's own value (to the last
    bit): ``> x`` where the search went for low values, ``< x`` where for high ones. None
    where no bound can fail on it (a trial that holds an ``==`` bound)."""
    b = spec.objective.violate
    if b is not None and not b.holds(metric_x):
        return b.key, f"{b.op} {b.value!r}"
    if b is not None:  # robustness was minimised: this trial holds the bound
        if b.op == "==":
            return None
        op = ">" if b.op in (">=", ">") else "<"
        return b.key, f"{op} {metric_x!r}"
    op = ">" if spec.objective.direction == "minimize" else "<"
    return spec.objective.metric, f"{op} {value!r}"


def write_worst(spec: SearchSpec, out: str | Path, k: int | None = None) -> list[Path]:
    """``out/worst/``: the ``k`` worst trials as standalone scenario folders (the road's
    files copied in, an ``[expect]`` table that fails on exactly that trial)."""
    from sim.batch.sweep import materialise
    from sim.config.tomlio import dumps_toml, without_none
    from sim.mapbuild.generated import map_files

    out_dir = Path(out)
    k = spec.worst if k is None else k
    if spec.nodes is not None:  # a node search has no scenario to keep
        return []
    rows = load_rows(out_dir)
    worst_dir = out_dir / "worst"
    tmp = out_dir / ".worst.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    folders = []
    rank = 0
    for _, row in ranked(spec, rows).iterrows():
        if rank == k:
            break
        rank += 1
        number = int(row["trial"])
        name = f"{rank:02d}_trial{number}"
        folder = tmp / name
        (folder / "road").mkdir(parents=True)
        scenario = json.loads(row["scenario"])
        road = json.loads(row["road"]) if isinstance(row.get("road"), str) and row["road"] else None
        scenario = materialise(scenario, road)
        net = Path(scenario["route"]["map"])
        for f in map_files(net):
            shutil.copy2(f, folder / "road" / f.name)
        scenario["route"]["map"] = f"road/{net.name}"
        metrics = dict(row)
        metrics["curves"] = json.loads(row.get("curves") or "[]")
        metric_x = metric_value(metrics, spec.objective.metric)
        gate = expectation(spec, float(row["objective"]), metric_x)
        if gate is None:
            shutil.rmtree(folder)
            rank -= 1
            continue
        key, bound = gate
        scenario["expect"] = {key: bound}
        scenario["name"] = f"{spec.name}_worst{rank}_trial{number}"
        params = {
            c[len("axis.") :]: json.loads(row[c])
            for c in rows.columns
            if c.startswith("axis.") and isinstance(row[c], str)
        }
        note = (
            f"Trial {number} of the search {spec.name} ({spec.path.name}): {spec.objective.text()}"
            f" = {float(row['objective'])!r}.\nIts parameters: {json.dumps(params)}.\n"
            f"The [expect] bound ({key} {bound}) fails on exactly this case: a CI gate that "
            "stays red until the planner moves it (`ldmsim check` on this folder)."
        )
        (folder / "scenario.toml").write_text(
            dumps_toml(without_none(scenario), note), encoding="utf-8"
        )
        folders.append(worst_dir / name)
    shutil.rmtree(worst_dir, ignore_errors=True)
    tmp.rename(worst_dir)
    return folders
