"""An OpenDRIVE file checked before netconvert reads it: netconvert drops what it cannot
use without a word, or spins for minutes on a typo. Each refusal is a ``MapError``
naming the file, the road, the element and the value."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from sim.config.errors import MapError

#: [m] a lane width this little below zero is zero (a surveyed road's rounding: -1.8 mm);
#: netconvert takes the lane as it is
WIDTH_TOLERANCE = 0.01
#: [m] netconvert's ``--opendrive.min-width``: a driving lane narrower than this all along
#: its section is opened to emergency vehicles only (no car drives it)
NETCONVERT_MIN_WIDTH = 1.8
MAX_ROAD_LENGTH = 1e6  # [m] one OpenDRIVE road (or geometry) longer than 1000 km is a typo
MAX_COORDINATE = 2e7  # [m] farther than half the Earth's circumference from the origin


def check_xodr(src: Path) -> list[str]:
    """An OpenDRIVE file's geometry before netconvert reads it (it drops what it cannot
    use without a word: a NaN ``s`` lost an arc and a straight road was reported): every
    planView geometry's ``s``, ``x``, ``y``, ``hdg`` and ``length`` finite, the length
    positive and the heading within a few turns; every lane width polynomial finite and
    not negative over its road. A ``MapError`` names the road, the element and the value.
    Returns notes: driving lanes netconvert will not give to cars (narrower than
    ``NETCONVERT_MIN_WIDTH`` all along a section), with their road, lane and width."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(src).getroot()
    except ET.ParseError as exc:
        raise MapError(f"{src}: not XML ({exc})") from None
    notes: list[str] = []
    for road in root.iter("road"):
        rid = road.get("id", "?")
        try:
            length = float(road.get("length", "nan"))
        except ValueError:
            length = math.nan
        if not (math.isfinite(length) and 0.0 < length <= MAX_ROAD_LENGTH):
            raise MapError(
                f"{src}: road {rid!r} length={road.get('length')!r}: a positive number of "
                f"metres up to {MAX_ROAD_LENGTH:g}"
            )
        for g in road.iter("geometry"):
            for key in ("s", "x", "y", "hdg", "length"):
                text = g.get(key, "0")
                try:
                    value = float(text)
                except ValueError:
                    value = math.nan
                if not math.isfinite(value):
                    raise MapError(f"{src}: road {rid!r} geometry {key}={text!r}: a finite number")
                if key == "length" and not 0.0 < value <= MAX_ROAD_LENGTH:
                    raise MapError(
                        f"{src}: road {rid!r} geometry length={text!r}: above 0 and up to "
                        f"{MAX_ROAD_LENGTH:g} m"
                    )
                if key in ("x", "y") and abs(value) > MAX_COORDINATE:
                    raise MapError(
                        f"{src}: road {rid!r} geometry {key}={text!r}: beyond "
                        f"{MAX_COORDINATE:g} m from the origin (a unit or a typo?)"
                    )
                if key == "hdg" and abs(value) > 100.0:
                    raise MapError(
                        f"{src}: road {rid!r} geometry hdg={text!r} rad: more than 16 turns "
                        "(a heading in degrees, or a typo?)"
                    )
            _check_xodr_extent(src, rid, g, length)
        notes += _check_xodr_widths(src, rid, road, length)
    return notes


def _floats(src: Path, rid: str, el: Any, keys: tuple[str, ...], what: str) -> list[float]:
    try:
        values = [float(el.get(k, "0")) for k in keys]
    except ValueError:
        values = [math.nan]
    if not all(map(math.isfinite, values)):
        raise MapError(f"{src}: road {rid!r} {what} {dict(el.attrib)}: finite numbers")
    return values


def _check_xodr_widths(src: Path, rid: str, road: Any, length: float) -> list[str]:
    """Every lane width polynomial finite and not negative where it applies: from its
    ``sOffset`` to the next width record of its lane, within its lane section (to the next
    section's ``s``, or the road's end). A lane opening from 0 m (a merge or an exit) is a
    cubic that turns down after its section ends; beyond there it does not apply. Returns
    a note for each driving lane narrower than ``NETCONVERT_MIN_WIDTH`` all along its
    section (not one of 0 m: a placeholder)."""
    notes: list[str] = []
    sections = list(road.iter("laneSection"))
    starts = [_floats(src, rid, sec, ("s",), "laneSection")[0] for sec in sections]
    for i, sec in enumerate(sections):
        sec_len = (starts[i + 1] if i + 1 < len(sections) else length) - starts[i]
        for lane in sec.iter("lane"):
            widths = list(lane.findall("width"))
            offs = [_floats(src, rid, w, ("sOffset",), "lane width")[0] for w in widths]
            most = 0.0
            for j, w in enumerate(widths):
                a, b, c, d = _floats(src, rid, w, ("a", "b", "c", "d"), "lane width")
                end = offs[j + 1] if j + 1 < len(widths) else sec_len
                span = max(min(end, sec_len) - offs[j], 0.0)
                us = (span * k / 49 for k in range(50))
                values = [a + u * (b + u * (c + u * d)) for u in us]
                least = min(values)
                most = max(most, *values)
                if least < -WIDTH_TOLERANCE:  # a lane opening from 0 m, a survey's rounding
                    raise MapError(
                        f"{src}: road {rid!r} lane {lane.get('id', '?')} width "
                        f"{dict(w.attrib)} goes negative ({least:.4g} m; allowed down to "
                        f"-{WIDTH_TOLERANCE:g} m, read as 0) within its section "
                        f"at s = {starts[i] + offs[j]:g}-{starts[i] + offs[j] + span:g} m"
                    )
            if lane.get("type") == "driving" and WIDTH_TOLERANCE < most < NETCONVERT_MIN_WIDTH:
                notes.append(
                    f"{src}: road {rid!r} lane {lane.get('id', '?')} (driving) is at most "
                    f"{most:.3g} m wide at s = {starts[i]:g}-{starts[i] + sec_len:g} m: "
                    f"netconvert gives a lane under {NETCONVERT_MIN_WIDTH:g} m "
                    "(--opendrive.min-width) to emergency vehicles only, so no car drives it"
                )
    return notes


MAX_XODR_CURVATURE = 1.0  # [1/m] a radius under 1 m is no road (a car turns on 4-6 m)
MAX_GEOMETRY_TURNS = 2.0  # one geometry element turning more is a typo (a roundabout: 1)


def _check_xodr_extent(src: Path, rid: str, g: Any, length: float) -> None:
    """One planView geometry within its road: ``s`` from 0, ``s + length`` not past the
    road's length, its curvature a road's and its turning a few turns at most (netconvert
    spun for minutes on an arc of 80,000 turns)."""
    s, glen = float(g.get("s", "0")), float(g.get("length", "0"))
    tol = 1e-3 + 1e-6 * length  # [m] rounding in the file
    if not -tol <= s <= length + tol:
        raise MapError(
            f"{src}: road {rid!r} geometry s={g.get('s')!r}: outside the road's "
            f"[0, {length:g}] m"
        )
    if s + glen > length + tol:
        raise MapError(
            f"{src}: road {rid!r} geometry at s={s:g} with length={g.get('length')!r} runs "
            f"to {s + glen:g} m, past the road's length {length:g} m"
        )
    peak = 0.0
    for shape in g:
        for key in ("curvature", "curvStart", "curvEnd"):
            if key not in shape.attrib:
                continue
            text = shape.get(key, "0")
            try:
                k = float(text)
            except ValueError:
                k = math.nan
            if not (math.isfinite(k) and abs(k) <= MAX_XODR_CURVATURE):
                raise MapError(
                    f"{src}: road {rid!r} geometry at s={s:g} {shape.tag} {key}={text!r}: "
                    f"allowed a number within ±{MAX_XODR_CURVATURE:g} 1/m (a radius of 1 m "
                    "or more)"
                )
            peak = max(peak, abs(k))
    if peak * glen > 2.0 * math.pi * MAX_GEOMETRY_TURNS:
        raise MapError(
            f"{src}: road {rid!r} geometry at s={s:g} turns {peak * glen / (2.0 * math.pi):.0f} "
            f"times (length {glen:g} m at up to {peak:g} 1/m; allowed "
            f"{MAX_GEOMETRY_TURNS:g} turns): a typo in its length or curvature?"
        )
