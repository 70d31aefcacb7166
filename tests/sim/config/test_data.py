"""Where the shipped data is (sim/config/data.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.config.data import data_root, shipped_map
from tests.conftest import ROOT


def test_a_checkout_finds_its_own_maps_and_scenarios(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("LDMSIM_DATA", raising=False)
    assert data_root() == ROOT
    assert shipped_map("m62") == ROOT / "maps" / "m62" / "m62.net.xml"
    assert shipped_map("m62").is_file()


def test_the_setting_wins(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("LDMSIM_DATA", str(tmp_path))
    assert data_root() == tmp_path
    assert shipped_map("x") == tmp_path / "maps" / "x" / "x.net.xml"
