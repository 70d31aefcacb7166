"""Benchmark: the lane-keeping falsification benchmark (``scenarios/benchmarks/``): each
requirement of each planner searched for a counter-example ``--repeat`` times (seeds 0..K-1,
TPE, the search file's 30-trial budget, stopping at the first counter-example).

For each planner and requirement: the falsification rate (repetitions that found a
counter-example), the median and mean simulations to it, the median best robustness and
the mean wall time of a repetition. Run as ``python -m bench.falsification``; writes JSON
(``-o``) and a Markdown table beside it (``.md``). Not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
from pathlib import Path
from typing import Any

from bench import machine, write_json

ROOT = Path(__file__).resolve().parents[1]
PLANNERS = ("ldm", "ldm_smooth", "midlane")
REQUIREMENTS = ("margin", "recover", "r79", "corridor")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-o", "--output", default="results/bench_falsification.json")
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--planners", nargs="*", default=list(PLANNERS))
    ap.add_argument("--sampler", default=None, help="in place of the files' (random: the baseline)")
    args = ap.parse_args()
    from sim.batch.search import read_search, run_search
    from sim.batch.search.repeat import repeat_search

    table: list[dict[str, Any]] = []
    for planner in args.planners:
        for req in REQUIREMENTS:
            spec = read_search(ROOT / "scenarios" / "benchmarks" / planner / f"{req}.toml")
            if args.sampler is not None:
                spec = dataclasses.replace(spec, sampler=args.sampler)
            with tempfile.TemporaryDirectory() as tmp:
                reps = repeat_search(spec, Path(tmp), args.repeat,
                                     lambda s, folder: run_search(s, folder))  # fmt: skip
            found = [r.simulations for r in reps if r.falsified]
            bests = [r.best for r in reps if r.best is not None]
            row = {
                "planner": planner, "requirement": req, "sampler": spec.sampler,
                "falsified": len(found), "repetitions": len(reps),
                "median_simulations": statistics.median(found) if found else None,
                "mean_simulations": statistics.fmean(found) if found else None,
                "median_best_robustness": statistics.median(bests) if bests else None,
                "mean_wall_s": statistics.fmean(r.wall_s for r in reps),
            }  # fmt: skip
            table.append(row)
            print(json.dumps(row), flush=True)
    write_json(args.output, {"machine": machine(), "repeat": args.repeat, "table": table})
    lines = ["| planner | requirement | falsified | median simulations | median best "
             "robustness | wall s per search |", "|---|---|---|---|---|---|"]  # fmt: skip
    for r in table:
        med = "—" if r["median_simulations"] is None else f"{r['median_simulations']:g}"
        best = "—" if r["median_best_robustness"] is None else f"{r['median_best_robustness']:.3f}"
        lines.append(f"| {r['planner']} | {r['requirement']} | {r['falsified']}/{r['repetitions']}"
                     f" | {med} | {best} | {r['mean_wall_s']:.1f} |")  # fmt: skip
    Path(args.output).with_suffix(".md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
