"""Importing recorded drives: a mapping file turns a foreign recording into ``ldmsim-drive/1``.

A recording (CSV, Parquet, MATLAB ``.mat`` v5 or v7.3) names its signals its own way. The
**mapping file** (TOML) says, for each ldmsim signal, the source column, its unit and its
sign::

    [drive]
    format = "csv"                       # csv | parquet | mat (default: from the suffix)
    rate = 20.0                          # [Hz] output rate (default 20, the planner's)
    time = { column = "GPS_time", unit = "ms" }
    speed = { column = "VelocityX", unit = "m/s" }
    yaw_rate = { column = "YawRate", unit = "rad/s" }
    lane_left = { column = "LaneEdgePositionLeft", unit = "m" }
    lane_right = { column = "LaneEdgePositionRight", unit = "m" }
    lane_heading = { column = "LaneOrientation", unit = "rad", sign = -1 }
    lane_curvature = { column = "LaneCurvature", unit = "1/m" }
    latitude = { column = "LatPos_abs", unit = "deg" }
    longitude = { column = "LongPos_abs", unit = "deg" }

Positions are ``latitude``/``longitude`` (projected into the map's frame, or a local
transverse Mercator at the first fix when no map is given) or ``x``/``y`` in metres.

**What the import does, in order.** Reads the columns; converts units and signs; sorts
nothing (time must increase); drops *held* positions (a GPS at 20 Hz in a 100 Hz log
repeats each fix: only the first sample of a run of equal positions is a fix) and
interpolates the fixes in time; resamples every signal by time to ``rate``; masks
**lost-lane** samples: a non-finite edge, ``lane_left <= 0`` or ``lane_right >= 0`` (a
camera that reports 0 when it loses the line), or a lane width outside 2.0-6.0 m. Masked
samples keep their row (``lane_valid = false``) and are never used as offsets or
curvatures. Then it checks plausibility and names the column and row: speed above
70 m/s (km/h as m/s, mm/s), |yaw rate| above 2 rad/s (deg/s as rad/s), lane edges beyond
10 m (mm or cm as m), |lane curvature| above 0.05 1/m, latitudes beyond 90 (metres as
degrees); a lane-curvature sign that contradicts the yaw rate, and a lane-heading sign
that contradicts the lateral motion in the lane (the mid-lane moves left in the camera
when the lane points left of the car).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.config.errors import DriveError
from sim.study.mapping import FORMATS, Mapping, Signal

FloatArray = NDArray[np.float64]

MIN_WIDTH, MAX_WIDTH = 2.0, 6.0  # [m] a plausible lane


def _read_table(path: Path, fmt: str, columns: list[str]) -> dict[str, FloatArray]:
    """The named columns of a recording as float arrays."""
    raw: dict[str, Any]
    try:
        if fmt == "csv":
            import pandas as pd

            raw = dict(pd.read_csv(path))
        elif fmt == "parquet":
            import pandas as pd

            raw = dict(pd.read_parquet(path))
        else:
            raw = _read_mat(path)
    except DriveError:
        raise
    except Exception as exc:  # readers raise many kinds for a file of another format
        raise DriveError(
            f"{path}: not a readable {fmt} file ({type(exc).__name__}); check [drive] format"
        ) from None
    out: dict[str, FloatArray] = {}
    for c in columns:
        if c not in raw:
            names = ", ".join(sorted(map(str, raw))[:12])
            has = f"the file has: {names}" if names else "the file has no columns"
            raise DriveError(f"{path}: no column {c!r} ({has})")
        try:
            out[c] = np.asarray(raw[c], dtype=float).ravel()
        except (TypeError, ValueError):
            raise DriveError(f"{path}: column {c!r} is not numeric") from None
    sizes = {v.size for v in out.values()}
    if len(sizes) != 1:
        raise DriveError(f"{path}: the mapped columns have different lengths {sorted(sizes)}")
    return out


def _read_mat(path: Path) -> dict[str, Any]:
    """Variables of a MATLAB file: v5 through scipy, v7.3 (HDF5) through h5py."""
    with path.open("rb") as f:
        head = f.read(128)
    if b"MATLAB 7.3" in head or head.startswith(b"\x89HDF"):
        import h5py

        out: dict[str, Any] = {}
        with h5py.File(path, "r") as h5:
            for k, v in h5.items():
                if isinstance(v, h5py.Dataset):
                    out[k] = np.asarray(v[()])
        return out
    from scipy.io import loadmat

    return {k: v for k, v in loadmat(path).items() if not k.startswith("__")}


MIN_ROWS = 10  # a recording shorter than this is no drive
MAX_SPAN = 86_400.0  # [s] a day: a longer span is a time unit or a typo
MAX_SAMPLES = 20_000_000  # on the output clock: what a day at 200 Hz holds
MAX_GAP = 5.0  # [s] a gap between two samples longer than this is not bridged


#: [m/s] a negative speed down to this is a standing car's sensor noise (read as 0)
STANDSTILL_NOISE = 0.5


def _check_clock(
    src: str, column: str, t: FloatArray, rate: float, say: Callable[[str], None]
) -> None:
    """The time column before any work on it: its span (a day at most: a unit mistake or a
    1e12 typo would resample to terabytes), the output samples it makes, its typical step
    (1 ms to 10 s between samples; else the unit is wrong) and its gaps (none longer than
    ``MAX_GAP``: samples are interpolated across, not invented over minutes)."""
    span = float(t[-1])
    if not np.isfinite(span) or span > MAX_SPAN:
        raise DriveError(
            f"{src}: column {column!r} (time) spans {span:.3g} s, more than a day: check its "
            "unit (ms as s?) and for a typo"
        )
    if span * rate > MAX_SAMPLES:
        raise DriveError(
            f"{src}: {span:.0f} s at {rate:g} Hz is {span * rate:.3g} samples (at most "
            f"{MAX_SAMPLES:.0e}): lower [drive] rate or check column {column!r}'s unit"
        )
    steps = np.diff(t)
    typical = float(np.median(steps))
    if not 1e-3 <= typical <= 10.0:
        raise DriveError(
            f"{src}: column {column!r} (time) steps by {typical:.3g} s between samples "
            "(allowed 1 ms to 10 s): check its unit"
        )
    gap = int(np.argmax(steps))
    if steps[gap] > MAX_GAP:
        raise DriveError(
            f"{src}: column {column!r} (time) jumps {steps[gap]:.1f} s at row {gap + 1} "
            f"(at most {MAX_GAP:g} s are bridged): split the recording there"
        )
    bridged = np.flatnonzero(steps > max(1.0, 10.0 * typical))
    if bridged.size:
        say(
            f"{src}: column {column!r} (time) has {bridged.size} gap(s) of up to "
            f"{steps[gap]:.1f} s (first at row {bridged[0] + 1}), bridged by interpolation"
        )


def _fixes(t: FloatArray, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
    """The samples where a position is new: a held fix repeats the previous values."""
    keep = np.ones(t.size, dtype=bool)
    keep[1:] = (np.diff(a) != 0.0) | (np.diff(b) != 0.0)
    return keep


def _check_range(path: str, name: str, column: str, v: FloatArray, limit: float, hint: str) -> None:
    bad = np.flatnonzero(np.abs(v) > limit)
    if bad.size:
        raise DriveError(
            f"{path}: column {column!r} ({name}) = {v[bad[0]]:g} at row {bad[0]} is beyond "
            f"{limit:g} ({hint})"
        )


def _correlation(a: FloatArray, b: FloatArray) -> float | None:
    """The correlation of ``a`` and ``b`` where both are finite (None: too few, or flat)."""
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 50 or np.std(a[ok]) == 0.0 or np.std(b[ok]) == 0.0:
        return None
    return float(np.corrcoef(a[ok], b[ok])[0, 1])


def _flip(s: Signal) -> str:
    """How to flip a signal's sign in the mapping."""
    return "set sign = -1 in the mapping" if s.factor > 0 else "drop its sign = -1 in the mapping"


def _sign_check(path: str, s: Signal, a: FloatArray, b: FloatArray, what: str) -> None:
    """``a`` and ``b`` should move together; a clear anticorrelation is a flipped sign."""
    r = _correlation(a, b)
    if r is not None and r < -0.3:
        raise DriveError(
            f"{path}: column {s.column!r} has the wrong sign: it contradicts {what} "
            f"(correlation {r:.2f}); {_flip(s)}"
        )


JUMP = 50.0  # [m] a fix this much beyond what the speed covers since the last is a glitch


def _jump_check(
    src: str, sig: dict[str, Signal], t: FloatArray, a: FloatArray, b: FloatArray,
    speed: FloatArray, degrees: bool,
) -> None:  # fmt: skip
    """A GPS fix that jumps further than the car can go since the last one (by its speed,
    twice over, plus ``JUMP`` metres): a glitch, named by row (a 1 km step, a one-row
    spike across a continent)."""
    if degrees:
        north = np.radians(a) * 6_371_000.0
        east = np.radians(b) * 6_371_000.0 * np.cos(np.radians(float(np.median(a))))
    else:
        north, east = a, b
    step = np.hypot(np.diff(north), np.diff(east))
    reach = 2.0 * np.maximum(speed[1:], speed[:-1]) * np.diff(t) + JUMP
    bad = np.flatnonzero(step > reach)
    if bad.size:
        i = int(bad[0])
        what = "latitude/longitude" if degrees else "x/y"
        raise DriveError(
            f"{src}: the position ({what}) jumps {step[i]:.0f} m between two fixes "
            f"{t[i + 1] - t[i]:.2f} s apart (fix {i + 1}; the speed covers "
            f"{reach[i] - JUMP:.0f} m): a GPS glitch; cut or repair it"
        )


def _scale_checks(
    src: str, sig: dict[str, Signal], t: FloatArray, x: FloatArray, y: FloatArray, cols: Any
) -> None:
    """Units that are plausible alone but wrong together: the speed against the distance
    the positions cover (10 s chords), the yaw rate against speed x lane curvature."""
    from sim.config.drive_file import distance_ratio

    ratio = distance_ratio(t, x, y, cols["speed"])
    if ratio is not None and not 0.8 < ratio < 1.25:
        raise DriveError(
            f"{src}: column {sig['speed'].column!r} (speed) covers "
            f"{1 / ratio if ratio > 0.0 else math.inf:.2f} times "
            "the distance the positions do: check its unit"
        )
    r, vk = cols["yaw_rate"], cols["speed"] * cols["lane_curvature"]
    seen = np.asarray(cols.get("lane_valid", np.isfinite(vk)), dtype=bool) & np.isfinite(vk)
    # each against the other, from where each one says the car turns (a unit off by 60 or
    # 1000 hides one side of the two)
    ok = seen & (np.abs(vk) > 0.01)
    if ok.sum() > 100:
        slope = float(np.sum(r[ok] * vk[ok]) / np.sum(vk[ok] ** 2))
        if slope > 0.0 and not 0.5 < slope < 2.0:
            raise DriveError(
                f"{src}: column {sig['yaw_rate'].column!r} (yaw rate) is {slope:.3g} times speed "
                f"x {sig['lane_curvature'].column!r} (lane curvature): check their units"
            )
    turning = seen & (np.abs(r) > 0.02)  # [rad/s] the car turns: the lane bends with it
    if turning.sum() > 100:
        ratio = float(np.median(vk[turning] / r[turning]))
        if ratio > 0.0 and not 0.5 < ratio < 2.0:
            raise DriveError(
                f"{src}: speed x {sig['lane_curvature'].column!r} (lane curvature) is "
                f"{ratio:.3g} times column {sig['yaw_rate'].column!r} (yaw rate) where the car "
                "turns: check their units (1/km as 1/m, deg/s as rad/s?)"
            )
    # the lane heading against the car's lateral motion in the lane (d mid / dt = v psi)
    mid = 0.5 * (cols["lane_left"] + cols["lane_right"])
    lateral, v_psi = np.gradient(mid, t), cols["speed"] * cols["lane_heading"]
    finite = seen & np.isfinite(lateral) & np.isfinite(v_psi)
    for ref, other in ((v_psi, lateral), (lateral, v_psi)):  # from either side, as above
        moving = finite & (np.abs(ref) > 0.05)
        if moving.sum() <= 100:
            continue
        slope = float(np.sum(other[moving] * ref[moving]) / np.sum(ref[moving] ** 2))
        gain = slope if ref is v_psi else (1.0 / slope if slope != 0.0 else math.inf)
        if slope > 0.0 and not 0.3 < gain < 3.0:
            raise DriveError(
                f"{src}: the car's lateral motion in the lane is {gain:.3g} times speed x "
                f"{sig['lane_heading'].column!r} (lane heading): check its unit (deg as rad?)"
            )
    # the track's turning against the yaw rate: a mirrored track (latitude and longitude
    # swapped, or x and y) turns the other way
    agree = _track_turning(t, x, y, r)
    if agree is not None and agree < -0.3:
        raise DriveError(
            f"{src}: the positions turn against column {sig['yaw_rate'].column!r} (yaw "
            f"rate; correlation {agree:.2f}): a mirrored track - latitude and longitude "
            "(or x and y) swapped?"
        )


def _track_turning(t: FloatArray, x: FloatArray, y: FloatArray, r: FloatArray) -> float | None:
    """How the track's turning agrees with the yaw rate ``r`` (a correlation; None: too
    little turning). Headings of 5 s chords (GPS noise averages out), their change against
    the yaw rate integrated over the same 5 s."""
    step = max(1, round(5.0 / float(np.median(np.diff(t)))))
    if t.size <= 6 * step:
        return None
    hx, hy = x[step:] - x[:-step], y[step:] - y[:-step]
    heading = np.unwrap(np.arctan2(hy, hx))
    turn = heading[step:] - heading[:-step]
    yaw_sum = np.concatenate(([0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(t))))
    mid = np.arange(turn.size) + step // 2  # the chords' centres are step apart
    yawed = yaw_sum[mid + step] - yaw_sum[mid]
    fast = (np.hypot(hx, hy)[step:] > 30.0) & (np.hypot(hx, hy)[:-step] > 30.0)
    use = fast & (np.abs(yawed) > 0.05)
    if use.sum() <= 50:
        return None
    return float(np.corrcoef(turn[use], yawed[use])[0, 1])


def import_drive(
    source: str | Path,
    mapping: Mapping,
    output: str | Path,
    net: str | Path | None = None,
    driver: str | None = None,
    say: Callable[[str], None] | None = None,
) -> Path:
    """Convert a recording to an ``ldmsim-drive/1`` file; returns its path. ``say`` hears
    what the import accepted but changed or bridged (a note each)."""
    src, v = _read_recording(Path(source), mapping)
    sig = mapping.signals
    t = v["time"] - v["time"][0]  # from the first sample (GPS time in ms is ~1e12)
    _check_signals(src, sig, v, t, mapping.rate, say or (lambda _: None))
    dt = 1.0 / mapping.rate
    out_t, pa, pb, x, y, frame = _positions(src, sig, v, t, dt, net)
    valid = _lane_valid(src, sig, v, say or (lambda _: None))
    cols, near = _resample(v, t, out_t, x, y, pa, pb, valid)
    _check_motion(src, sig, cols, out_t, x, y, dt)
    return _write_drive(src, mapping, cols, near, output, net, frame, driver)


def _read_recording(path: Path, mapping: Mapping) -> tuple[str, dict[str, FloatArray]]:
    """Reads the mapped columns of a recording in SI units; returns its name and them."""
    if not path.is_file():
        raise DriveError(f"{path}: recording not found")
    by_suffix = {".csv": "csv", ".parquet": "parquet", ".mat": "mat"}
    fmt = mapping.format or by_suffix.get(path.suffix.lower())
    if fmt is None:
        raise DriveError(
            f"{path}: cannot tell the format from the suffix; set [drive] format "
            f"({', '.join(FORMATS)}) in {mapping.source}"
        )
    raw = _read_table(path, fmt, sorted({s.column for s in mapping.signals.values()}))
    v = {k: raw[s.column] * s.factor for k, s in mapping.signals.items()}
    src = str(path)
    rows = int(v["time"].size)
    if rows < MIN_ROWS:
        raise DriveError(
            f"{src}: {rows} row(s); a drive needs at least {MIN_ROWS} samples (a second at 10 Hz)"
        )
    return src, v


def _check_signals(
    src: str, sig: dict[str, Signal], v: dict[str, FloatArray], t: FloatArray, rate: float,
    tell: Callable[[str], None],
) -> None:  # fmt: skip
    """Checks each signal alone (missing values, clock, ranges); reads standstill noise as 0."""
    rows = int(v["time"].size)
    for k in ("time", "speed", "yaw_rate", *(("latitude", "longitude") if "latitude" in v else ())):
        bad = np.flatnonzero(~np.isfinite(v[k]))
        if bad.size:
            raise DriveError(f"{src}: column {sig[k].column!r} ({k}) is missing at row {bad[0]}")
    back = np.flatnonzero(np.diff(t) <= 0.0)
    if back.size:
        raise DriveError(
            f"{src}: column {sig['time'].column!r} (time) does not increase at row {back[0] + 1}"
        )
    _check_clock(src, sig["time"].column, t, rate, tell)
    _check_range(src, "speed", sig["speed"].column, v["speed"], 70.0, "check the unit: m/s?")
    backwards = np.flatnonzero(v["speed"] < -STANDSTILL_NOISE)
    if backwards.size:
        raise DriveError(
            f"{src}: column {sig['speed'].column!r} (speed) is {v['speed'][backwards[0]]:g} m/s "
            f"at row {backwards[0]} ({100 * backwards.size / rows:.0f} % of the rows negative): "
            "a drive goes forward; sign = -1 in the mapping?"
        )
    noise = np.flatnonzero(v["speed"] < 0.0)
    if noise.size:
        tell(
            f"{src}: column {sig['speed'].column!r} (speed) is slightly negative in "
            f"{noise.size} row(s) (down to {v['speed'].min():.3g} m/s, first at row "
            f"{noise[0]}): read as 0 (standstill noise)"
        )
        v["speed"] = np.maximum(v["speed"], 0.0)
    _check_range(src, "yaw rate", sig["yaw_rate"].column, v["yaw_rate"], 2.0, "deg/s as rad/s?")
    curving = np.abs(np.nan_to_num(v["lane_curvature"])) > 2e-3  # [1/m] a bend of R < 500 m
    moving = v["speed"] > 5.0
    if np.all(v["yaw_rate"] == 0.0) and np.mean(curving & moving) > 0.05:
        tell(
            f"{src}: column {sig['yaw_rate'].column!r} (yaw rate) is 0 throughout while the "
            f"lane curves ({100 * np.mean(curving & moving):.0f} % of the rows beyond 2e-3 1/m "
            "at speed): a signal not recorded? The calibration reads the car's turning from it"
        )
    for k in ("lane_left", "lane_right"):
        finite = np.where(np.isfinite(v[k]), v[k], 0.0)
        _check_range(src, k, sig[k].column, finite, 10.0, "mm or cm as m?")
    curv = np.where(np.isfinite(v["lane_curvature"]), v["lane_curvature"], 0.0)
    _check_range(src, "lane curvature", sig["lane_curvature"].column, curv, 0.05, "1/km as 1/m?")
    head = np.where(np.isfinite(v["lane_heading"]), v["lane_heading"], 0.0)
    _check_range(src, "lane heading", sig["lane_heading"].column, head, 0.5, "deg as rad?")
    if "latitude" in v:
        _check_range(src, "latitude", sig["latitude"].column, v["latitude"], 90.0, "metres?")
        _check_range(src, "longitude", sig["longitude"].column, v["longitude"], 180.0, "metres?")


def _positions(
    src: str, sig: dict[str, Signal], v: dict[str, FloatArray], t: FloatArray, dt: float,
    net: str | Path | None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, str | None]:  # fmt: skip
    """The output clock, the fixes on it (lat/lon or x/y), x, y in the map's frame, its name."""
    a, b = (v["latitude"], v["longitude"]) if "latitude" in v else (v["x"], v["y"])
    fix = _fixes(t, a, b)
    if fix.sum() < 2:
        raise DriveError(f"{src}: fewer than two distinct positions")
    _jump_check(src, sig, t[fix], a[fix], b[fix], v["speed"][fix], "latitude" in v)
    # the output clock and every signal on it
    out_t = np.arange(0.0, t[-1] + 1e-9, dt)
    pa, pb = np.interp(out_t, t[fix], a[fix]), np.interp(out_t, t[fix], b[fix])
    if "latitude" in v:
        x, y, frame = _project(pa, pb, net)
        return out_t, pa, pb, x, y, frame
    return out_t, pa, pb, pa, pb, None


def _lane_valid(
    src: str, sig: dict[str, Signal], v: dict[str, FloatArray], tell: Callable[[str], None]
) -> NDArray[np.bool_]:
    """The samples where the lane camera sees a plausible lane (checked: its sides, some;
    a lane mostly too narrow or too wide to be one is said: a unit, most likely)."""
    left, right = v["lane_left"], v["lane_right"]
    width = left - right
    seen = np.isfinite(left) & np.isfinite(right) & np.isfinite(v["lane_heading"])
    seen = seen & np.isfinite(v["lane_curvature"]) & (left > 0.0) & (right < 0.0)
    valid = seen & (width >= MIN_WIDTH) & (width <= MAX_WIDTH)
    for k, side, wrong in (("lane_left", "left", v["lane_left"] < 0.0),
                           ("lane_right", "right", v["lane_right"] > 0.0)):  # fmt: skip
        if np.mean(wrong) > 0.5:
            raise DriveError(
                f"{src}: column {sig[k].column!r} ({k}) is on the wrong side of the car in "
                f"{100 * np.mean(wrong):.0f} % of the rows: the {side} edge is "
                f"{'positive' if side == 'left' else 'negative'} (+ left); sign = -1?"
            )
    if not valid.any():
        sides = np.isfinite(width) & (left > 0.0) & (right < 0.0)
        if sides.any():
            w = float(np.median(width[sides]))
            raise DriveError(
                f"{src}: the lane between columns {sig['lane_left'].column!r} and "
                f"{sig['lane_right'].column!r} is {w:.3g} m wide (median; allowed "
                f"{MIN_WIDTH:g}-{MAX_WIDTH:g} m): check their unit "
                f"(declared {sig['lane_left'].unit!r})"
            )
        raise DriveError(f"{src}: the lane camera never sees a lane (every sample masked)")
    sides = np.isfinite(width) & (left > 0.0) & (right < 0.0)
    if valid.sum() < 0.5 * sides.sum():
        w = float(np.median(width[sides]))
        tell(
            f"{src}: the lane between columns {sig['lane_left'].column!r} and "
            f"{sig['lane_right'].column!r} is {w:.3g} m wide (median of the samples with both "
            f"edges; allowed {MIN_WIDTH:g}-{MAX_WIDTH:g} m): a lane in only "
            f"{100 * valid.sum() / sides.sum():.0f} % of them; check their unit "
            f"(declared {sig['lane_left'].unit!r})"
        )
    return valid


def _resample(
    v: dict[str, FloatArray], t: FloatArray, out_t: FloatArray, x: FloatArray, y: FloatArray,
    pa: FloatArray, pb: FloatArray, valid: NDArray[np.bool_],
) -> tuple[dict[str, Any], NDArray[np.bool_]]:  # fmt: skip
    """Every signal on the output clock (lane signals NaN where masked) and the lane's mask."""
    # a sample on the output clock is valid where every source sample around it is
    near = np.interp(out_t, t, valid.astype(float)) > 1.0 - 1e-9
    cols: dict[str, Any] = {"t": out_t, "x": x, "y": y}
    cols["speed"] = np.interp(out_t, t, v["speed"])
    cols["yaw_rate"] = np.interp(out_t, t, v["yaw_rate"])
    for k in ("lane_left", "lane_right", "lane_heading", "lane_curvature"):
        good = np.where(valid, v[k], 0.0)
        cols[k] = np.where(near, np.interp(out_t, t[valid], good[valid]), np.nan)
    if "latitude" in v:
        cols["lat"], cols["lon"] = pa, pb
    return cols, near


def _check_motion(
    src: str, sig: dict[str, Signal], cols: dict[str, Any], out_t: FloatArray, x: FloatArray,
    y: FloatArray, dt: float,
) -> None:  # fmt: skip
    """Checks the camera's signs and the units against the car's own motion."""
    kappa_v = cols["lane_curvature"] * cols["speed"]
    against = _correlation(kappa_v, cols["yaw_rate"])
    track = _track_turning(out_t, x, y, cols["yaw_rate"])
    if against is not None and against < -0.3 and track is not None and track < -0.3:
        # the lane and the track turn one way, the yaw rate the other: the yaw rate is wrong
        raise DriveError(
            f"{src}: column {sig['yaw_rate'].column!r} (yaw rate) has the wrong sign: it "
            f"contradicts both the lane curvature (correlation {against:.2f}) and the "
            f"positions' turning ({track:.2f}); {_flip(sig['yaw_rate'])}"
        )
    _sign_check(src, sig["lane_curvature"], kappa_v, cols["yaw_rate"], "the yaw rate")
    mid = 0.5 * (cols["lane_left"] + cols["lane_right"])
    lateral, v_psi = np.gradient(mid, dt), cols["speed"] * cols["lane_heading"]
    _sign_check(src, sig["lane_heading"], lateral, v_psi, "the lateral motion in the lane")
    _scale_checks(src, sig, out_t, x, y, cols)


def _write_drive(
    src: str, mapping: Mapping, cols: dict[str, Any], near: NDArray[np.bool_],
    output: str | Path, net: str | Path | None, frame: str | None, driver: str | None,
) -> Path:  # fmt: skip
    """Masks the lost-lane samples (0, ``lane_valid``), checks the columns and writes them."""
    from sim.config import drive_file

    if not near.any():
        raise DriveError(f"{src}: the lane camera never sees a lane (every resampled sample)")
    cols["lane_valid"] = near
    for k in ("lane_left", "lane_right", "lane_heading", "lane_curvature"):
        cols[k] = np.where(near, cols[k], 0.0)  # masked samples: 0, flagged by lane_valid
    meta = {"source": src, "mapping": mapping.source}
    if net is not None:
        meta["map"] = str(Path(net).resolve())  # found from wherever the drive is used
    if frame is not None:
        meta["projection"] = frame
    if driver:
        meta["driver"] = driver
    numeric = {k: np.asarray(c, dtype=float) for k, c in cols.items()}
    drive_file.check_columns(numeric, f"{src} (as the drive's columns)")  # before writing
    return drive_file.write(output, cols, meta)


def _map_frame(net: Path) -> tuple[str, tuple[float, float]]:
    """The projection and net offset of a net's metadata file, checked."""
    from sim.config import map_meta

    try:
        meta = map_meta.load(net)
        assert meta is not None  # the caller saw the file
        return map_meta.frame(meta, map_meta.meta_path(net))
    except map_meta.MapMetaError as exc:
        raise DriveError(str(exc)) from None


def _is_metric(projection: str) -> bool:
    """Whether a PROJ definition is a planar frame whose axes are in metres."""
    import pyproj

    crs = pyproj.CRS.from_user_input(projection)
    return bool(crs.is_projected) and all(
        a.unit_name in ("metre", "meter") for a in crs.axis_info
    )


#: [m] how far from a net's area a drive may lie and still be on that map
NET_MARGIN = 1000.0


def _check_on_net(net: Path, meta_path: Path, x: FloatArray, y: FloatArray) -> None:
    """The drive placed by the map's projection and offset must reach the net's area (its
    ``convBoundary``): a wrong offset or projection puts it kilometres away, where every
    later check would blame the recording."""
    import re

    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise DriveError(
            f"{meta_path}: its 'projection' and 'net_offset' place the drive at non-finite "
            "coordinates: check them"
        )
    with net.open("rb") as f:
        head = f.read(1 << 16).decode("utf-8", errors="replace")
    m = re.search(r'convBoundary="([^"]+)"', head)
    try:
        x0, y0, x1, y1 = (float(v) for v in m.group(1).split(",")) if m else (math.nan,) * 4
    except ValueError:
        return
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
        return  # a net without a boundary: nothing to compare with
    gap = np.hypot(np.maximum(np.maximum(x0 - x, x - x1), 0.0),
                   np.maximum(np.maximum(y0 - y, y - y1), 0.0))  # fmt: skip
    if float(gap.min()) > NET_MARGIN:
        raise DriveError(
            f"{meta_path}: its 'projection' and 'net_offset' place the drive "
            f"{float(gap.min()) / 1000.0:.3g} km from the net's area "
            f"[{x0:g}, {y0:g}, {x1:g}, {y1:g}] m (allowed: within {NET_MARGIN / 1000.0:g} km): "
            "check them, or --map"
        )


def _project(
    lat: FloatArray, lon: FloatArray, net: str | Path | None
) -> tuple[FloatArray, FloatArray, str]:
    """Latitude/longitude to the map's frame (its metadata's projection, or the net's
    location), or to a transverse Mercator centred on the first fix."""

    from sim.config.map_meta import meta_path as meta_path_of
    from sim.world.geo import LocalFrame

    if net is not None:
        n = Path(net)
        if n.is_dir():
            raise DriveError(f"{n}: --map: is a folder; name its .net.xml")
        if not n.is_file():
            raise DriveError(f"{n}: --map: net file not found")
        meta_path = meta_path_of(n)
        if meta_path.is_file():
            projection, (ox, oy) = _map_frame(n)
            try:
                metric = _is_metric(projection)
                x, y = LocalFrame(projection).to_xy(lat, lon)
            except Exception as exc:  # pyproj raises its own errors for a bad definition
                raise DriveError(
                    f"{meta_path}: 'projection' is not a usable projection ({type(exc).__name__})"
                ) from None
            if not metric:
                raise DriveError(
                    f"{meta_path}: 'projection' {projection!r} is not a planar frame in metres "
                    "(allowed: a projected CRS, e.g. +proj=tmerc or UTM)"
                )
            with np.errstate(over="ignore", invalid="ignore"):  # said by the check below
                x, y = x + ox, y + oy
            _check_on_net(n, meta_path, x, y)
            return x, y, projection
        import sumolib

        try:
            sumo_net = sumolib.net.readNet(str(n))
            xy = np.array(
                [sumo_net.convertLonLat2XY(o, a) for a, o in zip(lat, lon, strict=True)]
            )
        except Exception as exc:  # sumolib raises anything from xml.sax to KeyError
            raise DriveError(
                f"{n}: --map: not a readable SUMO net with a location ({type(exc).__name__})"
            ) from None
        return xy[:, 0], xy[:, 1], "net"
    proj = (
        f"+proj=tmerc +lat_0={lat[0]:.7f} +lon_0={lon[0]:.7f} +k=1 +x_0=0 +y_0=0 "
        "+ellps=WGS84 +units=m +no_defs"
    )
    x, y = LocalFrame(proj).to_xy(lat, lon)
    return x, y, proj
