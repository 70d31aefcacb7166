"""``<net>.map.json``: one path rule, one writer whose output is the shipped files' bytes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.config import map_meta
from sim.config.map_meta import MapMeta, MapMetaError
from tests.conftest import ROOT

SHIPPED = sorted((ROOT / "maps").rglob("*.map.json"))


def test_the_path_rule() -> None:
    assert map_meta.meta_path(Path("a/m62.net.xml")) == Path("a/m62.map.json")
    assert map_meta.meta_path(Path("a/road.xml")) == Path("a/road.map.json")
    assert map_meta.net_stem("x.y.net.xml") == "x.y"


@pytest.mark.parametrize("path", SHIPPED, ids=[p.parent.name for p in SHIPPED])
def test_the_writer_gives_back_every_shipped_file_byte_for_byte(path: Path, tmp_path: Path) -> None:
    """Read through the record and written again, each shipped metadata file is the same
    bytes: the keys, their order and the numbers' spelling are the writer's."""
    data = json.loads(path.read_text())
    assert data.pop("format") == map_meta.FORMAT
    data["net_offset"] = tuple(data["net_offset"])
    written = MapMeta(**data).write(tmp_path)
    assert written.name == path.name
    assert written.read_bytes() == path.read_bytes()
    net = path.with_name(path.name.replace(".map.json", ".net.xml"))
    assert map_meta.load(net) == json.loads(path.read_text())


def test_broken_files_are_named(tmp_path: Path) -> None:
    net = tmp_path / "r.net.xml"
    assert map_meta.load(net) is None and map_meta.projection_of(net) is None
    meta = tmp_path / "r.map.json"
    meta.write_text("{nope")
    with pytest.raises(MapMetaError, match=r"r\.map\.json: not JSON"):
        map_meta.load(net)
    assert map_meta.projection_of(net) is None
    meta.write_text("[1]")
    with pytest.raises(MapMetaError, match="must be a JSON object"):
        map_meta.load(net)
    with pytest.raises(MapMetaError, match="'net_offset' must be two numbers"):
        map_meta.frame({"projection": "+proj=tmerc", "net_offset": [1, "x"]}, meta)
    with pytest.raises(MapMetaError, match="needs 'projection'"):
        map_meta.frame({}, meta)
    assert map_meta.frame({"projection": "+proj=tmerc"}, meta) == ("+proj=tmerc", (0.0, 0.0))


@given(
    name=st.from_regex(r"[a-z][a-z0-9_]{0,12}", fullmatch=True),
    width=st.floats(0.5, 10.0),
    edges=st.lists(st.from_regex(r"-?[a-z0-9]{1,6}", fullmatch=True), min_size=1, max_size=5),
    source=st.none() | st.text(max_size=20),
)
def test_a_written_record_reads_back(
    name: str,
    width: float,
    edges: list[str],
    source: str | None,
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    folder = tmp_path_factory.mktemp("meta")
    rec = MapMeta(name, "+proj=tmerc", width, 10.0, {"forward": edges}, source=source)
    path = rec.write(folder)
    back = map_meta.load(folder / f"{name}.net.xml")
    assert path == map_meta.meta_path(folder / f"{name}.net.xml")
    assert back == rec.as_json()
    assert ("source" in back) == (source is not None)
