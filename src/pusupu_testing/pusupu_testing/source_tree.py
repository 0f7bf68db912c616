"""The repository's Python files, for the tests that read the code itself (private
names, path hacks): every ``.py`` under src/, test/, bench/, examples/ and tools/, without
the venv and colcon's build, install and log folders."""
from __future__ import annotations

from pathlib import Path

TREES = ("src", "test", "bench", "examples", "tools")
SKIP = {".venv", "build", "install", "log", "__pycache__"}


def python_files(repo: Path) -> list[Path]:
    """The Python files of the checkout at ``repo``, sorted by tree, then path."""
    files = []
    for top in TREES:
        for p in sorted((repo / top).rglob("*.py")):
            if not SKIP.intersection(p.relative_to(repo).parts):
                files.append(p)
    return files
