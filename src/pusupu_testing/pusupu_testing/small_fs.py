"""Small filesystems for the tests of what a job writes: a tmpfs mounted inside the test
(a full disk, a read-only filesystem), unmounted after it, and a child process with a
file-size limit (RLIMIT_FSIZE). Mounting needs root: a test that cannot mount is skipped
and says why."""
from __future__ import annotations

import contextlib
import errno
import os
import resource
import signal
import subprocess
from pathlib import Path

import pytest


@contextlib.contextmanager
def tmpfs(path: Path, size_bytes: int = 1 << 20, read_only: bool = False):
    """A tmpfs of ``size_bytes`` mounted at ``path`` (created) for the ``with`` block."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    opts = f"size={int(size_bytes)},mode=0777" + (",ro" if read_only else "")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "pusupu-test", str(path)], capture_output=True,
                       text=True, timeout=60)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs at {path} (mount: {r.stderr.strip() or r.returncode}); "
                    "this test needs root to make a small filesystem")
    try:
        yield path
    finally:
        subprocess.run(["umount", str(path)], capture_output=True, timeout=60, check=True)


def fill(folder: Path) -> Path:
    """Fill the filesystem of ``folder`` to the last byte (a file of zeros); the file."""
    filler = Path(folder) / "filler"
    fd = os.open(filler, os.O_CREAT | os.O_WRONLY | os.O_TRUNC, 0o600)
    try:
        for size in (1 << 16, 4096, 512, 1):       # large chunks, then whatever is left below one
            chunk = bytes(size)
            while True:
                try:
                    os.write(fd, chunk)
                except OSError as exc:
                    if exc.errno != errno.ENOSPC:
                        raise
                    break
    finally:
        os.close(fd)
    return filler


def file_size_limited(limit_bytes: int):
    """A ``preexec_fn`` for subprocess: files of at most ``limit_bytes`` (a larger write
    fails with EFBIG instead of killing the process with SIGXFSZ)."""
    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (int(limit_bytes), int(limit_bytes)))
    return preexec


def leftovers(folder: Path) -> list[str]:
    """Files under ``folder`` that are empty or temporary (a write cut short)."""
    out = []
    for p in Path(folder).rglob("*"):
        if p.is_file() and not p.is_symlink() and p.name != "filler":
            if p.stat().st_size == 0 or p.name.endswith(".partial") or ".tmp" in p.name:
                out.append(str(p))
    return sorted(out)

