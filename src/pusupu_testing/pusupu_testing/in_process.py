"""A command's ``main`` run in the test's own process, looking from outside as a run of
its console script would: for the checks of what a command reads, writes and says, where
the process boundary is not what is tested (a fresh interpreter costs a second or more)."""
from __future__ import annotations

import contextlib
import io
import os
import subprocess

from pusupu_testing.refusals import exit_code


def run_main(main, argv: list, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """``main(argv)`` (each argument as ``str``) with ``env`` set in os.environ for the
    call; its exit code (returned, or argparse's SystemExit) and what it printed on
    sys.stdout and sys.stderr, as a CompletedProcess."""
    argv = [str(a) for a in argv]
    out, err = io.StringIO(), io.StringIO()
    saved = {k: os.environ.get(k) for k in (env or {})}
    os.environ.update(env or {})
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = exit_code(main, argv)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return subprocess.CompletedProcess(argv, code, out.getvalue(), err.getvalue())
