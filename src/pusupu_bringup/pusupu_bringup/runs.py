"""Run folders: every job writes into a new folder under ``runs/``.

``runs/latest`` is a symbolic link to the newest one, so a user can open
``runs/latest/summary.json`` without knowing the time stamp.
"""

from __future__ import annotations

import json
import os
import re
import time
import uuid
from pathlib import Path
from typing import Any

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


def _unwritable(quantity: str, path: Path, exc: OSError) -> InputError:
    return InputError(quantity, str(path), f"a folder that can be created and written ({exc.strerror or exc})")


def _check_writable(quantity: str, path: Path) -> None:
    """Refuse a folder no file can be written into (a read-only filesystem, /proc, rights)."""
    probe = path / f".pusupu-write-test-{os.getpid()}-{uuid.uuid4().hex}"
    try:
        fd = os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    except OSError as exc:
        raise _unwritable(quantity, path, exc) from None
    os.close(fd)
    os.unlink(probe)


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
    """Write ``summary`` as JSON (numpy values converted) and return the path."""
    path = Path(run_dir) / name
    path.write_text(json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n")
    return path
