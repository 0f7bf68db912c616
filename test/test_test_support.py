"""The tests' own code is code: shared helpers are imported from the ``pusupu_testing``
package, never found by path.

Checked statically over every Python file of src/, test/, bench/, examples/ and tools/: no
``sys.path`` change (``insert``, ``append``, ``extend``, ``+=`` or assignment), no import
of a test module or of a folder of helpers beside the tests, and
``importlib.util.spec_from_file_location`` only where ALLOWED says why (a file that is no
module of an installed package). The shared fixtures are the plugin's, not a conftest's.
No ``assert`` in a test file that holds for any value: ``len(x) >= 0``, a count, size or
stamp ``>= 0``, ``... or True``, an assert of a constant.
"""
from __future__ import annotations

import ast
import re
import textwrap
from pathlib import Path

import pytest

from pusupu_testing import fixtures
from pusupu_testing.source_tree import python_files

REPO = Path(__file__).resolve().parents[1]
# file -> why it loads a file by path
ALLOWED = {
    "bench/bench_recorder.py": "the recorder module as it was at another git revision (a copy in a temporary folder)",
    "test/test_venv_setup.py": "tools/bootstrap.py, a script run before any venv exists (no package)",
    "test/test_docs.py": "tools/docs_reference.py, the reference generator (tools/ holds scripts, no package)",
    "test/test_kernel_cache.py": "tools/<name>.py, the kernel-cache scripts (tools/ holds scripts, no package)",
}
SHARED_FIXTURES = ("ros_env", "spawn", "supervisors", "rclpy_context", "graph", "procs", "runs_root")


def _is_sys_path(node: ast.AST) -> bool:
    return isinstance(node, ast.Attribute) and node.attr == "path" and \
        isinstance(node.value, ast.Name) and node.value.id == "sys"


def path_hacks(source: str) -> list[tuple[int, str]]:
    """(line, text) of each ``sys.path`` change, import of a test module or helpers
    folder, and ``spec_from_file_location`` call in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            if _is_sys_path(node.func.value) and node.func.attr in ("insert", "append", "extend"):
                found.append((node.lineno, ast.unparse(node)))
        if isinstance(node, (ast.Assign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(_is_sys_path(t) for t in targets):
                found.append((node.lineno, ast.unparse(node)))
        if isinstance(node, ast.Call):
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            if name == "spec_from_file_location":
                found.append((node.lineno, ast.unparse(node)))
        modules = ([a.name for a in node.names] if isinstance(node, ast.Import)
                   else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
        for m in modules:
            parts = m.split(".")
            if any(p.startswith("test_") or p in ("conftest", "helpers") for p in parts):
                found.append((node.lineno, f"import {m}"))
    return found


# a name that holds a count, size, length or stamp: never below 0, so ">= 0" checks nothing
NEVER_NEGATIVE = re.compile(r"(^|_)(n|count|counts|len|length|size|stamp|stamp_ns|nbytes)(_|$)|^n_|_count$|^num_",
                            re.IGNORECASE)


def _never_negative(node: ast.AST) -> bool:
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "len":
        return True
    name = node.attr if isinstance(node, ast.Attribute) else node.id if isinstance(node, ast.Name) else None
    return name is not None and bool(NEVER_NEGATIVE.search(name))


def cannot_fail(source: str) -> list[tuple[int, str]]:
    """(line, text) of each ``assert`` in ``source`` that holds whatever the values: a
    constant, an ``or`` with a true constant, or ``X >= 0`` on a len() or a count, size,
    length or stamp (anywhere in the asserted expression: ``a or len(b) >= 0`` holds too)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Assert):
            continue
        test = node.test
        bad = isinstance(test, ast.Constant) and bool(test.value)
        for sub in ast.walk(test):
            if isinstance(sub, ast.BoolOp) and isinstance(sub.op, ast.Or) and any(
                    isinstance(v, ast.Constant) and v.value for v in sub.values):
                bad = True
            if isinstance(sub, ast.Compare):
                operands = [sub.left, *sub.comparators]
                for op, left, right in zip(sub.ops, operands, operands[1:]):
                    zero = isinstance(right, ast.Constant) and right.value == 0 and not isinstance(right.value, bool)
                    if isinstance(op, ast.GtE) and zero and _never_negative(left):
                        bad = True
        if bad:
            found.append((node.lineno, ast.unparse(node)))
    return found


def test_the_check_finds_each_kind_of_check_that_cannot_fail():
    source = textwrap.dedent("""
        assert True
        assert contents.truncated or n >= 0
        assert len(rows) >= 0
        assert msg.header.stamp >= 0
        assert n_messages >= 0, "count"
        assert ok or True
        assert 1 <= len(rows) >= 0
        assert len(rows) >= 1
        assert np.all(x >= 0)
        assert error >= 0.0 and n > 0
        assert counts == [0, 1]
    """)
    assert sorted(line for line, _ in cannot_fail(source)) == [2, 3, 4, 5, 6, 7, 8]


def test_no_test_asserts_what_cannot_fail():
    found = {}
    for p in python_files(REPO):
        rel = p.relative_to(REPO).as_posix()
        if p.name.startswith("test_") or "/pusupu_testing/" in rel:
            hits = cannot_fail(p.read_text())
            if hits:
                found[rel] = hits
    assert found == {}, "make each check one that can fail (the value it should be): " + repr(found)


def test_the_check_finds_each_kind_of_path_hack():
    source = textwrap.dedent("""
        import sys
        import importlib.util
        from pathlib import Path
        sys.path.insert(0, "helpers")
        sys.path.append("x")
        sys.path += ["y"]
        sys.path = ["z"]
        spec = importlib.util.spec_from_file_location("h", Path("test_graph_run.py"))
        from test_graph_run import TINY
        import helpers.talker
        from conftest import ros_env
        sys.path.index("fine")
        from pusupu_testing.scenarios import TINY
    """)
    assert sorted(line for line, _ in path_hacks(source)) == [5, 6, 7, 8, 9, 10, 11, 12]


def test_no_sys_path_changes_nor_tests_loaded_by_path():
    found = {}
    for p in python_files(REPO):
        rel = p.relative_to(REPO).as_posix()
        hits = path_hacks(p.read_text())
        if rel in ALLOWED:
            hits = [(line, text) for line, text in hits if "spec_from_file_location" not in text]
        if hits:
            found[rel] = hits
    assert found == {}, "import shared test code from pusupu_testing instead: " + repr(found)


@pytest.mark.parametrize("rel", sorted(ALLOWED))
def test_every_allowed_load_by_path_is_still_there(rel):
    """An entry of ALLOWED whose file no longer loads anything by path is stale."""
    assert "spec_from_file_location" in (REPO / rel).read_text(), rel


def test_shared_fixtures_are_the_plugins_alone(request):
    # registered by the pytest11 entry point of pusupu_testing's setup.py
    # (src/pusupu_testing/test uses them from a package's own test folder)
    assert request.config.pluginmanager.get_plugin("pusupu_testing") is fixtures
    redefined = []
    for p in python_files(REPO):
        if p.name == "conftest.py" or p.name.startswith("test_"):
            for node in ast.walk(ast.parse(p.read_text())):
                if isinstance(node, ast.FunctionDef) and node.name in SHARED_FIXTURES and any(
                        "fixture" in ast.unparse(d) for d in node.decorator_list):
                    redefined.append(f"{p.relative_to(REPO)}:{node.lineno} {node.name}")
    assert redefined == []
