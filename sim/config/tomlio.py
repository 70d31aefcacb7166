"""Reading the project's TOML files with errors that name the file, and writing them
(tomli-w: any string a user names, quotes and newlines included, stays valid TOML)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

MAX_BYTES = 10_000_000  # a scenario, sweep or params file is kilobytes


def read_toml(
    path: str | Path, error: type[Exception], missing: str = "file not found"
) -> dict[str, Any]:
    """The parsed file; a missing or malformed file raises ``error`` naming it."""
    p = Path(path)
    if p.is_dir():
        raise error(f"{p}: is a folder; a TOML file is expected here")
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{p}: {missing}") from None
    except (UnicodeDecodeError, OSError) as exc:
        raise error(f"{p}: cannot be read as UTF-8 text ({type(exc).__name__})") from None
    if len(text) > MAX_BYTES:
        raise error(f"{p}: {len(text)} characters; a TOML file here is at most {MAX_BYTES}")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{p}: not a valid TOML file ({exc})") from None
    except RecursionError:
        raise error(f"{p}: not a valid TOML file (nested too deep)") from None


def without_none(value: Any) -> Any:
    """A table without its unset (None) values, as a file gives it (TOML has no null)."""
    if isinstance(value, dict):
        return {k: without_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [without_none(v) for v in value]
    return value


def dumps_toml(data: dict[str, Any], header: str = "") -> str:
    """``data`` as TOML text (tomli-w; floats in full precision), after ``header`` as
    comment lines."""
    import tomli_w

    comments = "".join(f"# {_printable(ln)}".rstrip() + "\n" for ln in header.splitlines())
    return comments + tomli_w.dumps(data)


def _printable(line: str) -> str:
    """A comment line without the control characters TOML forbids in comments."""
    return "".join(
        f"\\x{ord(c):02x}" if (ord(c) < 0x20 and c != "\t") or ord(c) == 0x7F else c for c in line
    )
