"""CONTRIBUTING.md, "Private stays private": no module uses another of our modules'
private (``_name``) members; one that needs it gets a public name.

Checked statically over every Python file of src/, test/, bench/, examples/ and tools/:
``from <our module> import _name``, ``name._private`` and ``setattr(name, "_private", ...)``
(monkeypatching too) where ``name`` was imported from one of our packages (``pusupu*`` or
a relative import). A private attribute of an object (``obj._x``) cannot be told apart
statically from the object's own module using it; reviews catch those.
"""
from __future__ import annotations

import ast
from pathlib import Path

from pusupu_testing.source_tree import python_files

REPO = Path(__file__).resolve().parents[1]


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _ours(node: ast.ImportFrom | ast.Import, module: str | None) -> bool:
    if isinstance(node, ast.ImportFrom) and node.level > 0:
        return True
    return (module or "").split(".")[0].startswith("pusupu")


def private_uses(source: str) -> list[tuple[int, str]]:
    """(line, text) of each use of another of our modules' private names in ``source``."""
    tree = ast.parse(source)
    imported: set[str] = set()          # names bound by importing one of our modules or members
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and _ours(node, node.module):
            for a in node.names:
                if _private(a.name):
                    found.append((node.lineno, f"from {'.' * node.level}{node.module or ''} import {a.name}"))
                imported.add(a.asname or a.name)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if _ours(node, a.name):
                    imported.add(a.asname or a.name.split(".")[0])
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            root = node.value
            while isinstance(root, ast.Attribute):        # pkg.module._name
                root = root.value
            if isinstance(root, ast.Name) and root.id in imported:
                found.append((node.lineno, ast.unparse(node)))
        elif (isinstance(node, ast.Call) and isinstance(node.func, (ast.Name, ast.Attribute))
              and (node.func.id if isinstance(node.func, ast.Name) else node.func.attr) == "setattr"
              and len(node.args) >= 2 and isinstance(node.args[0], ast.Name)
              and node.args[0].id in imported and isinstance(node.args[1], ast.Constant)
              and isinstance(node.args[1].value, str) and _private(node.args[1].value)):
            found.append((node.lineno, ast.unparse(node)))
    return sorted(found)


def test_the_check_finds_each_form():
    planted = ("from pusupu_bringup import report, compare\n"
               "from pusupu_analysis.report import _HEAD\n"
               "from .sibling import _helper\n"
               "import pusupu_bringup.supervisor as sup\n"
               "import pusupu_bringup.supervisor\n"
               "x = report._HEAD + sup._PB + pusupu_bringup.supervisor._DG\n"
               "monkeypatch.setattr(compare, '_run', None)\n"
               "setattr(compare, '_run', None)\n")
    assert [line for line, _ in private_uses(planted)] == [2, 3, 6, 6, 6, 7, 8]
    allowed = ("import os\nfrom collections import namedtuple as _nt\n"
               "from pusupu_bringup import report\n"
               "x = os._exit, report.__name__, report.ERROR_CAPTURE_SCRIPT, self._own\n"
               "monkeypatch.setattr(report, 'public', None)\n")
    assert private_uses(allowed) == []


def test_no_module_uses_another_modules_private_names():
    files = python_files(REPO)
    assert len(files) > 100          # the trees were found
    bad = [f"{p.relative_to(REPO)}:{line}: {text}" for p in files
           for line, text in private_uses(p.read_text(encoding="utf-8"))]
    assert bad == [], "private names used across modules (give them a public name):\n" + "\n".join(bad)
