"""A sweep folder's rows: a flushed journal (``runs/rows.jsonl``) compacted into Parquet
parts, the keys already done, and the rows read back (:func:`load_rows`)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from sim.config.errors import SweepError

ROW_BATCH = 500  # rows per Parquet part


class RowStore:
    """The rows of a sweep folder: a flushed journal, compacted into Parquet parts."""

    def __init__(self, out: Path) -> None:
        self.runs = out / "runs"
        self.runs.mkdir(parents=True, exist_ok=True)
        self.journal = self.runs / JOURNAL
        # the journal as a kill left it: its complete rows that no part holds yet, written
        # anew (a cut last line would swallow the next row appended to it)
        in_parts = _part_keys(self.runs)
        rows = {r["key"]: r for r in _journal_rows(self.journal) if r["key"] not in in_parts}
        self._pending = list(rows.values())
        tmp = self.runs / f".{JOURNAL}.{os.getpid()}.tmp"
        tmp.write_text("".join(json.dumps(r) + "\n" for r in self._pending), encoding="utf-8")
        os.replace(tmp, self.journal)
        self._file = self.journal.open("a", encoding="utf-8")

    def add(self, row: dict[str, Any]) -> None:
        """Keep ``row`` (on disk before this returns)."""
        self._file.write(json.dumps(row) + "\n")
        self._file.flush()
        self._pending.append(row)
        if len(self._pending) >= ROW_BATCH:
            self.compact()

    def compact(self) -> None:
        """Move the journal's rows into a new Parquet part and empty the journal."""
        import pandas as pd

        if not self._pending:
            return
        name = f"part-{time.time_ns():020d}-{os.getpid()}.parquet"
        tmp = self.runs / f".{name}.tmp"
        pd.DataFrame(self._pending).to_parquet(tmp, index=False)
        os.replace(tmp, self.runs / name)
        self._file.close()
        self._file = self.journal.open("w", encoding="utf-8")  # the rows are in the part
        self._pending = []

    def close(self) -> None:
        """Compact what is left and close the journal."""
        self.compact()
        self._file.close()


JOURNAL = "rows.jsonl"


def _journal_rows(journal: Path) -> list[dict[str, Any]]:
    """The complete lines of a journal (a line cut by a kill is not a row)."""
    if not journal.is_file():
        return []
    rows = []
    lines = journal.read_bytes().splitlines()
    for i, raw in enumerate(lines, 1):
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            if i == len(lines):  # the last line, cut by a kill inside a character
                continue
            raise SweepError(
                f"{journal}: line {i} is not UTF-8 text (byte {exc.start}); this is no "
                "journal ldmsim wrote: move it aside"
            ) from None
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and "key" in row:
            rows.append(row)
    return rows


def _part_keys(runs: Path) -> set[str]:
    """Keys of the rows in a folder's Parquet files (parts, and a row per file of earlier
    versions)."""
    import pyarrow
    import pyarrow.parquet as pq

    keys: set[str] = set()
    for f in runs.glob("*.parquet"):
        if f.name.startswith("part-"):
            try:
                table = pq.read_table(f, columns=["key"])
            except (OSError, ValueError, pyarrow.ArrowException) as exc:
                why = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
                raise SweepError(
                    f"{f}: not a Parquet file of rows ({why}); move it aside"
                ) from None
            keys.update(str(k) for k in table.column(0).to_pylist())
        else:
            keys.add(f.stem)
    return keys


def done_keys(out: Path) -> set[str]:
    """Keys that already have a row in a sweep folder (the journal read first: a part
    swapped in meanwhile is then seen too)."""
    runs = out / "runs"
    if not runs.is_dir():
        return set()
    keys = {str(r["key"]) for r in _journal_rows(runs / JOURNAL)}
    return keys | _part_keys(runs)


def _read_part(f: Path) -> Any:
    """One Parquet part of a folder's rows; a broken one is a SweepError naming it."""
    import pandas as pd
    import pyarrow

    try:
        return pd.read_parquet(f)
    except (OSError, ValueError, pyarrow.ArrowException) as exc:
        why = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise SweepError(f"{f}: not a Parquet file of rows ({why}); move it aside") from None


def load_rows(out: str | Path) -> Any:
    """All rows of a sweep folder as a pandas DataFrame (one per key, sorted by key)."""
    import pandas as pd

    runs = Path(out) / "runs"
    journal = _journal_rows(runs / JOURNAL)  # first: a part swapped in meanwhile is read too
    frames = [_read_part(f) for f in sorted(runs.glob("*.parquet"))]
    if journal:
        frames.append(pd.DataFrame(journal))
    if not frames:
        raise SweepError(f"{out}: {_what_is_there(Path(out))}")
    rows = pd.concat(frames, ignore_index=True).drop_duplicates("key", keep="last")
    return rows.sort_values("key", kind="stable").reset_index(drop=True)


def _what_is_there(folder: Path) -> str:
    """Why a folder has no rows: what kind of folder was expected, and what it holds."""
    expected = "a sweep's or a search's folder (runs/ with rows.jsonl or part-*.parquet)"
    if not folder.is_dir():
        return f"no such folder; expected {expected}"
    if (folder / "metrics.json").is_file():
        return f"this is a run folder (metrics.json); expected {expected}"
    runs = [p.name for p in folder.iterdir() if (p / "metrics.json").is_file()]
    if runs:
        return f"a folder of {len(runs)} run folder(s) ({runs[0]}, ...); expected {expected}"
    held = sorted(p.name for p in folder.iterdir())[:4]
    return f"no rows; expected {expected}, found {held or 'an empty folder'}"
