"""The evaluation's typed results and column specs (sim/study/scores.py), and the
two-point driver (sim/study/two_point.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim.study.scores import (
    COMPACT,
    PAPER,
    PRINTED,
    SIDE,
    SUMMARY,
    TABLES,
    ModelScore,
    means,
    paper_means,
    table,
)


def _score(**kw: float) -> ModelScore:
    base = {f.name: 0.0 for f in dataclasses.fields(ModelScore)}
    base.update(replans=0, planner_fallbacks=0)
    return ModelScore(**{**base, **kw})  # type: ignore[arg-type]


def test_every_column_names_a_score_and_is_scaled_once() -> None:
    names = {f.name for f in dataclasses.fields(ModelScore)}
    specs = [*(c for cols in TABLES.values() for c in cols), *COMPACT, *(c for c, *_ in PRINTED)]
    assert {c.key for c in specs} <= names and set(SUMMARY) <= names
    assert SIDE.value(_score(side_correctness=0.625)) == 62.5  # a share shown in %
    assert all((c.scale == 100.0) == c.name.endswith("_pct") for cols in TABLES.values()
               for c in cols)  # fmt: skip


def test_a_table_has_a_row_per_driver_their_mean_and_the_papers_beside() -> None:
    results = [
        {"driver": "a", "models": {"ldm": _score(avg_distance_m=0.1, side_correctness=0.5)}},
        {"driver": "b", "models": {"ldm": _score(avg_distance_m=0.3, side_correctness=0.7)}},
    ]
    header, rows = table(results, "table2")
    assert header[:2] == ["driver", "ldm_avg_distance_m"]
    assert header[-2:] == ["paper_avg_distance_m", "paper_side_correctness_pct"]
    assert [r[0] for r in rows] == ["a", "b", "mean"]
    assert rows[2][1] == pytest.approx(0.2) and rows[2][5] == pytest.approx(60.0)
    assert rows[0][-2:] == [PAPER[1][2], PAPER[1][3]]  # the paper's driver 1 beside ours
    assert rows[2][-1] == pytest.approx(np.mean([PAPER[1][3], PAPER[2][3]]))
    no_paper, _ = table(results, "table2", paper=False)
    assert not any(h.startswith("paper_") for h in no_paper)
    m = means(results, "ldm", (SIDE,))
    assert m == {"side_correctness": pytest.approx(60.0)}
    assert means(results, "eldm", (SIDE,)) is None
    assert paper_means()["min_border_distance_m"] == pytest.approx(
        np.mean([v[1] for v in PAPER.values()])
    )


def test_the_two_point_driver_keeps_its_lane_on_a_curve() -> None:
    from sim.study.two_point import two_point_offsets
    from sim.world.road import Road
    from tests.conftest import S_CURVE_NET

    road = Road.from_net(S_CURVE_NET)
    s, d = two_point_offsets(
        road, np.random.default_rng(0), speed=20.0, near_distance=10.0, far_time=2.0,
        k_far=5.0, k_near=2.0, k_int=1.5, delay=0.1, angle_noise=0.0, side_bias=0.2,
        body_limit=0.9,
    )  # fmt: skip
    assert np.all(np.diff(s) > 0) and s[-1] > 0.8 * road.length
    assert np.abs(d).max() <= 0.9  # within the body limit it is clipped to
    straight = np.abs(road.curvature_at(s)) < 1e-5
    # on the straights it settles on its side bias (the near point is aimed there)
    assert np.median(d[straight & (s > 200.0)]) == pytest.approx(0.2, abs=0.05)
