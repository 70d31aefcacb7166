"""The samplers: one made anew for each trial, seeded by the search's seed and the trial's
number, and the window of trials out at once."""

from __future__ import annotations

from typing import Any

from sim.batch.search.spec import SearchSpec


def window(workers: int) -> int:
    """Trials out at once: one for one worker (it runs here, in turn), else two per
    worker (one running, one waiting in the pool: no worker idles while the parent tells
    a trial and asks the next)."""
    return 1 if workers <= 1 else 2 * workers


def make_sampler(spec: SearchSpec, workers: int, number: int = 0) -> Any:
    """The optuna sampler the file names, seeded for trial ``number``: a sampler is made
    anew for each trial (its state is the study's history, kept in the database), so a
    resumed search draws what the search would have drawn had it not stopped, and never
    the draws of its first trials again."""
    import numpy as np
    import optuna

    # spread by numpy's SeedSequence: Mersenne Twisters seeded 1, 2, 3, ... draw alike
    seed = int(np.random.SeedSequence([spec.seed, number]).generate_state(1)[0])
    if spec.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=seed, constant_liar=workers > 1)
    if spec.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    if spec.sampler == "grid":  # one shuffle of the grid for the whole search: trial n, point n
        return _Grid({p.key: p.grid() for p in spec.space}, seed=spec.seed)
    return optuna.samplers.RandomSampler(seed=seed)


def _grid_sampler() -> Any:
    import optuna

    class Grid(optuna.samplers.GridSampler):
        """optuna's grid sampler without its ``study.stop()`` once the grid is done (that
        is for ``study.optimize``; here the budget is capped at the grid's size)."""

        def after_trial(self, *args: Any, **kwargs: Any) -> None:
            return None

    return Grid


def _Grid(space: dict[str, list[Any]], seed: int) -> Any:  # noqa: N802 (a class, made lazily)
    return _grid_sampler()(space, seed=seed)
