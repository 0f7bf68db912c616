"""Run folders: every job writes into a new folder under ``runs/``.

``runs/latest`` is a symbolic link to the newest one, so a user can open
``runs/latest/summary.json`` without knowing the time stamp.
"""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path
from typing import Any

import numpy as np


def default_runs_root() -> Path:
    """``$PUSUPU_RUNS`` if set, else ``runs/`` in the current directory."""
    return Path(os.environ.get("PUSUPU_RUNS", "runs")).absolute()


def new_run_dir(name: str, out: str | Path | None = None) -> Path:
    """Create and return a new run folder.

    With ``out`` given, that folder is used (created if needed; it must be
    empty so that nothing recorded before is overwritten). Otherwise a folder
    ``runs/<YYYYmmdd-HHMMSS>-<name>`` is made and ``runs/latest`` updated.
    """
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "run"
    if out is not None:
        path = Path(out).absolute()
        if path.exists() and any(path.iterdir()):
            from pusupu_common.validation import InputError
            raise InputError("--out", str(path), "a new or empty folder (nothing is overwritten)")
        path.mkdir(parents=True, exist_ok=True)
        return path
    root = default_runs_root()
    root.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = root / f"{stamp}-{safe}"
    suffix = 1
    while path.exists():
        suffix += 1
        path = root / f"{stamp}-{safe}-{suffix}"
    path.mkdir()
    latest = root / "latest"
    tmp = root / f".latest-{os.getpid()}"
    if tmp.is_symlink() or tmp.exists():
        tmp.unlink()
    tmp.symlink_to(path.name)
    os.replace(tmp, latest)
    return path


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
