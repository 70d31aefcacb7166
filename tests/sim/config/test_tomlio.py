"""TOML in and out (sim/config/tomlio.py): errors that name the file; whatever is written
reads back the same, names with quotes, backslashes and newlines included."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.errors import ScenarioError
from sim.config.tomlio import dumps_toml, read_toml

NAMES = st.text(st.characters(blacklist_categories=("Cs",)), max_size=30)
VALUES = st.one_of(
    NAMES, st.integers(-(2**63), 2**63 - 1), st.floats(allow_nan=False), st.booleans()
)


@settings(max_examples=150, deadline=None)
@given(st.dictionaries(NAMES, VALUES, max_size=6), NAMES)
def test_what_is_written_reads_back(table: dict[str, object], header: str) -> None:
    import tomllib

    text = dumps_toml({"t": table, "name": header}, header)
    back = tomllib.loads(text)
    assert back["name"] == header and back["t"].keys() == table.keys()
    for k, v in table.items():
        got = back["t"][k]
        assert got == v or (isinstance(v, float) and math.isclose(got, v, rel_tol=0, abs_tol=0))


def test_read_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"nope\.toml: gone"):
        read_toml(tmp_path / "nope.toml", ScenarioError, "gone")
    bad = tmp_path / "bad.toml"
    bad.write_text("a = [1,\n")
    with pytest.raises(ScenarioError, match=r"bad\.toml: not a valid TOML file"):
        read_toml(bad, ScenarioError)
    with pytest.raises(ScenarioError, match="is a folder"):
        read_toml(tmp_path, ScenarioError)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ScenarioError, match="UTF-8"):
        read_toml(binary, ScenarioError)
