"""Crash-safe run outputs: the per-tick flight log (``log.parquet``) and atomic JSON files.

The flight log has one row per onboard tick (2 kHz) of float64 columns named with their
units; booleans and enums are floats, a missing sample ``NaN``. From its construction a
:class:`LogWriter`'s path always holds a complete Parquet file: each checkpoint writes all
rows to ``.<name>.tmp`` beside it and ``os.replace``-s it onto the path, so a killed process
leaves its last checkpoint (not fsync-ed: a power cut is not covered). Each checkpoint
rewrites the whole log. :func:`write_json_atomic` does the same for JSON files.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

__all__ = [
    "LogWriter",
    "read_json_if_any",
    "read_log",
    "read_log_table",
    "write_json_atomic",
    "write_text_atomic",
]

_MAX_BLOCK_ROWS = 16384
"""Rows per preallocated in-memory block (at most; fewer when checkpoints are more frequent)."""

_PARQUET_OPTIONS: dict[str, Any] = {"compression": "snappy", "use_dictionary": False}
"""Dictionary encoding is useless for sensor floats and makes writing about seven times slower."""


def _tmp_path(path: Path) -> Path:
    """Temporary file beside ``path``, hidden, on the same filesystem (so renaming is atomic)."""
    return path.with_name(f".{path.name}.tmp")


def _replace_atomically(path: Path, write: Callable[[Path], object]) -> None:
    """Call ``write(tmp)`` to fill a temporary file beside ``path``, then rename it onto ``path``.

    On failure the temporary file is removed and ``path`` is left as it was.
    """
    tmp = _tmp_path(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _validate_columns(columns: Sequence[str]) -> tuple[str, ...]:
    """Return the column names as a tuple, or raise ValueError unless they are unique non-empty
    strings."""
    if isinstance(columns, str):
        raise ValueError("columns must be a sequence of names, not a single string")
    names = tuple(columns)
    if not names:
        raise ValueError("a log needs at least one column")
    seen: set[str] = set()
    for name in names:
        if not isinstance(name, str):
            raise ValueError(f"column names must be strings, got {name!r}")
        if not name:
            raise ValueError("column names must be non-empty")
        if name in seen:
            raise ValueError(f"duplicate column name {name!r}")
        seen.add(name)
    return names


class LogWriter:
    """Per-tick flight log: rows of float64 appended in memory, checkpointed to Parquet.

    :meth:`append` copies the row into a preallocated row-major block of shape
    ``(block_rows, n_columns)`` (one contiguous copy, the cheapest layout to append to); all
    Parquet work happens at checkpoints (see the module docstring for the crash-safety
    guarantee). A full block is transposed once into column-major order, whose rows become
    pyarrow arrays without a further copy and are kept until :meth:`close`; only the partial
    block is converted anew at each checkpoint.

    An exception inside a checkpoint (disk full, or KeyboardInterrupt during the write) leaves
    the previous file in place and the writer consistent, so the ``close`` of the context
    manager still writes every row.

    Args:
        path: the Parquet file to maintain (normally ``DIR/log.parquet``); its directory must
            exist. An existing file is replaced, as is a ``.<name>.tmp`` a killed writer left.
        columns: column names, unique and non-empty, each carrying its unit (``t_s``, ``z_m``).
        checkpoint_rows: rows between checkpoints (20 000 rows = 10 s of flight at 2 kHz;
            a checkpoint of 300 000 rows of 50 columns takes about 0.2-0.5 s).

    Use as a context manager, or call :meth:`close` at the end of the flight::

        with LogWriter(out / "log.parquet", ["t_s", "z_m"]) as log:
            log.append(np.array([0.0, 0.1]))
    """

    def __init__(
        self, path: str | os.PathLike[str], columns: Sequence[str], checkpoint_rows: int = 20000
    ) -> None:
        self._columns = _validate_columns(columns)
        if isinstance(checkpoint_rows, bool) or not isinstance(checkpoint_rows, int):
            raise TypeError(f"checkpoint_rows must be an int, got {checkpoint_rows!r}")
        if checkpoint_rows < 1:
            raise ValueError(f"checkpoint_rows must be at least 1, got {checkpoint_rows}")
        self._path = Path(path)
        self._checkpoint_rows = checkpoint_rows
        self._schema = pa.schema([pa.field(name, pa.float64()) for name in self._columns])
        self._n_columns = len(self._columns)
        self._row_shape = (self._n_columns,)
        self._block_rows = min(checkpoint_rows, _MAX_BLOCK_ROWS)
        self._full_blocks: list[list[pa.Array]] = []
        self._full_rows = 0
        self._block = self._new_block()
        self._i = 0
        self._limit = self._block_rows
        self._next_checkpoint = checkpoint_rows
        self._written_rows = -1
        self._closed = False
        self.checkpoint()

    @property
    def path(self) -> Path:
        """The Parquet file this writer maintains."""
        return self._path

    @property
    def columns(self) -> tuple[str, ...]:
        """Column names, in order."""
        return self._columns

    @property
    def rows(self) -> int:
        """Rows appended so far (in memory; the file holds :attr:`rows_written` of them)."""
        return self._full_rows + self._i

    @property
    def rows_written(self) -> int:
        """Rows in the file on disk, as of the last checkpoint."""
        return self._written_rows

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has been called."""
        return self._closed

    def _new_block(self) -> np.ndarray:
        """A fresh, uninitialised ``(block_rows, n_columns)`` float64 block."""
        return np.empty((self._block_rows, self._n_columns), dtype=np.float64)

    def append(self, row: np.ndarray) -> None:
        """Append one tick's values, in column order (1-D, ``len(columns)`` values).

        The values are copied (and cast to float64), so ``row`` may be reused by the caller.
        Every ``checkpoint_rows``-th call also writes the file, before returning.

        Raises:
            ValueError: if ``row`` has the wrong shape, or the log is closed.
        """
        if row.shape != self._row_shape:
            raise ValueError(f"row must have shape {self._row_shape}, got {row.shape}")
        i = self._i
        try:
            self._block[i] = row
        except IndexError:
            if self._closed:
                raise ValueError(f"append to a closed LogWriter ({self._path})") from None
            raise
        i += 1
        self._i = i
        if i == self._limit:
            self._boundary()

    def _boundary(self) -> None:
        """Slow path of :meth:`append`: start a new block and/or checkpoint.

        The bookkeeping is finished before the file is written, so a failed write (disk full)
        raises from this :meth:`append` but leaves the writer consistent: the row is kept and
        the next checkpoint is attempted ``checkpoint_rows`` rows later.
        """
        due = self.rows == self._next_checkpoint
        if self._i == self._block_rows:
            by_column = np.ascontiguousarray(self._block.T)
            arrays = [pa.array(column, type=pa.float64()) for column in by_column]
            fresh = self._new_block()
            self._full_blocks.append(arrays)
            self._full_rows += self._block_rows
            self._block = fresh
            self._i = 0
        if due:
            self._next_checkpoint += self._checkpoint_rows
        self._limit = min(self._block_rows, self._next_checkpoint - self._full_rows)
        if due:
            self.checkpoint()

    def to_table(self) -> pa.Table:
        """All rows so far as a pyarrow Table (full blocks shared, the partial block copied).

        The table stays valid after later appends: those never touch rows already in it.

        Raises:
            ValueError: if the log is closed (its rows are then only in the file).
        """
        if self._closed:
            raise ValueError(f"to_table of a closed LogWriter ({self._path}); use read_log_table")
        i = self._i
        columns = []
        for j in range(self._n_columns):
            chunks = [arrays[j] for arrays in self._full_blocks]
            if i:
                chunks.append(pa.array(self._block[:i, j], type=pa.float64()))
            columns.append(pa.chunked_array(chunks, type=pa.float64()))
        return pa.Table.from_arrays(columns, schema=self._schema)

    def checkpoint(self) -> None:
        """Write all rows so far to the file now (atomically; a no-op if nothing is new).

        Called automatically every ``checkpoint_rows`` rows and by :meth:`close`; call it
        yourself before a risky step, or from a signal handler's clean-up path.
        """
        if self._closed:
            raise ValueError(f"checkpoint of a closed LogWriter ({self._path})")
        rows = self.rows
        if rows == self._written_rows:
            return
        table = self.to_table()
        _replace_atomically(self._path, lambda tmp: pq.write_table(table, tmp, **_PARQUET_OPTIONS))
        self._written_rows = rows

    def close(self) -> None:
        """Write the final checkpoint and release the in-memory rows. Safe to call again."""
        if self._closed:
            return
        self.checkpoint()
        self._closed = True
        self._full_blocks = []
        self._full_rows = self._written_rows
        self._block = np.empty((0, self._n_columns), dtype=np.float64)
        self._i = 0
        self._limit = -1

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return (
            f"LogWriter({str(self._path)!r}, {self._n_columns} columns, {self.rows} rows, {state})"
        )


def read_log_table(path: str | os.PathLike[str], columns: Sequence[str] | None = None) -> pa.Table:
    """Read a flight log as a pyarrow Table (all columns, or only ``columns``)."""
    return pq.read_table(
        Path(path), columns=None if columns is None else list(columns), memory_map=True
    )


def read_log(
    path: str | os.PathLike[str], columns: Sequence[str] | None = None
) -> dict[str, np.ndarray]:
    """Read a flight log as ``{column name: 1-D array}``, in file column order.

    Each array is contiguous, writable and of the stored dtype (float64 for logs written by
    :class:`LogWriter`); a zero-row log gives empty arrays.
    """
    table = read_log_table(path, columns)
    out: dict[str, np.ndarray] = {}
    for name, column in zip(table.column_names, table.columns, strict=True):
        values = column.to_numpy()
        out[name] = values if values.flags.writeable else values.copy()
    return out


def _jsonable(obj: Any) -> Any:
    """Convert ``obj`` to plain JSON types: non-finite floats become None, numpy scalars and
    arrays become Python numbers and lists, tuples become lists."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    if isinstance(obj, dict):
        return {key: _jsonable(value) for key, value in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(value) for value in obj]
    if isinstance(obj, (np.ndarray, np.generic)):
        return _jsonable(obj.tolist())
    raise TypeError(f"cannot write {type(obj).__name__} to JSON: {obj!r}")


def write_json_atomic(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` as JSON (UTF-8, indent 2, trailing newline) so that ``path`` holds either
    its old content or the complete new one, never a partial file.

    NaN and infinities become ``null``; numpy scalars and arrays are written as numbers and
    lists. Raises TypeError for anything else JSON cannot hold, leaving ``path`` untouched.
    """
    text = json.dumps(_jsonable(obj), indent=2, ensure_ascii=False, allow_nan=False) + "\n"
    write_text_atomic(path, text)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) so that ``path`` holds either its old content or all of it."""
    _replace_atomically(Path(path), lambda tmp: tmp.write_text(text, encoding="utf-8"))


def read_json_if_any(path: str | os.PathLike[str]) -> Any:
    """The JSON in ``path``, or None if it is missing or unreadable (a run not yet written,
    or cut off while writing: what resume and scoring must tell from a complete one)."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
