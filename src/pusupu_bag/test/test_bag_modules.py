"""The bag package's shape: ROS-free (no rclpy, no message package imported), and each
module importing only the package's modules listed before it in ``pusupu_bag``'s
docstring (no circles), at the top."""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pusupu_bag

PACKAGE = Path(pusupu_bag.__file__).parent
# the order of pusupu_bag's docstring: a module may import those before it
ORDER = ["fast_mcap_reader", "fast_mcap_writer", "definitions", "metadata", "reader", "columns", "writer", "repair", "recorder_params"]


def test_importing_the_package_imports_no_ros():
    code = ("import sys, json, pusupu_bag; print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] == "
            "'rclpy' or m.split('.')[0].endswith('_msgs'))))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert json.loads(r.stdout) == []


def _imports(module: str) -> list[tuple[str, int, bool]]:
    """(pusupu_bag module imported, line, at the top level) of each import in ``module``."""
    tree = ast.parse((PACKAGE / f"{module}.py").read_text())
    top = set(map(id, tree.body))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("pusupu_bag"):
            names = [node.module] if node.module != "pusupu_bag" else [f"pusupu_bag.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names if a.name.startswith("pusupu_bag")]
        else:
            continue
        out += [(n.split(".")[1] if "." in n else "", node.lineno, id(node) in top) for n in names]
    return out


def test_every_module_is_in_the_documented_order():
    modules = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__")
    assert modules == sorted(ORDER)
    for m in ORDER:
        assert f":mod:`~pusupu_bag.{m}`" in pusupu_bag.__doc__, m


def test_modules_import_only_those_before_them_at_the_top():
    for i, module in enumerate(ORDER):
        for imported, line, at_top in _imports(module):
            assert imported in ORDER[:i], f"pusupu_bag.{module} line {line} imports pusupu_bag.{imported or '(package)'}"
            assert at_top, f"pusupu_bag.{module} line {line}: an import inside a function"


def test_modules_are_below_600_lines():
    for p in PACKAGE.glob("*.py"):
        assert len(p.read_text().splitlines()) < 600, p.name
