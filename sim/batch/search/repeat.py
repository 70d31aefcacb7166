"""``ldmsim search FILE --repeat K``: K independent searches (seeds ``seed``, ``seed+1``,
...), each in a folder of its own (``-o/seed-<seed>/``), and an ARCH-COMP style table of
how they went: for each repetition the requirement (or bound), the instance (the seed),
whether it was falsified, the simulations to the first counter-example (the trial's
number + 1: trials are asked in order), the best robustness and the wall time
(``falsification.csv`` and ``falsification.md`` in ``-o``). The falsification rate is the
share of repetitions that found a counter-example."""

from __future__ import annotations

import csv
import dataclasses
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim.batch.search.spec import SearchSpec


@dataclass(frozen=True)
class Repetition:
    """One repetition of a search."""

    seed: int
    falsified: bool
    simulations: int  # to the first counter-example; the trials run where none was found
    best: float | None  # the lowest robustness (the objective) found
    wall_s: float


def repeat_search(
    spec: SearchSpec, out: str | Path, k: int, run: Any, progress: Any = None
) -> list[Repetition]:
    """``k`` searches of ``spec`` with seeds ``spec.seed + i``; ``run(spec, folder)`` runs
    one and returns its :class:`sim.batch.search.engine.SearchOutcome`."""
    out_dir = Path(out)
    reps = []
    for i in range(k):
        seeded = dataclasses.replace(spec, seed=spec.seed + i)
        t0 = time.perf_counter()
        outcome = run(seeded, out_dir / f"seed-{seeded.seed}")
        wall = time.perf_counter() - t0
        found = outcome.counter_example is not None
        sims = outcome.counter_example + 1 if found else outcome.told
        best = outcome.best["value"] if outcome.best is not None else None
        reps.append(Repetition(seeded.seed, found, int(sims), best, wall))
        if progress is not None:
            progress(reps[-1])
    write_table(spec, out_dir, reps)
    return reps


def summary(reps: list[Repetition]) -> str:
    """``falsified 7 of 10 (70 %); simulations to the first counter-example: mean 12.3,
    median 10``."""
    found = [r.simulations for r in reps if r.falsified]
    line = f"falsified {len(found)} of {len(reps)} ({100.0 * len(found) / len(reps):.0f} %)"
    if found:
        line += (
            f"; simulations to the first counter-example: mean {statistics.fmean(found):.1f}, "
            f"median {statistics.median(found):g}"
        )
    return line


def write_table(spec: SearchSpec, out_dir: Path, reps: list[Repetition]) -> None:
    what = spec.objective.requirement or spec.objective.bound_text() or spec.objective.metric
    rows = [
        (what, r.seed, "yes" if r.falsified else "no", r.simulations,
         "" if r.best is None else f"{r.best:.6g}", f"{r.wall_s:.2f}")
        for r in reps
    ]  # fmt: skip
    head = ("requirement", "instance", "falsified", "simulations", "best robustness", "wall s")
    out_dir.mkdir(parents=True, exist_ok=True)
    with (out_dir / "falsification.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        w.writerows(rows)
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    lines += ["", summary(reps)]
    (out_dir / "falsification.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
