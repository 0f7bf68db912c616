"""How a refused input looks from outside: exit code 2, a message that names what was
wrong (every one of ``words``), no traceback, and nothing written."""
from __future__ import annotations

from pathlib import Path


def assert_refused(code: int, err: str, *words: str) -> None:
    """Exit code ``code`` is 2 and the error text ``err`` holds each of ``words`` and no
    traceback."""
    assert code == 2, (code, err)
    assert "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)


def assert_process_refused(result, *words: str) -> None:
    """``assert_refused`` for a finished subprocess (its returncode and stderr)."""
    assert_refused(result.returncode, result.stderr, *words)


def refused(capsys, code: int, *words: str) -> str:
    """``assert_refused`` for a ``main()`` run in this process, whose stderr ``capsys``
    captured; argparse's and our refusals both say ``error:``. The error text."""
    err = capsys.readouterr().err
    assert_refused(code, err, "error:", *words)
    return err


def exit_code(main, argv: list[str]) -> int:
    """``main(argv)`` run in this process: its exit code, returned or, as argparse's
    refusals do, raised as SystemExit."""
    try:
        return int(main(argv) or 0)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1


def nothing_written(runs_root: Path, *outs: Path) -> None:
    """No run folder under ``runs_root`` (absent or empty) and none of ``outs`` exists."""
    assert not runs_root.exists() or not any(runs_root.iterdir()), sorted(runs_root.iterdir())
    for out in outs:
        assert not out.exists(), out
