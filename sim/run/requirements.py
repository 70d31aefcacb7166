"""Requirements' robustness over a run: ldmsim's own evaluator of the discrete-time STL of
:mod:`sim.config.stl` (numpy and scipy; rtamt is only the tests' cross-check).

**The quantitative semantics** are rtamt's (0.4.10, discrete time, offline), at every
sample ``t`` of a trace of ``n`` samples, ``dt`` apart (a bound ``[a:b]`` in seconds is
``[a/dt : b/dt]`` samples):

- ``x >= c``, ``x > c``: ``x - c``; ``x <= c``, ``x < c``: ``c - x``; ``x == c``:
  ``-|x - c|``; ``not f``: ``-f``; ``and``: min; ``or``: max; ``f -> g``: ``max(-f, g)``;
- ``always[a:b] f`` at ``t``: the least ``f`` over ``[t+a, t+b]`` cut to the trace
  (``+inf`` where nothing is left of it, past the trace's end); ``eventually``: the
  greatest (``-inf`` where empty). Unbounded: over ``[t, n-1]``;
- ``historically[a:b] f``: the least over ``[t-b, t-a]`` cut to the trace (``+inf`` where
  empty, before its start); ``once``: the greatest (``-inf``). Unbounded: ``[0, t]``;
- ``f until[a:b] g``: the greatest over ``t'`` in ``[t+a, t+b]`` (cut to the trace) of
  ``min(g(t'), min f over [t, t'))``; ``f since[a:b] g``: the greatest over ``t'`` in
  ``[t-b, t-a]`` of ``min(g(t'), min f over (t', t])``; unbounded: every ``t' >= t``
  (``<= t``).

A bound longer than the run is cut to it (the windows above). A requirement's
**robustness** is its value at the first sample; it is **satisfied** when that is >= 0.
Where it is infinite (every window it looks at lies past the run's end), it is left out
and the requirement is marked ``vacuous`` (satisfied for ``+inf``, not for ``-inf``).
Its **first violation** is the first time [s] where it fails: for ``always f`` the first
sample where ``f`` is negative, for any other formula 0 if its robustness is negative. A
trace of one sample is a run of one step: every window is that sample (or empty).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.config.stl import Arith, Cmp, Formula, Logic, Num, Sig, Temporal

FloatArray = NDArray[np.float64]


def signal(name: str, result: Any, road: Any, cor: Any) -> FloatArray:
    """The per-step series ``name`` of :data:`sim.config.catalog.SIGNALS`."""
    dt = result.dt
    n = result.t.size

    def rate(v: FloatArray) -> FloatArray:
        return np.gradient(v, dt) if n > 1 else np.zeros(n)

    table: dict[str, Any] = {
        "t": lambda: result.t,
        "lateral_offset": lambda: result.d,
        "border_distance": lambda: cor.border_distance,
        "road_edge_distance": lambda: cor.right_margin,
        "centre_line_distance": lambda: cor.left_margin,
        "lateral_accel": result.a_lat,
        "lateral_jerk": lambda: rate(result.a_lat()),
        "speed": lambda: result.v,
        "steer": lambda: result.steer,
        "steer_rate": lambda: rate(result.steer),
        "yaw_rate": lambda: result.yaw_rate,
        "curvature": lambda: road.curvature_at(result.s),
        "planned_border_distance": lambda: cor.planned_margin,
        "grip": result.grip_demand,
        "tracking_error": lambda: result.tracking_error,
    }
    return np.asarray(table[name](), dtype=float)


def _future(v: FloatArray, lo: int, hi: int | None, least: bool) -> FloatArray:
    """min (``least``) or max of ``v`` over ``[t+lo, t+hi]`` cut to the trace."""
    n = v.size
    empty = math.inf if least else -math.inf
    pick = np.minimum if least else np.maximum
    if hi is None:  # to the end
        suffix = pick.accumulate(v[::-1])[::-1]
        out = np.full(n, empty)
        if lo < n:
            out[: n - lo] = suffix[lo:]
        return out
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    w = hi - lo + 1
    pad = np.concatenate([v, np.full(w, empty)])
    filt = minimum_filter1d if least else maximum_filter1d
    g = filt(pad, size=w, origin=-(w // 2), mode="constant", cval=empty)  # g[i]: [i, i+w)
    out = np.full(n, empty)
    if lo < n:
        out[: n - lo] = g[lo:n]
    return out


def _past(v: FloatArray, lo: int, hi: int | None, least: bool) -> FloatArray:
    """min (``least``) or max of ``v`` over ``[t-hi, t-lo]`` cut to the trace: the future's
    window on the reversed trace."""
    return _future(v[::-1], lo, hi, least)[::-1]


def _until(f: FloatArray, g: FloatArray, lo: int, hi: int | None) -> FloatArray:
    n = f.size
    if hi is None and lo == 0:  # out[t] = max(g[t], min(f[t], out[t+1]))
        out = np.empty(n)
        nxt = -math.inf
        for t in range(n - 1, -1, -1):
            nxt = max(g[t], min(f[t], nxt))
            out[t] = nxt
        return out
    last = n - 1 if hi is None else hi
    best = np.full(n, -math.inf)
    run = np.full(n, math.inf)  # min f over [t, t+k)
    for k in range(0, min(last, n - 1) + 1):
        if k > 0:
            shifted = np.full(n, math.inf)
            shifted[: n - k + 1] = f[k - 1 :]
            run = np.minimum(run, shifted)
        if k >= lo:
            cand = np.full(n, -math.inf)
            cand[: n - k] = np.minimum(g[k:], run[: n - k])
            best = np.maximum(best, cand)
    return best


def _since(f: FloatArray, g: FloatArray, lo: int, hi: int | None) -> FloatArray:
    """``f since[lo, hi] g``: ``until`` on the reversed traces."""
    return _until(f[::-1], g[::-1], lo, hi)[::-1]


def robustness(f: Formula, sig: dict[str, FloatArray], dt: float, n: int) -> FloatArray:
    """The formula's robustness at every sample (the module docstring's semantics)."""
    if isinstance(f, Num):
        return np.full(n, f.value)
    if isinstance(f, Sig):
        return sig[f.name]
    if isinstance(f, Arith):
        a = [robustness(x, sig, dt, n) for x in f.args]
        if f.op == "+":
            return a[0] + a[1]
        if f.op == "-":
            return a[0] - a[1]
        if f.op == "*":
            return a[0] * a[1]
        return np.abs(a[0]) if f.op == "abs" else -a[0]
    if isinstance(f, Cmp):
        left, right = robustness(f.left, sig, dt, n), robustness(f.right, sig, dt, n)
        if f.op in (">", ">="):
            return left - right
        if f.op in ("<", "<="):
            return right - left
        return -np.abs(left - right)
    if isinstance(f, Logic):
        a = [robustness(x, sig, dt, n) for x in f.args]
        if f.op == "not":
            return -a[0]
        if f.op == "and":
            return np.minimum(a[0], a[1])
        if f.op == "or":
            return np.maximum(a[0], a[1])
        return np.maximum(-a[0], a[1])
    assert isinstance(f, Temporal)
    lo, hi = (0, None) if f.bound is None else (round(f.bound[0] / dt), round(f.bound[1] / dt))
    lo = min(lo, n)  # a window past the trace is cut to it (no array of the bound's size)
    hi = None if hi is None else min(hi, max(n - 1, lo))
    a = [robustness(x, sig, dt, n) for x in f.args]
    if f.op in ("always", "eventually"):
        return _future(a[0], lo, hi, f.op == "always")
    if f.op in ("historically", "once"):
        return _past(a[0], lo, hi, f.op == "historically")
    if f.op == "until":
        return _until(a[0], a[1], lo, hi)
    return _since(a[0], a[1], lo, hi)


def evaluate(
    formulas: dict[str, Formula], result: Any, road: Any, cor: Any
) -> tuple[dict[str, dict[str, Any]], dict[str, FloatArray]]:
    """Each requirement's ``robustness``, ``satisfied`` and ``first_violation_s`` (where
    violated), and the signals they named (for ``timeseries.parquet``)."""
    from sim.config.stl import signals_of

    n, dt = result.t.size, result.dt
    names = sorted(set().union(*(signals_of(f) for f in formulas.values())))
    sig = {name: signal(name, result, road, cor) for name in names}
    out: dict[str, dict[str, Any]] = {}
    for name, f in formulas.items():
        body = f.args[0] if isinstance(f, Temporal) and f.op == "always" and f.bound is None \
            else None  # fmt: skip
        values = robustness(f, sig, dt, n)
        rob = float(values[0]) if n else math.inf
        entry: dict[str, Any] = {"satisfied": bool(rob >= 0.0)}
        if math.isfinite(rob):
            entry["robustness"] = rob
        else:  # a window past the run's end: true (always) or false (eventually) of nothing
            entry["vacuous"] = True
        if rob < 0.0:
            if body is not None:
                inner = robustness(body, sig, dt, n)
                entry["first_violation_s"] = float(result.t[int(np.argmax(inner < 0.0))])
            else:
                entry["first_violation_s"] = float(result.t[0])
        out[name] = entry
    return out, sig
