"""Every report page in a real headless browser (chromium, from Debian's packages; the
test is skipped where it is not installed) at 1280 and 1920 px: no image is missing and
the page never scrolls sideways (a wide table scrolls inside its box). Screenshots are
written beside the pages for a person to look at."""

from __future__ import annotations

import html
import json
import shutil
import subprocess
from pathlib import Path

import pytest

from sim.cli import main
from tests.conftest import ROOT, S_CURVE_NET

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(CHROMIUM is None, reason="no chromium (apt-get install chromium)"),
]
PROBE = """<script>
window.addEventListener('load', () => {
  const broken = [...document.images].filter(i => !(i.complete && i.naturalWidth > 0));
  const wide = document.documentElement.scrollWidth > window.innerWidth;
  document.body.setAttribute('data-check', JSON.stringify({
    images: document.images.length, broken: broken.map(i => i.alt), wide: wide,
    scroll_width: document.documentElement.scrollWidth, width: window.innerWidth}));
});
</script>"""


def _look(page: Path, width: int) -> dict[str, object]:
    """The page loaded at ``width`` px: what the probe found; a screenshot beside it."""
    assert CHROMIUM is not None
    probed = page.with_name(f"{page.stem}.probe.html")
    probed.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
    flags = [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu",
             f"--window-size={width},1000", "--virtual-time-budget=5000"]  # fmt: skip
    dom = subprocess.run([*flags, "--dump-dom", probed.as_uri()], capture_output=True,
                         text=True, timeout=120).stdout  # fmt: skip
    shot = page.with_name(f"{page.stem}_{width}.png")
    subprocess.run([*flags, f"--screenshot={shot}", page.as_uri()], capture_output=True,
                   timeout=120)  # fmt: skip
    found = dom.split('data-check="', 1)
    assert len(found) == 2, f"{page}: the probe did not run"
    return dict(json.loads(html.unescape(found[1].split('"', 1)[0])))


@pytest.fixture(scope="module")
def pages(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """A study report, a sweep report and a search report, made as a user makes them."""
    from sim.study.drivers import generate

    tmp = tmp_path_factory.mktemp("pages")
    drivers = tmp / "drivers"
    generate(S_CURVE_NET, 2, 0, drivers)
    assert main(["-q", "evaluate", "--drivers", str(drivers), "-o", str(tmp / "study"),
                 "--workers", "1"]) == 0  # fmt: skip
    base = ROOT / "scenarios" / "smoke" / "s_curve_midlane_pure_pursuit.toml"
    sweep = tmp / "sw.toml"
    sweep.write_text(
        f'[sweep]\nname = "widths"\nbase = "{base}"\n[axes]\n'
        '"planner.period" = [10, 20, 30]\n"speed.value" = [15.0, 20.0, 25.0]\n'
    )
    assert main(["-q", "sweep", str(sweep), "--set", "route.stop=900", "-o",
                 str(tmp / "sweep")]) == 0  # fmt: skip
    assert main(["report", str(tmp / "sweep")]) == 0
    search = tmp / "se.toml"
    search.write_text(
        f'[search]\nname = "where"\nbase = "{base}"\ntrials = 8\nsampler = "random"\n'
        'objective = { metric = "min_border_distance_m", direction = "minimize" }\n'
        'bound = "min_border_distance_m >= 0.9"\n[space]\n'
        '"speed.value" = { low = 10.0, high = 35.0 }\n'
        '"sensor.latency_steps" = { low = 0, high = 8, step = 1 }\n'
    )
    assert main(["-q", "search", str(search), "-o", str(tmp / "search")]) == 0
    assert main(["report", str(tmp / "search")]) == 0
    return [tmp / "study" / "report.html", tmp / "sweep" / "report.html",
            tmp / "search" / "report" / "report.html"]  # fmt: skip


@pytest.mark.parametrize("width", [1280, 1920])
def test_no_report_page_misses_an_image_or_scrolls_sideways(pages: list[Path], width: int) -> None:
    for page in pages:
        seen = _look(page, width)
        assert seen["images"], f"{page}: no figure at all"
        assert seen["broken"] == [], f"{page} at {width} px: missing images {seen['broken']}"
        assert seen["wide"] is False, (
            f"{page} at {width} px scrolls sideways: {seen['scroll_width']} px wide"
        )
