"""HTML pages from templates (sim/report/pages.py) and the map figure (sim/report/plots.py)."""

from __future__ import annotations

from pathlib import Path

from sim.report.pages import TEMPLATES, cell, render


def test_pages_escape_what_they_show_and_format_numbers() -> None:
    from sim.report.study import grouped

    page = render(
        "drive.html.j2",
        r={"driver": "<b>me</b> & 'you'", "scored_on": "curves", "curvature_source": "cubic",
           "lane_width_m": 3.5},
        offsets="the camera",
        elapsed=1.25,
        compact=(["a [m]"], [("model <x>", [0.123456])]),
        calibration=(["h"], [["<i>"]]),
        tables={k: grouped(["driver", "ldm_<y>_m"], [["d1", 2.0]])
                for k in ("table1", "table2", "table3")},
        figs=[("f.png", "AAAA")],
        captions={"f.png": "a caption"},
    )  # fmt: skip
    assert "<b>me</b>" not in page and "&lt;b&gt;me&lt;/b&gt; &amp;" in page
    assert "model &lt;x&gt;" in page and "<td>0.1235</td>" in page
    assert "&lt;i&gt;" in page and 'src="data:image/png;base64,AAAA"' in page
    assert "lane width 3.50 m" in page and "Run time 1.2 s" in page
    assert '<th colspan="1">LDM</th>' in page and "<th>&lt;y&gt;_m</th>" in page
    assert cell(1.0 / 3.0) == "0.3333" and cell("x") == "x" and cell(3) == 3
    assert {p.name for p in TEMPLATES.glob("*.j2")} >= {"study.html.j2", "sweep.html.j2"}


def test_the_map_figure_is_a_png(tmp_path: Path) -> None:
    from sim.report.plots import map_figure
    from sim.world.road import Road
    from tests.conftest import S_CURVE_NET

    out = map_figure(Road.from_net(S_CURVE_NET), tmp_path / "m.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


def test_a_sweep_report_names_the_sweep_says_best_by_what_and_labels_its_legends(
    tmp_path: Path,
) -> None:
    """The report's title was the output folder's name, its legends read ('0.5',), its
    "Best configurations" did not say by what, and its captions were file names."""
    from sim.cli import main
    from sim.report.sweep import _legend
    from tests.conftest import ROOT

    base = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    sweep = tmp_path / "sw.toml"
    sweep.write_text(f'[sweep]\nname = "my_sweep"\nbase = "{base}"\n[axes]\n'
                     '"planner.period" = [20, 30]\n"speed.value" = [15.0, 25.0]\n')  # fmt: skip
    out = tmp_path / "folder_of_another_name"
    assert main(["-q", "sweep", str(sweep), "--set", "route.stop=800", "-o", str(out)]) == 0
    assert main(["report", str(out)]) == 0
    page = (out / "report.html").read_text()
    assert "<h1>Sweep my_sweep</h1>" in page
    assert "<p>By the fewest steps with the body over a border" in page
    assert "<figcaption>Each metric of the sweep" in page and "<figcaption>vs_" not in page
    assert '<div class="wide"><table' in page  # a wide table scrolls in its box, not the page
    assert "min border distance, body [m]" in page  # the catalog's heading, not the key
    assert _legend(["speed.value"], ("15.0",)) == "speed.value = 15.0"
    assert _legend(["a", "b"], ("1", '"x"')) == "a = 1, b = x"


def test_the_paper_tables_head_their_columns_in_words_and_r2_below_0_is_explained() -> None:
    """Tables 1-3 used raw keys as headers in 22-27 columns; a negative R² had no word."""
    from sim.report.study import _r2_note, column_label, grouped

    assert column_label("border_violation_pct") == "border violation, body [%]"
    assert column_label("min_border_distance_m") == "min border distance, body [m]"
    assert column_label("avg_distance_m") == "avg distance to the human [m]"
    t = grouped(["driver", "ldm_border_violation_pct", "ldm_smooth_avg_distance_m",
                 "paper_min_border_distance_m"], [])  # fmt: skip
    assert t["groups"] == [["LDM", 1], ["smooth LDM", 1], ["the paper (its drivers)", 1]]
    assert _r2_note([{"r2": [0.5, 0.2, 0.1]}]) == ""
    note = _r2_note([{"r2": [0.5, -0.2, 0.1]}, {"r2": [0.3, 0.2, 0.1]}])
    assert note.startswith("R² is below 0 for 1 of 2 drivers: the paper's fit has no intercept")
