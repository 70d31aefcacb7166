"""``--set KEY=VALUE``: a scenario key set from the command line, as if written in the file.

``KEY`` is a dotted key of the scenario (``speed.value``, ``planner.path``,
``planner.P.0.1`` for a list's element, counted from 0, ``expect."curves.2.rms_tracking_error_m"``
for a key that holds dots, quoted as TOML quotes it); ``VALUE`` is a TOML value
(``22.5``, ``true``, ``"g2"``: a string needs its quotes, ``[10, 39, 137]``). Each is
applied in order to the file's tables and the whole is validated as the file is; a
mistake is one line naming the option. ``run``, ``check``, ``sweep``, ``search``,
``export`` and ``show`` take it (a sweep's and a search's go to their base scenario);
``scenario.json`` records them.
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Sequence
from typing import Any

from sim.config.errors import UserError

KEY = re.compile(r"^[A-Za-z0-9_-]+(\.[A-Za-z0-9_-]+)*$")
MAX_TEXT = 10_000  # characters of one --set


class OverrideError(UserError):
    """A ``--set`` that cannot be applied."""


def parse_set(text: str) -> tuple[list[str], Any]:
    """``KEY=VALUE`` as the key's parts and the TOML value."""
    shown = text if len(text) <= 80 else text[:77] + "..."
    if len(text) > MAX_TEXT:
        raise OverrideError(f"--set {shown!r}: {len(text)} characters, at most {MAX_TEXT}")
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep:
        raise OverrideError(f"--set {shown!r}: give KEY=VALUE, e.g. --set speed.value=22.5")
    parts = _key_parts(key)
    if parts is None:
        raise OverrideError(
            f"--set {shown!r}: {key!r} is no dotted key (letters, digits, '_' and '-', "
            "joined by '.'; a key with a dot in quotes: expect.\"curves.2.max_tracking_error_m\")"
        )
    try:
        table = tomllib.loads(f"v = {value.strip()}")
        if set(table) != {"v"}:
            raise tomllib.TOMLDecodeError("more than one value")
        parsed = table["v"]
    except tomllib.TOMLDecodeError as exc:
        raise OverrideError(
            f"--set {shown!r}: {value.strip()!r} is not a TOML value ({exc}); a string needs "
            "its quotes: --set 'planner.path=\"g2\"'"
        ) from None
    return parts, parsed


def _key_parts(key: str) -> list[str] | None:
    """A TOML dotted key's parts (quoted parts may hold dots), or None where it is none."""
    if KEY.match(key):
        return key.split(".")
    if not key or "\n" in key or "=" in key:
        return None
    try:
        node: Any = tomllib.loads(f"{key} = 0")
    except tomllib.TOMLDecodeError:
        return None
    parts: list[str] = []
    while isinstance(node, dict) and len(node) == 1:
        ((name, node),) = node.items()
        parts.append(name)
    return parts if node == 0 and parts else None


def apply_set(data: dict[str, Any], text: str) -> dict[str, Any]:
    """``data`` with one ``--set`` applied (a copy): tables made where missing, a list's
    element set in place; setting into a value that is no table or list is an error."""
    parts, value = parse_set(text)
    out = copy.deepcopy(data)
    node: Any = out
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise OverrideError(
                    f"--set {text!r}: {where!r}: the list has {len(node)} element(s), "
                    f"indices 0..{len(node) - 1}"
                )
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
            continue
        if not isinstance(node, dict):
            raise OverrideError(f"--set {text!r}: {'.'.join(parts[:i])!r} is a value, not a table")
        if last:
            node[part] = value
        else:
            node = node.setdefault(part, {})
    return out


def apply_sets(data: dict[str, Any], sets: Sequence[str]) -> dict[str, Any]:
    """Every ``--set`` applied in order."""
    for text in sets:
        data = apply_set(data, text)
    return data
