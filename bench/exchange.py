"""Benchmark: CommonRoad and OpenSCENARIO in and out on the 40 km M62 (the issue's bound:
at most 5 s to import or export a 40 km road).

- ``commonroad_export_scenario_s``: the mid-lane scenario as a CommonRoad file (80
  lanelets with the oncoming lane, the planning problem; written, checked against the
  schema);
- ``commonroad_import_s``: that file back to a SUMO net and a scenario (read, checked,
  route found, netconvert), and ``first_road_read_s`` the first read of the new net's road;
- ``commonroad_export_run_s``: a 40 km run (about 32,000 steps) with its driven body as
  the ego's obstacle;
- ``openscenario_export_scenario_s`` / ``_run_s``: the ``.xosc`` (schema-checked and
  parsed back) with the map's own OpenDRIVE, without and with the driven trajectory;
- ``cli_*_s``: the same through ``ldmsim`` in a new process (imports included).

Each is the least of ``--repeat`` runs in this process (imports warm, the source road in
the on-disk cache, as a user's second command finds it). Run as ``python -m
bench.exchange``; writes JSON (``-o``). Not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench import least, machine, write_json

ROOT = Path(__file__).resolve().parents[1]
M62 = ROOT / "scenarios" / "m62_midlane_pure_pursuit.toml"


def least_s(f: Callable[[], Any], repeat: int) -> float:
    return least(f, repeat)[0]


def cli(*argv: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "sim.cli", *argv], check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-o", "--output", default="results/bench_exchange.json")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    from sim.cli import main as ldmsim
    from sim.ecosystem.commonroad import export_commonroad, import_commonroad
    from sim.ecosystem.openscenario import export_openscenario
    from sim.world.road import Road

    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        run = t / "run"
        assert ldmsim(["-q", "run", str(M62), "-o", str(run)]) == 0
        xml = t / "m62.xml"
        out: dict[str, Any] = {"machine": machine(), "road_km": 40.0}
        out["commonroad_export_scenario_s"] = least_s(
            lambda: export_commonroad(M62, xml, force=True), args.repeat
        )
        nets: list[Path] = []
        out["commonroad_import_s"] = least_s(
            lambda: nets.append(import_commonroad(xml, t / "back", force=True).net), args.repeat
        )
        t0 = time.perf_counter()
        Road.from_net(nets[-1], cache=False)
        out["first_road_read_s"] = time.perf_counter() - t0
        out["commonroad_export_run_s"] = least_s(
            lambda: export_commonroad(run, t / "run.xml", force=True), args.repeat
        )
        out["openscenario_export_scenario_s"] = least_s(
            lambda: export_openscenario(M62, t / "xosc", force=True), args.repeat
        )
        out["openscenario_export_run_s"] = least_s(
            lambda: export_openscenario(run, t / "xosc_run", force=True), args.repeat
        )
        out["cli_export_commonroad_s"] = cli(
            "export", "commonroad", str(M62), "-o", str(t / "c.xml")
        )
        out["cli_map_import_commonroad_s"] = cli("map", "import", str(xml), "-o", str(t / "c"))
        out["cli_export_openscenario_s"] = cli(
            "export", "openscenario", str(M62), "-o", str(t / "o")
        )
    write_json(args.output, out)


if __name__ == "__main__":
    main()
