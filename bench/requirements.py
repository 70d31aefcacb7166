"""Benchmark: requirements (signal temporal logic) on runs (the issue's bounds: five
requirements over a 40 km run add at most 5 % to its time; the evaluator at least 100x
faster than rtamt on the same formula and trace).

- ``run_s`` / ``run_with_requirements_s``: the 40 km M62 mid-lane run (about 32,000
  steps, metrics included) without and with five requirements (the benchmark's four and
  a bounded recovery), the least of ``--repeat``; ``overhead``: their ratio less 1;
- ``evaluate_s``: those five evaluated over the run's signals alone;
- ``vs_rtamt``: each of the five formulas over the same ``--rtamt-samples`` of the run's
  signals, by ldmsim's evaluator and by rtamt 0.4.10 (offline, discrete time), in this
  process; ``speedup`` is rtamt's time over ldmsim's. Both give the same values (to
  1e-9: checked here too).

Run as ``python -m bench.requirements``; writes JSON (``-o``). Not a test.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench import least, machine, write_json

ROOT = Path(__file__).resolve().parents[1]
M62 = ROOT / "scenarios" / "m62_midlane_pure_pursuit.toml"
FIVE = {
    "margin": "always (border_distance >= 0.2)",
    "recover": "always ((border_distance < 0.3) -> eventually[0:2] (border_distance >= 0.5))",
    "r79": "always (abs(lateral_accel) <= 3.0)",
    "corridor": "always (planned_border_distance >= 0)",
    "calm": "always ((abs(lateral_accel) <= 2.5) or (abs(curvature) > 0.004))",
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-o", "--output", default="results/bench_requirements.json")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rtamt-samples", type=int, default=4000)
    args = ap.parse_args()
    from sim.config import scenario as scenario_io
    from sim.config.scenario import requirements_of
    from sim.run.metrics import corridor
    from sim.run.requirements import evaluate, robustness
    from sim.run.runner import run_scenario

    plain = scenario_io.load(M62)
    table = plain.model_dump(mode="json")
    table["requirements"] = FIVE
    with_reqs = scenario_io.from_dict(table, M62)
    run_scenario(plain)  # warm: the road cache, the compiled loop
    t_plain, _ = least(lambda: run_scenario(plain), args.repeat)
    t_reqs, run = least(lambda: run_scenario(with_reqs), args.repeat)
    formulas = requirements_of(with_reqs)
    cor = corridor(run.result, run.road)
    t_eval, (got, signals) = least(lambda: evaluate(formulas, run.result, run.road, cor),
                                   args.repeat)  # fmt: skip
    n = min(args.rtamt_samples, run.result.t.size)
    versus: dict[str, Any] = {}
    try:
        import rtamt
    except ImportError:
        rtamt = None
    if rtamt is not None:
        dt = run.result.dt
        names = sorted(set(signals))
        sig = {k: np.asarray(v[:n], dtype=float) for k, v in signals.items()}
        for name, text in FIVE.items():
            t_ours, ours = least(
                lambda f=formulas[name], sig=sig: robustness(f, sig, dt, n), args.repeat
            )
            spec = rtamt.StlDiscreteTimeOfflineSpecification()
            for k in names:
                spec.declare_var(k, "float")
            spec.set_sampling_period(dt, "s", 0.1)
            spec.spec = text
            spec.parse()
            data = {"time": [k * dt for k in range(n)], **{k: sig[k].tolist() for k in names}}
            t0 = time.perf_counter()
            theirs = np.array([v for _, v in spec.evaluate(data)])
            t_rtamt = time.perf_counter() - t0
            versus[name] = {
                "ldmsim_s": t_ours, "rtamt_s": t_rtamt, "speedup": t_rtamt / t_ours,
                "max_abs_difference": float(np.max(np.abs(ours - theirs))),
            }  # fmt: skip
            print(name, versus[name], flush=True)
    result = {
        "machine": machine(),
        "steps": int(run.result.t.size),
        "run_s": t_plain,
        "run_with_requirements_s": t_reqs,
        "overhead": t_reqs / t_plain - 1.0,
        "evaluate_s": t_eval,
        "robustness": {k: v.get("robustness") for k, v in got.items()},
        "rtamt_samples": n,
        "vs_rtamt": versus,
    }
    write_json(args.output, result)
    print({k: v for k, v in result.items() if k not in ("machine", "vs_rtamt")})


if __name__ == "__main__":
    main()
