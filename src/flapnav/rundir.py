"""Output folders and files, checked before the work starts and never mixed between runs.

A command's output folder is claimed for one kind of run (``flight``, ``sweep``, ``stand``,
...): a hidden marker names the kind. A folder that holds a run of another kind, or files
that are no flapnav run at all, is refused; one of the same kind is emptied first (a sweep
or a benchmark, which resume, keeps its trials). Paths that cannot be written (a file in the
way, a read-only parent) are refused at once, with a :class:`ConfigError` naming the path.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from flapnav.config import ConfigError

MARKER = ".flapnav-run"
RESULT_FILES = frozenset({"metrics.json", "summary.json", "sweep.json"})  # unmarked older runs


def _probe(folder: Path, path: Path, what: str) -> None:
    """Refuse ``path`` unless a folder can be made in ``folder`` (made and removed at once:
    permissions alone do not tell, e.g. for root or on a read-only file system)."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".flapnav-probe-", dir=folder))
    except OSError as err:
        raise ConfigError(str(path), what, f"cannot write in {folder}: {err.strerror}") from None


def _writable_ancestor(path: Path, what: str) -> None:
    """Refuse ``path`` if a file stands in its way or its nearest existing folder is read-only."""
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(str(path), what, f"{parent} is a file, not a folder")
            _probe(parent, path, what)
            return


def run_kind(path: Path) -> str | None:
    """The kind of run the folder ``path`` holds, or None if it holds none."""
    try:
        return (path / MARKER).read_text(encoding="utf-8").strip() or None
    except OSError:
        return None


def _visible(path: Path) -> list[Path]:
    """The entries of ``path`` that are not hidden (hidden ones are markers and temporaries)."""
    return [entry for entry in path.iterdir() if not entry.name.startswith(".")]


def _foreign(path: Path) -> bool:
    """Whether the unmarked folder ``path`` holds files and none of a flapnav run's results."""
    entries = _visible(path)
    return bool(entries) and not any(entry.name in RESULT_FILES for entry in entries)


def check_output_dir(path: str | Path, kind: str, *, what: str = "--out") -> Path:
    """Refuse ``path`` as the output folder of a ``kind`` run without touching anything."""
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise ConfigError(str(path), what, "is a file, not a folder")
        _probe(path, path, what)
        found = run_kind(path)
        if found is not None and found != kind:
            raise ConfigError(
                str(path), what, f"holds a {found} run, not a {kind} run: choose another folder"
            )
        if found is None and _foreign(path):
            raise ConfigError(
                str(path), what, f"is not empty and holds no flapnav {kind} run: choose another"
            )
        return path
    _writable_ancestor(path, what)
    return path


def claim_output_dir(path: str | Path, kind: str, *, resume: bool = False) -> Path:
    """Check ``path`` (:func:`check_output_dir`), create it, empty it unless ``resume``, mark
    it as a ``kind`` run."""
    path = check_output_dir(path, kind)
    if path.exists() and not resume:
        for entry in _visible(path):
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
    try:
        path.mkdir(parents=True, exist_ok=True)
        (path / MARKER).write_text(f"{kind}\n", encoding="utf-8")
    except OSError as err:
        raise ConfigError(str(path), "--out", f"cannot be written: {err.strerror}") from None
    return path


def check_output_file(path: str | Path, *, what: str = "--out") -> Path:
    """Refuse ``path`` as an output file (a folder there, a file in the way, read-only)."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(str(path), what, "is a folder, not a file")
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(str(path), what, "cannot be overwritten")
    _writable_ancestor(path, what)
    return path
