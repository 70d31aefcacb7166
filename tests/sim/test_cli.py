"""The ldmsim command line as a user runs it."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.cli import main
from tests.conftest import S_CURVE_NET


def test_map_show_writes_a_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "map.png"
    assert main(["map", "show", str(S_CURVE_NET), "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in capsys.readouterr().out


def test_bad_net_is_one_line_of_error_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "broken.net.xml"
    bad.write_text("not xml at all")
    assert main(["map", "show", str(bad), "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ldmsim: error: ") and "broken.net.xml" in err
    assert "Traceback" not in err


def test_map_build_of_a_folder_without_map_toml(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["map", "build", str(tmp_path)]) == 2
    assert "map.toml: file not found" in capsys.readouterr().err
