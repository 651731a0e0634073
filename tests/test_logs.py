"""Tests of the crash-safe flight log and the atomic JSON writer (``flapnav.logs``)."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from flapnav import logs
from flapnav.logs import LogWriter, read_log, read_log_table, write_json_atomic

COLUMNS = ["t_s", "voltage_left_v", "current_left_a", "z_m"]


def expected_rows(n: int, n_columns: int = len(COLUMNS)) -> np.ndarray:
    """Row k, column j holds k + j/8 (exact in float64), so every value is checkable."""
    return np.arange(n, dtype=np.float64)[:, None] + np.arange(n_columns) / 8.0


def assert_file_rows(path: Path, n: int) -> None:
    """The file at ``path`` is a readable float64 log of COLUMNS with the first ``n`` rows."""
    table = pq.read_table(path)
    assert table.column_names == COLUMNS
    assert all(field.type == pa.float64() for field in table.schema)
    assert table.num_rows == n
    values = np.column_stack([table.column(name).to_numpy() for name in COLUMNS])
    np.testing.assert_array_equal(values.reshape(n, len(COLUMNS)), expected_rows(n))


def leftovers(directory: Path, keep: str) -> list[str]:
    """Names in ``directory`` other than ``keep`` (temporary files that were not cleaned up)."""
    return sorted(p.name for p in directory.iterdir() if p.name != keep)


def test_round_trip_keeps_every_value(tmp_path: Path) -> None:
    path = tmp_path / "log.parquet"
    rng = np.random.default_rng(1)
    values = rng.standard_normal((103, 3))
    values[5, 0] = np.nan
    values[6, 1] = np.inf
    values[7, 2] = -np.inf
    values[8, 0] = -0.0
    values[9, 1] = 5e-324
    with LogWriter(path, ["a_m", "b_s", "c_v"], checkpoint_rows=10) as log:
        for row in values:
            log.append(row)
    out = read_log(path)
    assert list(out) == ["a_m", "b_s", "c_v"]
    for j, name in enumerate(out):
        assert out[name].dtype == np.float64
        np.testing.assert_array_equal(out[name], values[:, j])
    assert math.copysign(1.0, out["a_m"][8]) == -1.0
    table = read_log_table(path)
    assert table.num_rows == 103
    np.testing.assert_array_equal(table.column("b_s").to_numpy(), values[:, 1])


@pytest.mark.parametrize(
    ("max_block_rows", "checkpoint_rows", "n"),
    [(16384, 7, 100), (5, 12, 61), (4, 4, 33), (3, 100, 250), (16384, 1, 9)],
)
def test_rows_and_checkpoints_at_expected_counts(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    max_block_rows: int,
    checkpoint_rows: int,
    n: int,
) -> None:
    """Blocks that do or do not line up with checkpoints: the file, read with pyarrow while
    the writer is open, always holds exactly the rows of the last checkpoint."""
    monkeypatch.setattr(logs, "_MAX_BLOCK_ROWS", max_block_rows)
    path = tmp_path / "log.parquet"
    rows = expected_rows(n)
    log = LogWriter(path, COLUMNS, checkpoint_rows=checkpoint_rows)
    assert log.rows == 0
    assert log.rows_written == 0
    assert_file_rows(path, 0)
    for k in range(n):
        log.append(rows[k])
        assert log.rows == k + 1
        written = (k + 1) // checkpoint_rows * checkpoint_rows
        assert log.rows_written == written
        if (k + 1) % checkpoint_rows == 0:
            assert_file_rows(path, written)
    assert pq.read_table(path).num_rows == n // checkpoint_rows * checkpoint_rows
    log.close()
    assert log.rows == n
    assert log.rows_written == n
    assert_file_rows(path, n)
    assert leftovers(tmp_path, "log.parquet") == []


def test_to_table_while_open_is_unaffected_by_later_appends(tmp_path: Path) -> None:
    rows = expected_rows(30)
    with LogWriter(tmp_path / "log.parquet", COLUMNS, checkpoint_rows=8) as log:
        for row in rows[:21]:
            log.append(row)
        table = log.to_table()
        for row in rows[21:]:
            log.append(row)
        assert table.num_rows == 21
        np.testing.assert_array_equal(table.column("z_m").to_numpy(), rows[:21, 3])
        assert log.to_table().num_rows == 30
    with pytest.raises(ValueError, match="closed"):
        log.to_table()


def test_append_copies_the_row(tmp_path: Path) -> None:
    path = tmp_path / "log.parquet"
    row = np.zeros(len(COLUMNS))
    with LogWriter(path, COLUMNS) as log:
        for k in range(5):
            row[:] = expected_rows(5)[k]
            log.append(row)
    assert_file_rows(path, 5)


def test_context_manager_closes_on_exception(tmp_path: Path) -> None:
    path = tmp_path / "log.parquet"
    rows = expected_rows(3)
    with pytest.raises(RuntimeError, match="crash"), LogWriter(path, COLUMNS) as log:
        for row in rows:
            log.append(row)
        raise RuntimeError("crash")
    assert log.closed
    assert_file_rows(path, 3)
    assert leftovers(tmp_path, "log.parquet") == []


def test_close_is_idempotent_and_append_after_close_raises(tmp_path: Path) -> None:
    path = tmp_path / "log.parquet"
    log = LogWriter(path, COLUMNS, checkpoint_rows=2)
    for row in expected_rows(3):
        log.append(row)
    log.close()
    log.close()
    assert log.closed
    assert log.rows == 3
    assert_file_rows(path, 3)
    with pytest.raises(ValueError, match="closed"):
        log.append(expected_rows(1)[0])
    with pytest.raises(ValueError, match="closed"):
        log.checkpoint()
    assert_file_rows(path, 3)
    assert "closed" in repr(log)


def test_existing_file_is_replaced_at_construction(tmp_path: Path) -> None:
    path = tmp_path / "log.parquet"
    with LogWriter(path, COLUMNS) as log:
        for row in expected_rows(4):
            log.append(row)
    with LogWriter(path, COLUMNS):
        assert_file_rows(path, 0)
    assert_file_rows(path, 0)


@pytest.mark.parametrize(
    "row",
    [np.zeros(3), np.zeros(5), np.zeros((1, 4)), np.zeros((4, 1)), np.float64(1.0)],
    ids=["short", "long", "row-2d", "column-2d", "scalar"],
)
def test_append_rejects_wrong_shape(tmp_path: Path, row: np.ndarray) -> None:
    with LogWriter(tmp_path / "log.parquet", COLUMNS) as log:
        with pytest.raises(ValueError, match="shape"):
            log.append(row)
        assert log.rows == 0


@pytest.mark.parametrize(
    "columns",
    [["a_m", "a_m"], ["a_m", ""], [], ["a_m", 3], "t_s"],
    ids=["duplicate", "empty-name", "no-columns", "not-a-string", "bare-string"],
)
def test_bad_column_names_raise(tmp_path: Path, columns: Any) -> None:
    path = tmp_path / "log.parquet"
    with pytest.raises(ValueError):
        LogWriter(path, columns)
    assert not path.exists()


@pytest.mark.parametrize("checkpoint_rows", [0, -5])
def test_bad_checkpoint_rows_raise(tmp_path: Path, checkpoint_rows: int) -> None:
    with pytest.raises(ValueError):
        LogWriter(tmp_path / "log.parquet", COLUMNS, checkpoint_rows=checkpoint_rows)


def test_failed_checkpoint_keeps_the_last_file_and_the_writer_usable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "log.parquet"
    rows = expected_rows(30)
    log = LogWriter(path, COLUMNS, checkpoint_rows=10)
    for row in rows[:19]:
        log.append(row)

    def disk_full(table: pa.Table, where: Path, **kwargs: object) -> None:
        Path(where).write_bytes(b"PAR1 half written")
        raise OSError("No space left on device")

    with monkeypatch.context() as patch:
        patch.setattr(pq, "write_table", disk_full)
        with pytest.raises(OSError, match="No space"):
            log.append(rows[19])
    assert log.rows == 20
    assert_file_rows(path, 10)
    assert leftovers(tmp_path, "log.parquet") == []
    for row in rows[20:]:
        log.append(row)
    assert_file_rows(path, 30)
    log.close()
    assert_file_rows(path, 30)


def test_interrupt_during_checkpoint_still_closes_with_every_row(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "log.parquet"
    rows = expected_rows(25)
    real_write_table = pq.write_table
    calls: list[int] = []

    def interrupted_once(table: pa.Table, where: Path, **kwargs: Any) -> None:
        calls.append(table.num_rows)
        if len(calls) == 2:
            raise KeyboardInterrupt
        real_write_table(table, where, **kwargs)

    monkeypatch.setattr(pq, "write_table", interrupted_once)
    with pytest.raises(KeyboardInterrupt), LogWriter(path, COLUMNS, checkpoint_rows=10) as log:
        for row in rows:
            log.append(row)
    assert calls == [0, 10, 10]
    assert log.rows == 10
    assert_file_rows(path, 10)
    assert leftovers(tmp_path, "log.parquet") == []


def test_read_log_columns_subset_and_writable_arrays(tmp_path: Path) -> None:
    path = tmp_path / "log.parquet"
    with LogWriter(path, COLUMNS) as log:
        for row in expected_rows(6):
            log.append(row)
    out = read_log(path, columns=["z_m", "t_s"])
    assert list(out) == ["z_m", "t_s"]
    np.testing.assert_array_equal(out["t_s"], np.arange(6.0))
    out["t_s"][0] = 42.0
    assert read_log_table(path, ["t_s"]).column_names == ["t_s"]


KILLED_WRITER = textwrap.dedent(
    """
    import os, signal, sys
    import numpy as np
    from flapnav.logs import LogWriter
    path, n = sys.argv[1], int(sys.argv[2])
    columns = {columns!r}
    log = LogWriter(path, columns, checkpoint_rows=1000)
    row = np.empty(len(columns))
    for k in range(n):
        row[:] = k + np.arange(len(columns)) / 8.0
        log.append(row)
    os.kill(os.getpid(), signal.SIGKILL)
    """
).format(columns=COLUMNS)


def run_killed_writer(path: Path, n: int) -> None:
    """Append ``n`` rows in a child process that then SIGKILLs itself (no clean-up runs)."""
    child = subprocess.run(
        [sys.executable, "-c", KILLED_WRITER, str(path), str(n)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert child.returncode == -signal.SIGKILL, child.stderr


def test_sigkill_leaves_the_last_checkpoint(tmp_path: Path) -> None:
    path = tmp_path / "log.parquet"
    run_killed_writer(path, 5500)
    assert_file_rows(path, 5000)
    out = read_log(path)
    np.testing.assert_array_equal(out["t_s"], np.arange(5000.0))
    assert leftovers(tmp_path, "log.parquet") == []


def test_sigkill_before_first_checkpoint_leaves_an_empty_log_with_schema(tmp_path: Path) -> None:
    path = tmp_path / "log.parquet"
    run_killed_writer(path, 500)
    table = pq.read_table(path)
    assert table.num_rows == 0
    assert table.schema == pa.schema([pa.field(name, pa.float64()) for name in COLUMNS])
    assert {name: values.size for name, values in read_log(path).items()} == dict.fromkeys(
        COLUMNS, 0
    )


def test_write_json_atomic_nonfinite_become_null(tmp_path: Path) -> None:
    path = tmp_path / "metrics.json"
    obj = {
        "status": "crashed",
        "terrain_rmse_m": float("nan"),
        "real_time_factor": float("inf"),
        "floor": -math.inf,
        "seed": np.int64(3),
        "reached_goal": np.bool_(False),
        "flight_time_s": np.float64(1.5),
        "terrain": [[0.0, 0.1, np.nan], (1.0, 2.0, 3.0)],
        "array": np.array([1.0, np.nan]),
        "nested": {"x": np.float32("nan")},
    }
    write_json_atomic(path, obj)
    text = path.read_text(encoding="utf-8")
    assert "NaN" not in text
    assert "Infinity" not in text
    assert text.endswith("}\n")
    assert text.startswith('{\n  "status": "crashed"')
    assert json.loads(text) == {
        "status": "crashed",
        "terrain_rmse_m": None,
        "real_time_factor": None,
        "floor": None,
        "seed": 3,
        "reached_goal": False,
        "flight_time_s": 1.5,
        "terrain": [[0.0, 0.1, None], [1.0, 2.0, 3.0]],
        "array": [1.0, None],
        "nested": {"x": None},
    }
    assert leftovers(tmp_path, "metrics.json") == []


def test_write_json_atomic_replaces_or_leaves_untouched(tmp_path: Path) -> None:
    path = tmp_path / "map.json"
    write_json_atomic(path, {"frame": "world", "units": "m", "terrain": []})
    write_json_atomic(path, {"frame": "world", "units": "m", "terrain": [[1.0, 2.0, 0.5]]})
    assert json.loads(path.read_text(encoding="utf-8"))["terrain"] == [[1.0, 2.0, 0.5]]
    with pytest.raises(TypeError):
        write_json_atomic(path, {"frame": object()})
    assert json.loads(path.read_text(encoding="utf-8"))["terrain"] == [[1.0, 2.0, 0.5]]
    assert leftovers(tmp_path, "map.json") == []
