"""One way to validate a file: the translator of pydantic's errors, and every file kind
refusing a key it does not know, naming the file and the key."""

from __future__ import annotations

import shutil
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import pytest
import tomli_w
from pydantic import Field

from sim.config.errors import UserError
from sim.config.validate import FileModel, validate

ROOT = Path(__file__).resolve().parents[3]
DATA = Path(__file__).resolve().parent / "files"  # a parameter file and a drivers.toml


class Inner(FileModel):
    width: float = Field(3.5, ge=2.0, le=6.0)
    kind: Literal["a", "b"] = "a"


class Outer(FileModel):
    name: str = Field(min_length=1, description="what it is called")
    inner: Inner = Inner()
    items: list[Inner] = Field(default_factory=list)
    count: int = Field(1, ge=1, le=10)


def _error(data: Any) -> str:
    with pytest.raises(UserError) as err:
        validate(Outer, data, "f.toml")
    return str(err.value)


def test_the_translator_names_the_file_the_key_and_what_is_allowed() -> None:
    assert _error({"name": "x", "nmae": 1}) == (
        "f.toml: unknown key 'nmae'; allowed keys: ['count', 'inner', 'items', 'name']"
    )
    assert _error({"name": "x", "inner": {"widht": 3}}) == (
        "f.toml: unknown key 'inner.widht'; allowed keys: ['kind', 'width']"
    )
    assert _error({"name": "x", "items": [{}, {"wid": 3}]}) == (
        "f.toml: unknown key 'items.1.wid'; allowed keys: ['kind', 'width']"
    )
    assert _error({}) == "f.toml: missing key 'name' (what it is called)"
    assert _error({"name": "x", "inner": {"width": 9}}) == (
        "f.toml: key 'inner.width' = 9: Input should be less than or equal to 6; "
        "allowed range [2.0, 6.0]"
    )
    assert _error({"name": "x", "inner": {"kind": "c"}}).startswith(
        "f.toml: key 'inner.kind' = 'c': Input should be 'a' or 'b'"
    )
    # strict: TOML has types, so a string is not a number nor a bool an integer
    assert "Input should be a valid integer" in _error({"name": "x", "count": "3"})
    assert "Input should be a valid integer" in _error({"name": "x", "count": True})
    assert "finite number" in _error({"name": "x", "inner": {"width": float("nan")}})
    # one line per problem, each naming the file
    lines = _error({"inner": {"width": 1}, "x": 0}).splitlines()
    assert len(lines) == 3 and all(line.startswith("f.toml: ") for line in lines)
    long = _error({"name": "x", "count": "y" * 500})
    assert len(long) < 200  # a long value is cut


def test_a_valid_table_comes_back_as_its_frozen_model() -> None:
    got = validate(Outer, {"name": "x", "inner": {"width": 4}}, "f.toml")
    assert got.inner.width == 4.0 and isinstance(got.inner.width, float)
    with pytest.raises(Exception, match="frozen"):
        got.count = 3  # type: ignore[misc]


# -- every file kind refuses a key it does not know ------------------------------------------


def _read(path: Path) -> dict[str, Any]:
    return tomllib.loads(path.read_text())


def _write(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(tomli_w.dumps(data))
    return path


def _readers() -> dict[str, tuple[Path, str, Callable[[Path], object]]]:
    """kind -> (a shipped file of it, a table of it, what reads it)."""
    from sim.batch.search import read_search
    from sim.batch.sweep import expand
    from sim.config import params_file
    from sim.config.scenario import load
    from sim.mapbuild.build import read_config
    from sim.mapbuild.generate import read_suite
    from sim.study.mapping import read_mapping
    from sim.world import alignment

    return {
        "scenario": (ROOT / "scenarios" / "m62_ldm_pure_pursuit.toml", "planner", load),
        "sweep": (ROOT / "scenarios" / "sweeps" / "retrigger.toml", "sweep", expand),
        "search": (ROOT / "scenarios" / "searches" / "planner_timing.toml", "search", read_search),
        "node search": (
            ROOT / "scenarios" / "searches" / "nodes_driver08.toml",
            "search",
            read_search,
        ),
        "map.toml": (
            ROOT / "maps" / "m62" / "map.toml",
            "map",
            lambda p: read_config(p.parent),
        ),
        "alignment": (ROOT / "maps" / "m62" / "alignment.toml", "alignment", alignment.load),
        "mapping": (ROOT / "scenarios" / "mappings" / "ldmsim.toml", "drive", read_mapping),
        "suite": (ROOT / "maps" / "suite" / "suite.toml", "road", read_suite),
        "params": (DATA / "params.toml", "ldm", lambda p: params_file.load(p, "ldm")),
        "drivers": (DATA / "drivers.toml", "driver", _population),
    }


def _population(path: Path) -> object:
    from sim.study.drivers import read_population

    return read_population(path.parent)


KINDS = [
    "scenario", "sweep", "search", "node search", "map.toml", "alignment", "mapping", "suite",
    "params", "drivers",
]  # fmt: skip


def _name(kind: str) -> str:
    return {"map.toml": "map.toml", "drivers": "drivers.toml"}.get(kind, "f.toml")


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("where", ["top", "table"])
def test_every_file_kind_refuses_an_unknown_key_naming_the_file_and_the_key(
    tmp_path: Path, kind: str, where: str
) -> None:
    shipped, table, reader = _readers()[kind]
    data = _read(shipped)
    if where == "top":
        data["zz_unknown"] = {"a": 1}
        key = "zz_unknown"
    else:
        node = data[table]
        node = node[0] if isinstance(node, list) else node
        node["zz_unknown"] = 1
        key = f"{table}.0.zz_unknown" if isinstance(data[table], list) else f"{table}.zz_unknown"
    f = _write(tmp_path / _name(kind), data)
    with pytest.raises(UserError) as err:
        reader(f)
    said = str(err.value)
    assert said.startswith(f"{f}: "), said
    assert f"unknown key '{key}'" in said and "allowed keys: [" in said, said
    assert "\n" not in said


def test_the_test_files_of_the_other_kinds_are_valid(tmp_path: Path) -> None:
    # the shipped (or test) file of every kind reads as it is: the refusals above are the
    # unknown key's, not the file's
    for kind in ("map.toml", "alignment", "mapping", "suite", "params", "drivers"):
        shipped, _, reader = _readers()[kind]
        folder = tmp_path / kind
        folder.mkdir()
        f = folder / _name(kind)
        shutil.copy(shipped, f)
        if kind == "drivers":
            continue  # its net is relative to the shipped copy: read in place below
        reader(f)
    _population(DATA / "drivers.toml")
