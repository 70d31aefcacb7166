"""HTML pages from jinja2 templates (``sim/report/templates/``, autoescaped): the one
place a page's markup is written."""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

TEMPLATES = Path(__file__).resolve().parent / "templates"


def cell(value: Any) -> Any:
    """A table cell: a float as 4 significant digits, anything else as it is (escaped)."""
    return format(value, ".4g") if isinstance(value, float) else value


@cache
def _environment() -> Any:
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )
    env.filters["cell"] = cell
    return env


def render(template: str, **context: Any) -> str:
    """The page of ``template`` (a file in ``templates/``) with ``context``."""
    return str(_environment().get_template(template).render(**context))
