"""Alignment elements, joins, the curvature limit and the TOML format."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.world import alignment as alignment_io
from sim.world.alignment import AlignmentError, Element, chain
from sim.world.geo import tmerc

PROJ = tmerc(47.07, 18.7)


def test_arc_element_has_curvature_one_over_r() -> None:
    a = chain("t", PROJ, (0.0, 0.0, 0.0), [("line", 100.0, 0, 0), ("arc", 200.0, 1 / 400, 1 / 400)])
    smp = a.sample(1.0)
    in_arc = smp.s > 100.0
    assert np.abs(smp.kappa[in_arc] - 1.0 / 400.0).max() < 1e-4
    # the arc's points lie on its circle: centre (100, 400)
    r = np.hypot(smp.x[in_arc] - 100.0, smp.y[in_arc] - 400.0)
    assert np.abs(r - 400.0).max() < 1e-6


def test_spiral_curvature_is_linear_and_joins_exactly() -> None:
    a = chain(
        "t",
        PROJ,
        (5.0, -3.0, 1.0),
        [
            ("line", 50, 0, 0),
            ("spiral", 90, 0, 1 / 300),
            ("arc", 60, 1 / 300, 1 / 300),
            ("spiral", 90, 1 / 300, 0),
            ("line", 50, 0, 0),
        ],
    )
    assert a.curvature_at(50.0 + 45.0) == pytest.approx(0.5 / 300.0, abs=1e-12)
    # symmetric curve: total turn = L_arc/R + L_spiral/R
    _, _, hdg = a.elements[-1].end_pose()
    assert hdg - 1.0 == pytest.approx(60 / 300 + 90 / 300, abs=1e-12)


def test_elements_that_do_not_join_are_an_error_naming_them() -> None:
    e0 = Element("line", 0.0, 0.0, 0.0, 0.0, 100.0)
    e1 = Element("line", 100.0, 100.5, 0.0, 0.0, 100.0)
    with pytest.raises(AlignmentError, match=r"elements 0 \(line\) and 1 \(line\) do not join"):
        alignment_io.Alignment("t", PROJ, (e0, e1))
    e2 = Element("line", 100.0, 100.0, 0.0, 0.01, 100.0)
    with pytest.raises(AlignmentError, match="heading gap"):
        alignment_io.Alignment("t", PROJ, (e0, e2))


def test_curvature_beyond_the_limit_is_an_error() -> None:
    with pytest.raises(AlignmentError, match=r"element 1 \(arc.*beyond the limit 0.005"):
        chain("t", PROJ, (0, 0, 0), [("line", 10, 0, 0), ("arc", 10, 1 / 150, 1 / 150)])


def test_toml_round_trip_and_bad_files(tmp_path: Path) -> None:
    a = chain("t", PROJ, (1.0, 2.0, 0.3), [("line", 10, 0, 0), ("spiral", 40, 0, 0.004)])
    f = tmp_path / "alignment.toml"
    f.write_text(alignment_io.dumps(a))
    b = alignment_io.load(f)
    assert b.elements == a.elements
    f.write_text(alignment_io.dumps(a).replace('type = "spiral"', 'type = "spirl"'))
    with pytest.raises(AlignmentError, match=r"alignment.toml: element 1: key 'type'"):
        alignment_io.load(f)
    f.write_text(alignment_io.dumps(a).replace('type = "spiral"', "type = []"))
    with pytest.raises(AlignmentError, match=r"element 1: key 'type' must be one of .* got \[\]"):
        alignment_io.load(f)  # a list is no type (it was a TypeError: unhashable)
    f.write_text(alignment_io.dumps(a).replace('name = "t"', 'name = "t"\nnorth = 1'))
    with pytest.raises(AlignmentError, match=r"unknown key 'alignment.north'; allowed keys"):
        alignment_io.load(f)
    f.write_text(alignment_io.dumps(a).replace("curvature = 0.005", "curvature = -1"))
    with pytest.raises(AlignmentError, match=r"'alignment.max_abs_curvature' = -1: .*\(0.0, 1.0\]"):
        alignment_io.load(f)
    f.write_text(alignment_io.dumps(a).replace("curv_end = 0.004", "curv_end = 0.04"))
    with pytest.raises(AlignmentError, match=r"alignment.toml: element 1 .*beyond the limit"):
        alignment_io.load(f)
    f.write_text("[alignment\n")
    with pytest.raises(AlignmentError, match="not a valid TOML"):
        alignment_io.load(f)
    with pytest.raises(AlignmentError, match="not found"):
        alignment_io.load(tmp_path / "missing.toml")


def test_slice_keeps_geometry() -> None:
    a = chain(
        "t",
        PROJ,
        (0, 0, 0),
        [("line", 100, 0, 0), ("spiral", 100, 0, 0.004), ("arc", 100, 0.004, 0.004)],
    )
    part = a.slice(50.0, 250.0, "p")
    assert part.length == pytest.approx(200.0)
    for s in (0.0, 75.0, 150.0, 199.0):
        assert part.pose_at(s) == pytest.approx(a.pose_at(s + 50.0), abs=1e-9)
    assert part.curvature_at(100.0) == pytest.approx(a.curvature_at(150.0))
