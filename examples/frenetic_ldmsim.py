"""Frenetic's own search (freneticlib 1.0) against ldmsim: a kappa representation, the
objective to push the car away from its lane's centre, ldmsim as the executor.

    python examples/frenetic_ldmsim.py --random 50 --total 250 --seed 1 -o out/frenetic

writes the search's history (``history.csv``: every road, its outcome and its value).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from freneticlib.core.core import FreneticCore
from freneticlib.core.mutation import crossovers
from freneticlib.core.mutation.mutators import FreneticMutator
from freneticlib.core.objective import MaxObjective
from freneticlib.frenetic import Frenetic
from freneticlib.representations.kappa_representation import FixStepKappaRepresentation
from freneticlib.stopcriteria.counter import CountingStop
from freneticlib.utils.random import reset_rng

from sim.ecosystem.sbft.frenetic import LdmsimExecutor


def search(n_random: int, n_total: int, seed: int, scenario: str | None = None) -> Frenetic:
    """A Frenetic search of ``n_total`` valid roads (``n_random`` of them random first)."""
    reset_rng(seed)
    # 10 m steps, curvature within 0.02 1/m (a 50 m radius) changing by 0.01 per step
    representation = FixStepKappaRepresentation(
        length=20, variation=5, step=10.0, global_bound=0.02, local_bound=0.01
    )
    objective = MaxObjective(feature="distance_from_center", per_simulation_aggregator="max")
    core = FreneticCore(
        representation=representation,
        objective=objective,
        mutator=FreneticMutator(),
        crossover=crossovers.ChooseRandomCrossoverOperator(size=10),
    )
    executor = LdmsimExecutor(representation=representation, objective=objective,
                              scenario=scenario)  # fmt: skip
    frenetic = Frenetic(core, executor, CountingStop(n_random=n_random, n_total=n_total))
    frenetic.start()
    return frenetic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--random", type=int, default=50, help="random roads first")
    parser.add_argument("--total", type=int, default=250, help="valid roads in all")
    parser.add_argument("--seed", type=int, default=1, help="freneticlib's generator")
    parser.add_argument("--scenario", default=None, help="the system under test")
    parser.add_argument("-o", "--output", default="out/frenetic", help="the folder to write")
    args = parser.parse_args()
    frenetic = search(args.random, args.total, args.seed, args.scenario)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    frenetic.store_results(str(out / "history.csv"))
    history = frenetic.core.history
    outcomes = history["outcome"].value_counts().to_dict()
    farthest = history["distance_from_center"].max()
    print(f"{len(history)} roads, {outcomes}; farthest from the lane centre {farthest:.2f} m")
    print(f"wrote {out / 'history.csv'}")


if __name__ == "__main__":
    main()
