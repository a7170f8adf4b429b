"""Crash-safe rows of a sweep directory: committed chunks, combined into ``results.parquet``.

Layout of a sweep directory ``DIR``:

- ``sweep.json``       what the directory holds (kind, base scenario, the file's keys); a rerun
                       with another base or ``[set]`` is refused rather than mixed in
- ``rows/part-NNNNNN.parquet``  the committed rows: each chunk is written aside and renamed
                       into place (:mod:`swarmfield.record.atomic`), so it is complete or absent
- ``results.parquet``  every committed row of the current plan, one per run, in plan order;
                       rewritten atomically from the chunks

SIGKILL at any moment leaves complete chunks only; a run whose row was not committed is run
again on resume. A run key appears in several chunks only when a rerun repeats an ``error``
row (``--retry-errors``) or a crash interrupted a compaction; the last chunk wins, so
``results.parquet`` never holds a row twice. One process writes a directory at a time (a lock
file refuses a second).
"""

from __future__ import annotations

import fcntl
import json
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from swarmfield.record.atomic import atomic_write, atomic_write_json
from swarmfield.scenario.load import ScenarioError

ROWS = "rows"
RESULTS = "results.parquet"
META = "sweep.json"
LOCK = ".lock"
#: Chunks merged into one when more than this many are committed.
COMPACT_AT = 256


def table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None) -> pa.Table:
    """Rows (dicts) as a table with the union of their keys as columns (first-seen order).

    A column whose values mix types that Arrow cannot unify (a varied key taking numbers and
    strings) is stored as strings.
    """
    if columns is None:
        seen: dict[str, None] = {}
        for r in rows:
            seen.update(dict.fromkeys(r))
        columns = list(seen)
    arrays = {}
    for c in columns:
        values = [r.get(c) for r in rows]
        try:
            arrays[c] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            arrays[c] = pa.array([None if v is None else str(v) for v in values], pa.string())
    return pa.table(arrays) if arrays else pa.table({})


def _write_parquet(path: Path, t: pa.Table) -> None:
    atomic_write(path, lambda p: pq.write_table(t, p))


class RowStore:
    """The rows of one sweep directory (see the module docstring)."""

    def __init__(self, directory: str | Path) -> None:
        self.dir = Path(directory)
        self.rows_dir = self.dir / ROWS
        self._lock_fd: int | None = None

    # -- opening ------------------------------------------------------------------------------

    def open(self, meta: Mapping[str, Any], *, force: bool = False) -> None:
        """Create the directory or check that it holds the same sweep; take the lock.

        ``meta["context"]`` identifies what the rows depend on (base scenario, ``[set]``,
        kind); a directory with another context is refused unless ``force`` (which discards
        its rows).
        """
        d = self.dir
        if d.exists() and not d.is_dir():
            raise ScenarioError(f"--out {d}: exists and is not a directory")
        if d.is_dir() and any(d.iterdir()) and not (d / META).is_file():
            if not force:
                raise ScenarioError(
                    f"--out {d}: directory is not empty and is not a sweep directory "
                    "(no sweep.json); use another --out or --force"
                )
        try:
            self.rows_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ScenarioError(f"--out {d}: cannot create it ({exc.strerror or exc})") from None
        self._lock()
        try:
            old = self.meta()
            if old is not None and old.get("context") != meta.get("context"):
                if not force:
                    raise ScenarioError(
                        f"--out {d}: holds a {old.get('kind', 'sweep')} of another base "
                        "scenario, [set] or spec (see its sweep.json); use another --out, or "
                        "--force to discard its rows"
                    )
                self._discard()
            elif old is None and force:
                self._discard()
            atomic_write_json(d / META, dict(meta))
        except BaseException:
            self.close()
            raise

    def _lock(self) -> None:
        fd = os.open(self.dir / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise ScenarioError(
                f"--out {self.dir}: another process is writing this sweep directory"
            ) from None
        self._lock_fd = fd

    def close(self) -> None:
        """Release the directory's lock."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> RowStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _discard(self) -> None:
        for f in self._chunks():
            f.unlink()
        (self.dir / RESULTS).unlink(missing_ok=True)

    def meta(self) -> dict[str, Any] | None:
        """``sweep.json`` as a dict (None when absent)."""
        p = self.dir / META
        if not p.is_file():
            return None
        try:
            return json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise ScenarioError(f"{p}: not a readable sweep.json") from None

    # -- chunks -------------------------------------------------------------------------------

    def _chunks(self) -> list[Path]:
        if not self.rows_dir.is_dir():
            return []
        files = [
            f
            for f in self.rows_dir.iterdir()
            if f.is_file() and f.name.startswith("part-") and f.suffix == ".parquet"
        ]
        return sorted(files, key=lambda f: f.name)

    def _next_name(self) -> Path:
        chunks = self._chunks()
        seq = int(chunks[-1].stem.removeprefix("part-")) + 1 if chunks else 0
        return self.rows_dir / f"part-{seq:06d}.parquet"

    def load(self) -> dict[str, dict[str, Any]]:
        """Every committed row by run key (a later chunk replaces an earlier one)."""
        rows: dict[str, dict[str, Any]] = {}
        for f in self._chunks():
            for r in pq.read_table(f).to_pylist():
                rows[r["run_key"]] = r
        return rows

    def commit(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Write ``rows`` as one new chunk (atomically); merge the chunks when there are many."""
        rows = list(rows)
        if not rows:
            return
        _write_parquet(self._next_name(), table(rows))
        chunks = self._chunks()
        if len(chunks) > COMPACT_AT:
            merged = list(self.load().values())
            _write_parquet(self._next_name(), table(merged))
            for f in chunks:  # a crash here leaves duplicates of identical rows: last wins
                f.unlink()

    def write_results(self, rows: Sequence[Mapping[str, Any]]) -> Path:
        """Write ``results.parquet`` (atomically) from ``rows`` in the order given."""
        path = self.dir / RESULTS
        _write_parquet(path, table(rows))
        return path
