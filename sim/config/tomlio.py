"""Reading the project's TOML files with errors that name the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any


def read_toml(
    path: str | Path, error: type[Exception], missing: str = "file not found"
) -> dict[str, Any]:
    """The parsed file; a missing or malformed file raises ``error`` naming it."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise error(f"{p}: {missing}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{p}: not a valid TOML file ({exc})") from None
