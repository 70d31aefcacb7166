"""Writing an alignment as an OpenDRIVE 1.4 road network.

The reference line becomes a chain of roads of about ``edge_length`` metres (netconvert
turns each road into one edge per driving direction). Each road has one driving lane on
each side of the reference line: lane -1 (right of the reference line, driven in the
direction of increasing station, right-hand traffic) and lane 1 (left, driven the other
way). The map's projection is written into ``<geoReference>`` so the net carries it.
"""

from __future__ import annotations

import typing
from typing import Literal
from xml.sax.saxutils import escape as _escape

from sim.world.alignment import Alignment, Element


def escape(text: str) -> str:
    """Text for an XML attribute in double quotes: ``& < >``, the quote and the line
    breaks as references; control characters XML cannot hold at all dropped (a map named
    after its folder may hold any of them)."""
    kept = "".join(c for c in text if c >= " " or c in "\t\n\r")
    return _escape(kept, {'"': "&quot;", "\n": "&#10;", "\r": "&#13;", "\t": "&#9;"})


def road_id(k: int) -> str:
    """OpenDRIVE id of the ``k``-th road (0-based) of a map."""
    return f"r{k}"


def split_stations(length: float, edge_length: float) -> list[float]:
    """Stations of the road boundaries: equal roads of about ``edge_length`` metres, the
    last boundary the road's own length to the bit (``length * n / n`` can round past it).

    >>> split_stations(3468.2402994681347, 500.0)[-1] == 3468.2402994681347
    True
    """
    count = max(1, round(length / edge_length))
    return [length * k / count for k in range(count)] + [length]


def _geometry(e: Element, s0: float) -> str:
    head = (
        f'<geometry s="{e.s - s0:.12g}" x="{e.x:.12g}" y="{e.y:.12g}" '
        f'hdg="{e.hdg:.15g}" length="{e.length:.12g}">'
    )
    if e.kind == "line":
        body = "<line/>"
    elif e.kind == "arc":
        body = f'<arc curvature="{e.curv_start:.15g}"/>'
    else:
        body = f'<spiral curvStart="{e.curv_start:.15g}" curvEnd="{e.curv_end:.15g}"/>'
    return f"      {head}{body}</geometry>"


#: lanes that begin and end along a road (``[map] lane_pattern``): see :func:`lane_counts`
LanePattern = Literal["none", "2+1", "climbing", "drop"]
LANE_PATTERNS: tuple[str, ...] = typing.get_args(LanePattern)


def lane_counts(pattern: str, lanes: int, n_roads: int) -> list[tuple[int, int]]:
    """Driving lanes (forward, backward) on each of ``n_roads`` road pieces (edges).

    ``none``: ``lanes`` each way throughout. ``2+1``: an extra forward lane on every other
    piece from the second, an extra backward lane on the pieces between (a 2+1 road: the
    overtaking lane alternates, the outer lane of each direction splitting and merging
    every piece). ``climbing``: an extra forward lane on the middle third of the pieces.
    ``drop``: an extra forward lane on the first half, dropped for the second. The extra
    lane is the outer one (the right of its direction: it begins and ends beside the lane
    that goes on), at full width from its piece's start to its end.
    """
    if pattern not in LANE_PATTERNS:
        raise ValueError(f"lane_pattern {pattern!r} is not one of {list(LANE_PATTERNS)}")
    third = n_roads // 3
    extra = {  # the pieces with an extra forward lane
        "none": range(0),
        "2+1": range(1, n_roads - 1, 2),
        "climbing": range(third, max(2 * third, third + 1)),
        "drop": range(max(n_roads // 2, 1)),
    }[pattern]
    back = range(2, n_roads - 1, 2) if pattern == "2+1" else range(0)
    return [(lanes + (k in extra), lanes + (k in back)) for k in range(n_roads)]


def to_xodr(
    alignment: Alignment,
    lane_width: float,
    edge_length: float,
    speed_limit: float = 90.0,
    lanes: int = 1,
    pattern: str = "none",
) -> str:
    """The OpenDRIVE text of the alignment with ``lanes`` driving lanes per direction, and
    more where ``pattern`` adds one (:func:`lane_counts`)."""
    bounds = split_stations(alignment.length, edge_length)
    n_roads = len(bounds) - 1
    counts = lane_counts(pattern, lanes, n_roads)
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<OpenDRIVE>",
        f'  <header revMajor="1" revMinor="4" name="{escape(alignment.name)}" version="1">',
        f"    <geoReference><![CDATA[{alignment.projection}]]></geoReference>",
        "  </header>",
    ]
    for k in range(n_roads):
        a, b = bounds[k], bounds[k + 1]
        part = alignment.slice(a, b, alignment.name)
        link = ["    <link>"]
        if k > 0:
            link.append(
                f'      <predecessor elementType="road" elementId="{road_id(k - 1)}" '
                'contactPoint="end"/>'
            )
        if k < n_roads - 1:
            link.append(
                f'      <successor elementType="road" elementId="{road_id(k + 1)}" '
                'contactPoint="start"/>'
            )
        link.append("    </link>")

        fwd, bwd = counts[k]

        def linked(lane_id: int, j: int) -> bool:
            """Whether lane ``lane_id`` exists on piece ``j`` (right: forward, left: back)."""
            if not 0 <= j < n_roads:
                return False
            return abs(lane_id) <= (counts[j][0] if lane_id < 0 else counts[j][1])

        def lane(lane_id: int, k: int = k, fwd: int = fwd, bwd: int = bwd) -> str:
            pred = f'<predecessor id="{lane_id}"/>' if linked(lane_id, k - 1) else ""
            succ = f'<successor id="{lane_id}"/>' if linked(lane_id, k + 1) else ""
            outer = fwd if lane_id < 0 else bwd
            mark = "solid" if abs(lane_id) == outer else "broken"  # outer edge: solid
            return (
                f'          <lane id="{lane_id}" type="driving" level="false">'
                f"<link>{pred}{succ}</link>"
                f'<width sOffset="0" a="{lane_width:.6g}" b="0" c="0" d="0"/>'
                f'<roadMark sOffset="0" type="{mark}" weight="standard" width="0.12"/>'
                f'<speed sOffset="0" max="{speed_limit:.6g}" unit="km/h"/>'
                "</lane>"
            )

        left = "\n".join(lane(i) for i in range(bwd, 0, -1))
        right = "\n".join(lane(-i) for i in range(1, fwd + 1))

        out += [
            f'  <road name="{escape(alignment.name)}" length="{b - a:.12g}" '
            f'id="{road_id(k)}" junction="-1">',
            *link,
            f'    <type s="0" type="rural"><speed max="{speed_limit:.6g}" unit="km/h"/></type>',
            "    <planView>",
            *(_geometry(e, 0.0) for e in part.elements),
            "    </planView>",
            "    <elevationProfile/>",
            "    <lateralProfile/>",
            "    <lanes>",
            '      <laneSection s="0">',
            f"        <left>\n{left}\n        </left>",
            '        <center><lane id="0" type="none" level="false">'
            '<roadMark sOffset="0" type="broken" weight="standard" width="0.12"/>'
            "</lane></center>",
            f"        <right>\n{right}\n        </right>",
            "      </laneSection>",
            "    </lanes>",
            "  </road>",
        ]
    out.append("</OpenDRIVE>")
    return "\n".join(out) + "\n"
