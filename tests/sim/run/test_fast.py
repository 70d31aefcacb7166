"""The compiled fast path (sim/run/fast.py) gives the same record as the per-step Python
path, bit for bit: every shipped scenario, and variants that reach every option the fast
path carries (each controller on each model, speed envelopes, events, g2 paths, lane
bounds, the acceleration limit, curvature sources, noise, latency and dropouts)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.params import LDMParams
from sim.config import scenario as scenario_io
from sim.run.assemble import setup
from sim.run.loop import Simulation
from sim.run.replans import IN_PYTHON
from sim.run.result import SERIES
from sim.run.runner import run_scenario
from tests.conftest import ROOT, S_CURVE_NET

SHIPPED = sorted(
    p
    for p in [*(ROOT / "scenarios").glob("*.toml"), *(ROOT / "scenarios" / "smoke").glob("*.toml")]
    if "traffic" not in p.name  # traffic steps SUMO every step: always the Python path
) + sorted((ROOT / "scenarios" / "suite").glob("*.toml"))

LDM = {
    "kind": "ldm",
    "curvature_unit": "1e-3/m",
    "P": [[2.751, -2.949, 0.327], [-0.040, 0.460, -0.297], [-1.177, 1.340, -0.023]],
}
VARIANTS: dict[str, dict[str, Any]] = {
    "stanley_dynamic": {"controller": {"kind": "stanley"}, "vehicle": {"model": "dynamic"}},
    "lqr_dynamic": {"controller": {"kind": "lqr"}, "vehicle": {"model": "dynamic"}},
    "lqr_kinematic_envelope": {
        "controller": {"kind": "lqr"},
        "speed": {"value": 30.0, "curve_lateral_accel": 1.5, "max_decel": 1.0},
    },
    "pure_pursuit_profile": {"speed": {"profile": [[0.0, 15.0], [1500.0, 28.0]]}},
    "ldm_events": {"planner": {**LDM, "max_deviation": 0.3, "min_remaining": 40.0}},
    "ldm_curvature_change": {"planner": {**LDM, "curvature_change": 2e-4}},
    "ldm_g2_lane_accel": {
        "planner": {**LDM, "path": "g2", "offset_bound": "lane", "max_lateral_accel": 2.0},
        "controller": {"kind": "stanley"},
    },
    "ldm_corridor_noisy": {
        "planner": {**LDM, "curvature_source": "corridor", "period": 17},
        "sensor": {"noise_std": 0.03, "latency_steps": 3, "dropout_probability": 0.2},
        "vehicle": {"model": "dynamic"},
        "controller": {"kind": "lqr"},
    },
    "eldm_road_15mps": {
        "planner": {
            "kind": "eldm",
            "curvature_source": "road",
            "P_left": LDM["P"],
            "P_right": LDM["P"],
            "straight": [0.1, 0.0, -0.1],
            "curvature_unit": "1e-3/m",
        },
        "speed": {"value": 15.0},
    },
    "midlane_short_period": {"planner": {"kind": "midlane", "period": 1}},
    # a car that cannot steer the curve (R >= 670 m) runs wide, within its grip
    "left_road": {"vehicle": {"max_steer": 0.004}},
    "left_road_dynamic": {"vehicle": {"max_steer": 0.004, "model": "dynamic"}},
    # a controller that oscillates at 40 m/s: the tyres let go before the road ends
    "beyond_grip": {
        "controller": {"kind": "pure_pursuit", "lookahead_gain": 0.01, "min_lookahead": 0.2},
        "speed": {"value": 40.0},
    },
    "beyond_grip_dynamic": {
        "controller": {"kind": "pure_pursuit", "lookahead_gain": 0.01, "min_lookahead": 0.2},
        "speed": {"value": 40.0},
        "vehicle": {"model": "dynamic"},
    },
}


def _same(a: Any, b: Any) -> None:
    for name in SERIES:
        xa, xb = getattr(a, name), getattr(b, name)
        if xa is None or xb is None:  # a series this model does not have (lateral_accel)
            assert xa is None and xb is None, name
            continue
        assert xa.shape == xb.shape, name
        np.testing.assert_array_equal(xa, xb, err_msg=name)  # bit for bit (NaN = NaN)
    assert a.end == b.end and a.counters == b.counters


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_scenario_runs_the_same_both_ways(path: Path) -> None:
    sc = scenario_io.load(path)
    if "m62" in path.name:  # the full route both ways is slow: its first 6 km
        sc = sc.model_copy(update={"route": sc.route.model_copy(update={"stop": 6000.0})})
    slow, fast = run_scenario(sc, fast=False), run_scenario(sc, fast=True)
    _same(slow.result, fast.result)
    assert slow.metrics == fast.metrics


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_every_option_runs_the_same_both_ways(name: str) -> None:
    base = {
        "name": name,
        "seed": 3,
        "route": {"map": str(S_CURVE_NET), "start": 300.0},
        "speed": {"value": 25.0},
        "planner": {"kind": "midlane"},
        "controller": {"kind": "pure_pursuit"},
    }
    sc = scenario_io.from_dict({**base, **VARIANTS[name]})
    slow, fast = run_scenario(sc, fast=False), run_scenario(sc, fast=True)
    _same(slow.result, fast.result)
    for end in ("left_road", "beyond_grip"):
        if name.startswith(end):
            assert fast.result.end == end


def test_the_fast_path_is_taken_where_it_applies_and_steps_in_pieces() -> None:
    sc = scenario_io.load(ROOT / "scenarios" / "smoke" / "s_curve_ldm_pure_pursuit.toml")
    s = setup(sc)
    args = (s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor)
    kw: dict[str, Any] = {"dt": sc.dt, "route": sc.route, "speed": sc.speed}
    sim = Simulation(*args, **kw)
    assert sim.fast is not None
    while not sim.advance(7):  # an agent's few steps at a time, across the held paths
        pass
    whole = Simulation(*args, **kw, fast=False).run()
    _same(sim.result(), whole)

    class Mine:  # a user's controller: the per-step Python path
        def reset(self) -> None: ...

        def steer(self, state: Any, path: Any, replanned: bool) -> float:
            return 0.0

    assert Simulation(s.road, s.planner, Mine(), *args[3:], **kw).fast is None

    class Eager(type(s.planner)):  # type: ignore[misc]  # a user's plan(), every step
        def plan(self, k: int, state: Any, measure: Any) -> Any:
            return super().plan(k, state, measure)

    eager = Eager(s.planner.params, s.planner.offset_model, sc.sensor.view_range)
    assert Simulation(s.road, eager, *args[2:], **kw).fast is None


def test_a_road_search_the_kernel_cannot_finish_goes_to_the_tree_and_the_run_goes_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The kernel's FAR answer (its near search did not converge): the fast path asks the
    road in Python and carries on; forced after every piece, the record is the same."""
    import sim.run.fast as fast
    from sim.run.step import FAR, RUNNING, STOP

    held, calls = fast.held_kernel, []

    def far_every_time(law: int, model: int) -> Any:
        kernel = held(law, model)

        def far(*args: Any) -> tuple[int, int, float]:
            k, code, s_est = kernel(*args)
            calls.append(code)
            return (k, FAR, s_est) if code == RUNNING else (k, code, s_est)

        return far

    monkeypatch.setattr(fast, "held_kernel", far_every_time)
    # the held kernel called from Python: no compiled replans (their held steps are theirs)
    monkeypatch.setattr(fast.LaneSensor, "compiled_camera", lambda self: None)
    sc = scenario_io.load(ROOT / "scenarios" / "smoke" / "s_curve_ldm_pure_pursuit.toml")
    fast_run = run_scenario(sc)
    assert len(calls) > 50 and calls[-1] == STOP
    _same(fast_run.result, run_scenario(sc, fast=False).result)


def _midlane(**sections: dict[str, Any]) -> Any:
    """A mid-lane run on the S-curve (the compiled replans' planner), ``sections`` over
    the defaults."""
    base: dict[str, Any] = {
        "name": "fused",
        "seed": 3,
        "route": {"map": str(S_CURVE_NET), "start": 300.0},
        "speed": {"value": 25.0},
        "planner": {"kind": "midlane"},
        "controller": {"kind": "pure_pursuit"},
    }
    for name, values in sections.items():
        base[name] = {**base.get(name, {}), **values}
    return scenario_io.from_dict(base)


def _counted(monkeypatch: pytest.MonkeyPatch, which: str = "g2_replans") -> list[int]:
    """The end code of every call of the compiled replans (``g1_replans``: the g1
    path's) from now on."""
    import sim.run.replans as replans

    calls: list[int] = []
    made = getattr(replans, which)

    def counted(*args: Any) -> Any:
        out = made(*args)
        calls.append(out[1])
        return out

    monkeypatch.setattr(replans, which, counted)
    return calls


def _pair(sc: Any, piece: int | None = None) -> tuple[Simulation, Simulation]:
    """The scenario run compiled, ``piece`` steps at a time, and on the per-step Python
    path, each from its own parts."""
    runs = []
    for fast in (True, False):
        s = setup(sc)
        sim = Simulation(
            s.road, s.planner, s.controller, s.model, s.vehicle, s.sensor, dt=sc.dt,
            route=sc.route, speed=sc.speed, fast=fast,
        )  # fmt: skip
        while not sim.advance(piece if fast else None):
            pass
        runs.append(sim)
    return runs[0], runs[1]


def _same_state(a: Simulation, b: Simulation) -> None:
    """The planner's and the camera's state after the two runs: the same."""
    _same(a.result(), b.result())
    pa, pb = a.planner._path, b.planner._path  # type: ignore[attr-defined]
    ldm_a, ldm_b = (getattr(sim.planner, "_smooth", None) or sim.planner for sim in (a, b))
    assert pa is a.paths[-1] and pa is ldm_a.path
    np.testing.assert_array_equal(pa.rows, pb.rows)
    np.testing.assert_array_equal(pa.memo, pb.memo)
    assert a.planner.replans == b.planner.replans  # type: ignore[attr-defined]
    assert a.sensor.station_hint == b.sensor.station_hint
    la, lb = a.sensor._last, b.sensor._last
    assert la is not None and lb is not None and la.k == lb.k
    np.testing.assert_array_equal(np.stack([la.mid, la.left, la.right]),
                                  np.stack([lb.mid, lb.left, lb.right]))  # fmt: skip
    assert la.speed_ahead is not None and lb.speed_ahead is not None
    np.testing.assert_array_equal(la.speed_ahead.table()[1], lb.speed_ahead.table()[1])
    np.testing.assert_array_equal(ldm_a._last_kappa, ldm_b._last_kappa)
    for name in ("short_preview", "replans", "fallbacks", "failures", "_hint", "_due"):
        assert getattr(ldm_a, name) == getattr(ldm_b, name), name
    assert len(a.paths) == len(b.paths)
    for pa, pb in zip(a.paths, b.paths, strict=True):
        np.testing.assert_array_equal(pa.rows, pb.rows)


def test_the_compiled_replans_are_taken_and_leave_the_parts_as_python_does(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The mid-lane's replans run in the kernel (from the run's first step), and the
    planner, the camera and the record end as the per-step Python path leaves them."""
    calls = _counted(monkeypatch)
    fused, python = _pair(_midlane())
    assert calls and fused.result().counters["replans"] > 50
    _same_state(fused, python)


@pytest.mark.parametrize(
    "why, sections",
    [
        # fits that misfit the camera's tightest bound: shortened, in Python
        ("shortened fits", {"sensor": {"max_fit_error": 0.01}}),
        # a late camera: the pose three steps back, from the record
        ("latency", {"sensor": {"latency_steps": 3}}),
        # a camera of 80 m: the nodes pulled in
        ("short view", {"sensor": {"view_range": 80.0}}),
        # no compiled replans at all: a noisy camera is Python's
        ("noise", {"sensor": {"noise_std": 0.02}}),
    ],
)
def test_each_way_out_of_the_compiled_replans_keeps_the_record(
    why: str, sections: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = _counted(monkeypatch)
    fused, python = _pair(_midlane(**sections))
    _same_state(fused, python)
    counters = fused.result().counters
    if why == "noise":
        assert not calls
    elif why == "shortened fits":
        assert counters["sensor_short_fits"] > 5 and IN_PYTHON in calls
    elif why == "short view":
        assert calls and fused.sensor.params.view_range == 80.0
    else:
        assert calls


def test_a_full_store_leaves_the_replan_to_python_and_the_kernel_goes_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A path longer than the kernel's store has room for is made in Python; the next
    cycle's replans are the kernel's again (four replans a call, a store one column short
    of each path's: the fourth is Python's; none for the first path)."""
    import sim.run.replans as replans

    monkeypatch.setattr(replans, "REPLAN_CHUNK", 4)
    monkeypatch.setattr(replans, "STORE_SLACK", -1)
    monkeypatch.setattr(replans, "FIRST_WIDTH", 1)
    calls = _counted(monkeypatch)
    fused, python = _pair(_midlane())
    _same_state(fused, python)
    assert calls[0] == IN_PYTHON and calls.count(IN_PYTHON) > 10
    assert fused.result().counters["replans"] > 2 * calls.count(IN_PYTHON)


@settings(max_examples=6, deadline=None)
@given(
    period=st.integers(1, 45),
    latency=st.integers(0, 4),
    speed=st.floats(8.0, 35.0),
    piece=st.one_of(st.none(), st.integers(1, 200)),
    controller=st.sampled_from(["pure_pursuit", "stanley", "lqr"]),
    model=st.sampled_from(["kinematic", "dynamic"]),
)
def test_the_compiled_replans_make_the_per_step_record(
    period: int, latency: int, speed: float, piece: int | None, controller: str, model: str
) -> None:
    """Any cycle, camera latency, speed, controller, model, and a run stepped in pieces
    of any size: the compiled replans give the per-step Python path's record and state."""
    sc = _midlane(
        planner={"period": period}, sensor={"latency_steps": latency},
        speed={"value": speed}, controller={"kind": controller}, vehicle={"model": model},
        route={"duration": 40.0},
    )  # fmt: skip
    with pytest.MonkeyPatch.context() as patch:
        calls = _counted(patch)
        fused, python = _pair(sc, piece)
    assert calls
    _same_state(fused, python)


def test_the_paper_ldm_replans_in_the_kernel_but_its_g1_fits_and_offsets() -> None:
    """The g1 path: each cycle one kernel call (held steps, camera, origin, nodes), the
    offsets and the G1 fits in Python; the first plan (no path yet) is Python's. Every
    shipped g1 planner (the LDM and the ELDM) leaves the record and the parts as the
    per-step Python path does."""
    for name in ("s_curve_ldm_pure_pursuit.toml",):
        with pytest.MonkeyPatch.context() as patch:
            calls = _counted(patch, "g1_replans")
            fused, python = _pair(scenario_io.load(ROOT / "scenarios" / "smoke" / name))
        assert calls[0] == IN_PYTHON and len(calls) == 2, calls
        _same_state(fused, python)
    eldm = _midlane(planner={
        "kind": "eldm", "curvature_unit": "1e-3/m", "P_left": LDM["P"],
        "P_right": [[0.6 * v for v in row] for row in LDM["P"]], "straight": [-0.1] * 3,
    })  # fmt: skip
    with pytest.MonkeyPatch.context() as patch:
        calls = _counted(patch, "g1_replans")
        fused, python = _pair(eldm)
    assert calls
    _same_state(fused, python)


def test_a_g1_fit_that_fails_is_pythons_and_the_kernel_goes_on() -> None:
    """A replan whose G1 fits fail (nodes 5 m apart, 3 m either side of the mid-lane: no
    clothoid of a road path joins them) falls back as Python does (the failure kept, the
    old path held); the next cycle is the kernel's again, up to the run's end (the car
    leaves the road)."""
    wild = [[100.0, 0.0, 0.0], [-100.0, 0.0, 0.0], [100.0, 0.0, 0.0]]
    sc = _midlane(
        planner={**LDM, "P": wild, "offset_limit": 3.0, "node_distances": [5.0, 10.0, 137.0]},
        route={"duration": 60.0},
    )  # fmt: skip
    with pytest.MonkeyPatch.context() as patch:
        calls = _counted(patch, "g1_replans")
        fused, python = _pair(sc)
    ldm = fused.planner
    assert len(ldm.failures) > 3 and calls.count(IN_PYTHON) > 3  # type: ignore[attr-defined]
    assert fused.result().end == "left_road"
    _same_state(fused, python)


@settings(max_examples=6, deadline=None)
@given(
    scale=st.floats(0.0, 3.0),
    limit=st.floats(0.2, 2.5),
    period=st.integers(1, 45),
    latency=st.integers(0, 4),
    speed=st.floats(8.0, 35.0),
    piece=st.one_of(st.none(), st.integers(1, 200)),
    model=st.sampled_from(["kinematic", "dynamic"]),
)
def test_the_g1_replans_make_the_per_step_record(
    scale: float, limit: float, period: int, latency: int, speed: float, piece: int | None,
    model: str,
) -> None:
    """Any driver (a scaled P), bound, cycle, camera latency, speed, model, and a run
    stepped in pieces: the g1 path's compiled replans give the per-step record."""
    sc = _midlane(
        planner={**LDM, "P": [[scale * v for v in row] for row in LDM["P"]],
                 "offset_limit": limit, "period": period},
        sensor={"latency_steps": latency}, speed={"value": speed},
        vehicle={"model": model}, route={"duration": 40.0},
    )  # fmt: skip
    with pytest.MonkeyPatch.context() as patch:
        calls = _counted(patch, "g1_replans")
        fused, python = _pair(sc, piece)
    assert calls
    _same_state(fused, python)


def test_a_planner_that_plans_its_own_way_gets_no_compiled_replans() -> None:
    """A subclass that defines any step the kernel stands for (its own fits, offsets
    clipped its own way, its own origin) keeps its replans in Python."""
    from planner.ldm import OWN, LDMPlanner
    from planner.offsets import LinearOffsets

    base = LDMPlanner(LDMParams(), LinearOffsets(np.zeros((3, 3))), 150.0)
    assert base.compiled_replan(150.0) is not None
    for name in OWN:

        def own(self: Any, *args: Any, _name: str = name) -> Any:  # the base's, anew
            return getattr(LDMPlanner, _name)(self, *args)

        mine = type("Mine", (LDMPlanner,), {name: own})
        planner = mine(LDMParams(), LinearOffsets(np.zeros((3, 3))), 150.0)
        assert planner.compiled_replan(150.0) is None, name
    for change in ({"path": "g2"}, {"offset_bound": "lane"}, {"max_lateral_accel": 2.0},
                   {"curvature_source": "corridor"}, {"max_deviation": 0.3}):  # fmt: skip
        planner = LDMPlanner(LDMParams(**change), LinearOffsets(np.zeros((3, 3))), 150.0)
        assert planner.compiled_replan(150.0) is None, change
