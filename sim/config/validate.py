"""One way to validate a file: a pydantic model of it, and one translator of pydantic's
errors into the lines ldmsim prints.

:func:`validate` ``(model, data, path, error)`` checks the table ``data`` (as read from
TOML) against ``model`` and raises ``error`` with one line per problem, each naming the
file and the dotted key (``planner.period``, ``sweep.timeout``, ``drive.speed.unit``):

- an unknown key: ``unknown key 'sweep.mood'; allowed keys: [...]``;
- a missing key: ``missing key 'sweep.base'`` and, where the field says what it is (its
  ``description``), that too;
- a bad value: ``key 'sweep.timeout' = -1: Input should be greater than 0; allowed range
  (0, 86400]``.

A discriminated union (the scenario's ``[planner]`` and ``[controller]``) is walked
through the member its tag chose, so the key and its range are that member's.

:class:`FileModel` is the base of a file's tables: frozen, unknown keys refused, no NaN or
infinity, and strict types (TOML has them: ``"600"`` is not a number of seconds).
"""

from __future__ import annotations

import typing
from pathlib import Path
from typing import Annotated, Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field, Tag, ValidationError
from pydantic.fields import FieldInfo

from sim.config.errors import UserError

M = TypeVar("M", bound=BaseModel)

MAX_TIMEOUT = 86400.0  # [s] a day: a run's or a trial's wall-time limit at most
#: a batch's per-run wall-time limit (``[sweep] timeout``, ``[search] timeout``)
RunTimeout = Annotated[float, Field(gt=0.0, le=MAX_TIMEOUT)]


class FileModel(BaseModel):
    """A table of a file of ldmsim's: frozen, keyword-only, unknown keys refused, no NaN or
    infinity, strict types."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)


def members(annotation: Any) -> dict[str, type[BaseModel]]:
    """Tag -> member model of a discriminated union annotation (or of one model)."""
    out: dict[str, type[BaseModel]] = {}
    if typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    for cls in typing.get_args(annotation) or (annotation,):
        tags: list[str] = []
        if typing.get_origin(cls) is typing.Annotated:
            cls, *meta = typing.get_args(cls)
            tags = [m.tag for m in meta if isinstance(m, Tag)]
        if isinstance(cls, type) and issubclass(cls, BaseModel) and "kind" in cls.model_fields:
            for tag in tags or typing.get_args(cls.model_fields["kind"].annotation):
                out[str(tag)] = cls
    return out


def _model_of(annotation: Any) -> type[BaseModel] | None:
    """The model a field holds: itself, or the model of an optional one (``X | None``)."""
    for cls in (annotation, *typing.get_args(annotation)):
        if isinstance(cls, type) and issubclass(cls, BaseModel):
            return cls
    return None


def _walk(
    root: type[BaseModel], loc: tuple[Any, ...]
) -> tuple[str, type[BaseModel] | None, FieldInfo | None]:
    """The dotted key of an error location, its parent model and its field."""
    model: type[BaseModel] | None = root
    parent: type[BaseModel] | None = None
    info: FieldInfo | None = None
    names: list[str] = []
    pending_union: dict[str, type[BaseModel]] = {}
    listed = False  # the last field is a list of models: an index stays in the model
    for part in loc:
        if isinstance(part, str) and part in pending_union:
            model, pending_union = pending_union[part], {}
            continue
        names.append(str(part))
        if isinstance(part, int) and model is not None and listed:  # an item of a list
            listed = False
            continue
        listed = False
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            parent, model, info = model, None, None
            continue
        parent, info = model, model.model_fields[part]
        ann = info.annotation
        pending_union = members(ann)
        listed = typing.get_origin(ann) is list
        model = _model_of(ann)
    return ".".join(names), parent, info


def _allowed(info: FieldInfo | None) -> str:
    if info is None:
        return ""
    lo = hi = None
    lo_op, hi_op = "[", "]"
    for m in info.metadata:
        for attr, op in (("ge", "["), ("gt", "(")):
            if getattr(m, attr, None) is not None:
                lo, lo_op = getattr(m, attr), op
        for attr, op in (("le", "]"), ("lt", ")")):
            if getattr(m, attr, None) is not None:
                hi, hi_op = getattr(m, attr), op
    if lo is None and hi is None:
        return ""
    return f"; allowed range {lo_op}{lo}, {hi}{hi_op}"


def describe(err: Any, path: Path, root: type[BaseModel]) -> str:
    """One pydantic error as one line naming the file and the key."""
    key, parent, info = _walk(root, tuple(err["loc"]))
    kind = err["type"]
    if kind == "extra_forbidden":
        allowed = sorted(n for n in parent.model_fields if n != "source") if parent else []
        return f"{path}: unknown key '{key}'" + (f"; allowed keys: {allowed}" if allowed else "")
    if kind == "missing":
        what = f" ({info.description})" if info is not None and info.description else ""
        return f"{path}: missing key '{key}'{what}"
    msg = str(err["msg"]).removeprefix("Value error, ")
    shown = repr(err.get("input"))
    if len(shown) > 80:
        shown = shown[:77] + "..."
    return f"{path}: key '{key}' = {shown}: {msg}{_allowed(info)}"


def validate(
    model: type[M], data: Any, path: str | Path, error: type[UserError] = UserError
) -> M:
    """``data`` checked against ``model``; ``error`` (a line per problem) where it is not."""
    p = Path(path)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise error("\n".join(describe(e, p, model) for e in exc.errors())) from None
