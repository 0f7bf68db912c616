"""Run folders and the files in them: every job writes into a new folder under ``runs/``.

``runs/latest`` is a symbolic link to the newest one, so a user can open
``runs/latest/summary.json`` without knowing the time stamp.

Nothing is ever overwritten, and nothing is left half written: an ``--out`` is a new
or empty folder (:func:`new_run_dir`) or a new file (:func:`new_file`), checked before
anything runs; every output file (summaries, figures, signals, tables, reports) is
written by :func:`write_atomic`, whole or not at all. A file that could not be written
(a full disk, a file-size limit) is a :class:`NotWritten` naming it.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import time
import uuid
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO, Any

import numpy as np

from pusupu_common.validation import InputError


def default_runs_root() -> Path:
    """``$PUSUPU_RUNS`` if set, else ``runs/`` in the current directory."""
    return Path(os.environ.get("PUSUPU_RUNS", "runs")).absolute()


def new_run_dir(name: str, out: str | Path | None = None) -> Path:
    """Create and return a new run folder.

    With ``out`` given, that folder is used (created if needed; it must be
    empty so that nothing recorded before is overwritten). Otherwise a folder
    ``runs/<YYYYmmdd-HHMMSS>-<name>`` is made and ``runs/latest`` updated.
    Race-free: the folder is claimed by ``mkdir`` itself (a name another run took
    in the same second gets the next suffix), and ``latest`` is replaced by a
    rename. A folder that cannot be made or written (a file, under a file, /proc,
    a read-only filesystem) is an InputError, before anything runs.
    """
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "run"
    if out is not None:
        path = Path(out).absolute()
        try:
            path.mkdir(parents=True)
        except FileExistsError:
            if not path.is_dir():
                raise InputError("--out", str(path), "a new or empty folder (this is a file)") from None
            if any(path.iterdir()):
                raise InputError("--out", str(path), "a new or empty folder (nothing is overwritten)") from None
        except OSError as exc:
            raise _unwritable("--out", path, exc) from None
        _check_writable("--out", path)
        return path
    root = default_runs_root()
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _unwritable("runs folder ($PUSUPU_RUNS)", root, exc) from None
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for suffix in range(1, 100000):
        path = root / (f"{stamp}-{safe}" if suffix == 1 else f"{stamp}-{safe}-{suffix}")
        try:
            path.mkdir()          # atomic: exactly one run gets this name
            break
        except FileExistsError:
            continue
        except OSError as exc:
            raise _unwritable("runs folder ($PUSUPU_RUNS)", root, exc) from None
    else:
        raise InputError("runs folder ($PUSUPU_RUNS)", str(root), f"fewer than 100000 runs named {safe!r} a second")
    _update_latest(root, path)
    return path


def _update_latest(root: Path, path: Path) -> None:
    """Point ``root/latest`` at ``path``: a uniquely named link renamed over it (atomic)."""
    tmp = root / f".latest-{os.getpid()}-{uuid.uuid4().hex}"
    tmp.symlink_to(path.name)
    try:
        os.replace(tmp, root / "latest")
    except OSError:
        tmp.unlink()
        raise


def _unwritable(quantity: str, path: Path, exc: OSError,
                allowed: str = "a folder that can be created and written") -> InputError:
    return InputError(quantity, str(path), f"{allowed} ({exc.strerror or exc})")


def _check_writable(quantity: str, path: Path, allowed: str = "a folder that can be created and written") -> None:
    """Refuse a folder no file can be written into (a read-only filesystem, /proc, rights)."""
    probe = path / f".pusupu-write-test-{os.getpid()}-{uuid.uuid4().hex}"
    try:
        fd = os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    except OSError as exc:
        raise _unwritable(quantity, path, exc, allowed) from None
    os.close(fd)
    os.unlink(probe)


def new_file(quantity: str, path: str | Path) -> Path:
    """``path`` as a new file to write (an ``--out FILE``): it must not exist (nothing is
    overwritten) and its folder must exist and take a new file. InputError naming
    ``quantity``, the path and what is allowed, before anything runs."""
    path = Path(path).absolute()
    allowed = "a new file in an existing, writable folder (nothing is overwritten)"
    if path.is_symlink() or path.exists():
        what = "a folder" if path.is_dir() else "a file"
        raise InputError(quantity, str(path), f"{allowed}; this is {what} that exists")
    if not path.parent.is_dir():
        raise InputError(quantity, str(path), f"{allowed}; {path.parent} is not a folder")
    try:
        _check_writable(quantity, path.parent)
    except InputError as exc:
        raise InputError(quantity, str(path), f"{allowed}; {path.parent} takes no new file "
                         f"({exc.allowed.rsplit('(', 1)[-1]}") from None
    return path


def check_writable_folder(quantity: str, path: str | Path, allowed: str) -> Path:
    """``path``, an existing folder a new file can be written into; else InputError."""
    path = Path(path)
    if not path.is_dir():
        raise InputError(quantity, str(path), allowed + "; it is not a folder")
    _check_writable(quantity, path, allowed)
    return path


def write_free_name(folder: str | Path, stem: str, suffix: str, content: bytes | str) -> Path:
    """``content`` as a new file ``folder/<stem><suffix>``, or ``<stem>-2<suffix>``, ... when
    that exists (the first free name; nothing is replaced); :func:`write_atomic`."""
    for n in range(1, 10000):
        path = Path(folder) / (f"{stem}{suffix}" if n == 1 else f"{stem}-{n}{suffix}")
        if os.path.lexists(path):
            continue
        try:
            return write_atomic(path, content, replace=False)
        except NotWritten as exc:
            if not isinstance(exc.cause, FileExistsError):       # taken meanwhile: the next name
                raise
    raise InputError("folder", str(folder), f"fewer than 10000 files {stem}*{suffix}")


class NotWritten(OSError):
    """Output files that could not be written (``paths``); each is absent, or as it was
    before, never truncated. ``errno``/``strerror``: the first failure's; ``written``: what
    the call that failed did write (e.g. the figures that fit)."""

    def __init__(self, paths: Iterable[str | Path], cause: OSError, written: Any = None):
        self.paths = [Path(p) for p in paths]
        self.cause = cause
        self.written = written
        super().__init__(cause.errno, f"{cause.strerror or cause}; not written: "
                         + ", ".join(str(p) for p in self.paths))


def write_atomic(path: str | Path, content: bytes | str | Callable[[IO[bytes]], Any], replace: bool = True) -> Path:
    """Write ``path`` whole or not at all: ``content`` (bytes, text as UTF-8, or a function
    writing into a binary file) goes into a new temporary file in the same folder
    (``.<name>.<random>.partial``), flushed to the disk, then renamed to ``path``, so that
    a reader (or a full disk) never sees part of it. ``replace=False``: ``path`` must not
    exist, and an existing file is never replaced (the temporary file is linked to it).
    Any OSError (ENOSPC, EFBIG, EROFS, ...) removes the temporary file and raises
    :class:`NotWritten` naming ``path``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:12]}.partial")
    try:
        fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY | getattr(os, "O_CLOEXEC", 0), 0o644)
    except OSError as exc:
        raise NotWritten([path], exc) from exc
    try:
        with open(fd, "wb") as f:
            if callable(content):
                content(f)
            else:
                f.write(content.encode("utf-8") if isinstance(content, str) else content)
            f.flush()
            os.fsync(f.fileno())
        if replace:
            os.replace(tmp, path)
        else:
            _link_new(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, NotWritten):
            raise NotWritten([path], exc) from exc
        raise
    return path


def _link_new(tmp: Path, path: Path) -> None:
    """``tmp`` renamed to ``path`` only if ``path`` does not exist (a hard link, which fails
    on an existing name, then the temporary name removed)."""
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise
    except OSError as exc:              # no hard links here (some FUSE or FAT mounts)
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EMLINK, errno.EXDEV):
            raise
        if os.path.lexists(path):
            raise FileExistsError(errno.EEXIST, os.strerror(errno.EEXIST), str(path)) from None
        os.rename(tmp, path)
        return
    os.unlink(tmp)


class Writes:
    """The output files of one job, each written whole or not at all: a write that fails
    (:class:`NotWritten`) is noted and the job goes on with the next, so that everything
    that fits is kept and, at the end, :attr:`lost` names every file that is missing."""

    def __init__(self):
        self.lost: list[Path] = []
        self.first: NotWritten | None = None

    def __call__(self, write: Callable[..., Any], *args, **kwargs) -> Any:
        """``write(*args, **kwargs)``; its result, or on NotWritten what it did write."""
        try:
            return write(*args, **kwargs)
        except NotWritten as exc:
            self.lost += exc.paths
            self.first = self.first or exc
            return exc.written

    def message(self) -> str:
        """What was lost and why, for stderr ("" when nothing was)."""
        if not self.lost:
            return ""
        cause = self.first.cause
        why = "the disk is full" if cause.errno == errno.ENOSPC else (cause.strerror or str(cause))
        return f"the results are incomplete ({why}); not written: " + ", ".join(str(p) for p in self.lost)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_summary(run_dir: Path, summary: dict, name: str = "summary.json") -> Path:
    """Write ``summary`` as JSON (numpy values converted; :func:`write_atomic`) and return
    the path."""
    return write_atomic(Path(run_dir) / name, json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n")


def write_text(path: str | Path, text: str) -> Path:
    """A text output (a table, a report): :func:`write_atomic`."""
    return write_atomic(path, text)


# --------------------------------------------------------------------------- a graph run's configuration copies

#: ``<run>/config/``: the scenario a graph run validated, and its geometry file when it named one
SCENARIO_COPY = "scenario.yaml"
GEOMETRY_COPY = "geometry.yaml"
# the first line of the scenario copy, followed by the path of the scenario the run was given
SCENARIO_COPY_HEAD = "# the scenario of this run, as validated: "


def scenario_source_of_copy(path: str | Path) -> Path | None:
    """The scenario file a run's ``config/scenario.yaml`` is the copy of (from its first
    line, :meth:`pusupu_bringup.graph_params.ConfigSnapshot.write`), or None when the file
    has no such line. A scenario's name is its file's stem, so this is where a run folder
    keeps it."""
    with open(path, encoding="utf-8") as f:
        first = f.readline().rstrip("\n")
    return Path(first[len(SCENARIO_COPY_HEAD):]) if first.startswith(SCENARIO_COPY_HEAD) else None
