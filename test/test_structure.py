"""The structure of the product code, held: no package above 30 % of the product lines, no
product file above 600 lines, no import circle (between packages and between modules),
each package importing only the pusupu and ROS packages its package.xml declares, the
ROS-free modules importing no ROS, and imports inside functions only with a
``# lazy: <measured cost>`` comment.

tools/structure_report.py measures (its docstring defines each rule; run it to see the
figures); this test runs it on the repository and on planted trees, and fails on every
offender that ``KNOWN`` does not tolerate, listing them all (file:line, what).
"""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
REPORT = REPO / "tools" / "structure_report.py"
KINDS = ("share", "file_lines", "circle", "undeclared", "layering", "ros_import", "lazy")

# Offenders that are being removed elsewhere and are tolerated until then: (file, kind) for
# every offender of that kind in the file, or (file, kind, target) for one imported module
# (or the circle's text). Empty it as they go: test_known_offenders_still_offend fails on an
# entry that no longer matches anything, so the list cannot outlive its offenders.
KNOWN: list[tuple[str, ...]] = []


def measure(root: Path) -> dict:
    """tools/structure_report.py's figures and offenders of the tree at ``root``."""
    out = subprocess.run([sys.executable, str(REPORT), "--root", str(root), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def tolerated(offender: dict) -> bool:
    return any(k[0] == offender["file"] and k[1] == offender["kind"] and (len(k) == 2 or k[2] == offender["target"])
               for k in KNOWN)


def listing(offenders: list[dict]) -> str:
    return "\n".join(f"  {o['file']}:{o['line']}: {o['what']}" for o in offenders)


@pytest.fixture(scope="module")
def report() -> dict:
    return measure(REPO)


@pytest.mark.parametrize("kind", KINDS)
def test_no_offender_beyond_the_known(report, kind):
    found = [o for o in report["offenders"] if o["kind"] == kind and not tolerated(o)]
    assert not found, f"{len(found)} '{kind}' offender(s) (rules: tools/structure_report.py):\n{listing(found)}"


def test_known_offenders_still_offend(report):
    stale = [k for k in KNOWN
             if not any(k[0] == o["file"] and k[1] == o["kind"] and (len(k) == 2 or k[2] == o["target"])
                        for o in report["offenders"])]
    assert not stale, "KNOWN entries that match no offender any more (remove them):\n" + "\n".join(map(str, stale))


def test_known_offenders_are_real_kinds_and_files():
    for k in KNOWN:
        assert k[1] in KINDS and len(k) in (2, 3) and (REPO / k[0]).is_file(), k


def test_the_figures_cover_every_product_package(report):
    packages = {p.name for p in (REPO / "src").iterdir() if (p / p.name / "__init__.py").is_file()}
    assert set(report["package_lines"]) == packages - {"pusupu_testing"}
    assert report["total_lines"] == sum(report["package_lines"].values())


# ---------------------------------------------------------------- planted trees
PACKAGE_XML = """<?xml version="1.0"?>
<package format="3">
  <name>{name}</name>
{deps}</package>
"""


def write_tree(root: Path, packages: dict[str, dict]) -> None:
    """``packages``: name -> {"deps": [...], "modules": {file name: source}}."""
    for name, spec in packages.items():
        code = root / "src" / name / name
        code.mkdir(parents=True)
        (code.parent / "package.xml").write_text(PACKAGE_XML.format(
            name=name, deps="".join(f"  <exec_depend>{d}</exec_depend>\n" for d in spec.get("deps", []))))
        (code / "__init__.py").write_text("")
        for fname, source in spec.get("modules", {}).items():
            (code / fname).write_text(textwrap.dedent(source))


def offenders_of(report: dict, kind: str) -> set[tuple[str, int]]:
    return {(o["file"], o["line"]) for o in report["offenders"] if o["kind"] == kind}


def balanced(n_packages: int = 5) -> dict[str, dict]:
    """Small clean packages of equal size (no share above 30 %), layered as ours."""
    names = ["pusupu_common", "pusupu_dynamics", "pusupu_scenarios", "pusupu_sim", "pusupu_bringup"][:n_packages]
    return {n: {"deps": [], "modules": {"filler.py": "x = 1\n" * 50}} for n in names}


def test_a_clean_tree_has_no_offender(tmp_path):
    tree = balanced()
    tree["pusupu_dynamics"]["deps"] = ["pusupu_common", "pusupu_ros", "rclpy", "sensor_msgs"]
    tree["pusupu_dynamics"]["modules"].update({
        "core.py": "import math\nfrom pusupu_common import filler\n",
        # a node module may import ROS; the lazy import gives its measured cost
        "planner_node.py": "import rclpy\nfrom sensor_msgs.msg import JointState\n"
                           "def f():\n    import scipy.signal  # lazy: scipy.signal costs ~2 s at start-up\n",
        "typed.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pusupu_dynamics import core\n",
    })
    write_tree(tmp_path, tree)
    r = measure(tmp_path)
    assert r["offenders"] == [], listing(r["offenders"])
    assert r["in_function_imports"] == {"total": 1, "lazy": 1, "by_package": {
        "pusupu_bringup": 0, "pusupu_common": 0, "pusupu_dynamics": 1, "pusupu_scenarios": 0, "pusupu_sim": 0}}


def test_a_package_above_30_percent_is_reported(tmp_path):
    tree = balanced(3)
    tree["pusupu_scenarios"]["modules"]["big.py"] = "x = 1\n" * 60
    write_tree(tmp_path, tree)
    r = measure(tmp_path)
    assert offenders_of(r, "share") == {("src/pusupu_scenarios", 0)}, listing(r["offenders"])
    assert r["largest_package"] == "pusupu_scenarios" and r["largest_share"] == pytest.approx(110 / 210)


def test_every_file_above_600_lines_is_reported(tmp_path):
    tree = balanced()
    tree["pusupu_sim"]["modules"]["long.py"] = "x = 1\n" * 601
    tree["pusupu_common"]["modules"]["longer.py"] = "x = 1\n" * 700
    tree["pusupu_common"]["modules"]["limit.py"] = "x = 1\n" * 600
    write_tree(tmp_path, tree)
    r = measure(tmp_path)
    assert offenders_of(r, "file_lines") == {("src/pusupu_sim/pusupu_sim/long.py", 601),
                                             ("src/pusupu_common/pusupu_common/longer.py", 700)}
    assert r["largest_file"] == {"file": "src/pusupu_common/pusupu_common/longer.py", "lines": 700}


def test_every_import_circle_is_reported_with_each_hop(tmp_path):
    tree = balanced()
    tree["pusupu_sim"]["modules"].update({
        "a.py": "from . import b\n",
        "b.py": "def f():\n    from pusupu_sim import a  # lazy: measured 3 s\n",   # a function-level hop counts
        "c.py": "from pusupu_sim.d import x\n",
        "d.py": "x = 1\nfrom .c import *\n",
    })
    tree["pusupu_sim"]["deps"] = ["pusupu_common"]
    tree["pusupu_common"]["modules"]["up.py"] = "import pusupu_sim.a\n"    # packages: common <-> sim
    tree["pusupu_common"]["modules"]["down.py"] = "from pusupu_sim import d\n"
    tree["pusupu_sim"]["modules"]["use.py"] = "from pusupu_common import up\n"
    write_tree(tmp_path, tree)
    r = measure(tmp_path)
    circles = [o for o in r["offenders"] if o["kind"] == "circle"]
    assert sorted(o["target"] for o in circles) == [
        "pusupu_common -> pusupu_sim -> pusupu_common",
        "pusupu_sim.a -> pusupu_sim.b -> pusupu_sim.a",
        "pusupu_sim.c -> pusupu_sim.d -> pusupu_sim.c"], listing(circles)
    hop = next(o for o in circles if o["target"].startswith("pusupu_sim.a"))
    assert "src/pusupu_sim/pusupu_sim/b.py:2" in hop["what"] and "src/pusupu_sim/pusupu_sim/a.py:1" in hop["what"]
    assert r["module_circles"] == [["pusupu_sim.a", "pusupu_sim.b", "pusupu_sim.a"],
                                   ["pusupu_sim.c", "pusupu_sim.d", "pusupu_sim.c"]]


def test_type_checking_imports_and_parent_packages_make_no_circle(tmp_path):
    tree = balanced()
    tree["pusupu_sim"]["modules"].update({
        "__init__.py": "from .a import *\n",
        # pusupu_sim.c runs pusupu_sim/__init__ first, which imports a: no circle (a partly
        # initialised package is fine), so importing pkg.mod adds no edge to pkg
        "a.py": "from typing import TYPE_CHECKING\nimport pusupu_sim.c\nif TYPE_CHECKING:\n    from . import b\n",
        "b.py": "from . import a\n",
        "c.py": "x = 1\n",
    })
    write_tree(tmp_path, tree)
    r = measure(tmp_path)
    assert offenders_of(r, "circle") == set(), listing(r["offenders"])


def test_every_undeclared_import_is_reported(tmp_path):
    tree = balanced()
    tree["pusupu_sim"]["deps"] = ["pusupu_common"]
    tree["pusupu_sim"]["modules"].update({
        "a.py": "from pusupu_common import filler\nfrom pusupu_dynamics import filler as f2\n",
        "b.py": "def f():\n    import pusupu_scenarios.filler  # lazy: 1 s\n",
        "c.py": "from rosgraph_msgs.msg import Clock\n",
    })
    write_tree(tmp_path, tree)
    r = measure(tmp_path)
    assert offenders_of(r, "undeclared") == {("src/pusupu_sim/pusupu_sim/a.py", 2),
                                             ("src/pusupu_sim/pusupu_sim/b.py", 2),
                                             ("src/pusupu_sim/pusupu_sim/c.py", 1)}, listing(r["offenders"])


def test_declaring_a_higher_layer_or_a_circle_of_declarations_is_reported(tmp_path):
    tree = balanced()
    tree["pusupu_plant_sim"] = {"deps": ["pusupu_dynamics"], "modules": {"filler.py": "x = 1\n" * 50}}
    tree["pusupu_common"]["deps"] = ["pusupu_sim", "pusupu_bringup"]     # layer 0 declares layers 3, 4
    tree["pusupu_sim"]["deps"] = ["pusupu_scenarios"]                    # downwards: fine
    tree["pusupu_dynamics"]["deps"] = ["pusupu_plant_sim"]               # a circle inside layer 1
    write_tree(tmp_path, tree)
    r = measure(tmp_path)
    layering = sorted((o["file"], o["target"]) for o in r["offenders"] if o["kind"] == "layering")
    assert layering == [("src/pusupu_common/package.xml", "pusupu_bringup"),
                        ("src/pusupu_common/package.xml", "pusupu_sim"),
                        ("src/pusupu_dynamics/package.xml", "pusupu_plant_sim")], listing(r["offenders"])
    circle = next(o for o in r["offenders"] if o["target"] == "pusupu_plant_sim")
    assert "pusupu_dynamics -> pusupu_plant_sim -> pusupu_dynamics" in circle["what"]


def test_every_ros_import_of_a_ros_free_module_is_reported(tmp_path):
    tree = balanced()
    tree["pusupu_dynamics"]["deps"] = ["rclpy", "sensor_msgs", "pusupu_ros"]
    tree["pusupu_common"]["deps"] = ["std_msgs"]
    tree["pusupu_dynamics"]["modules"].update({
        "core.py": "import numpy\nimport rclpy.node\n",
        "other.py": "def f():\n    from sensor_msgs.msg import JointState  # lazy: 9 ms\n",
        "more.py": "from pusupu_ros import lockstep\n",
        "planner_node.py": "import rclpy\nfrom sensor_msgs.msg import JointState\n",   # a node module may
    })
    tree["pusupu_common"]["modules"]["bad.py"] = "from std_msgs.msg import Int64\n"
    write_tree(tmp_path, tree)
    r = measure(tmp_path)
    assert offenders_of(r, "ros_import") == {("src/pusupu_dynamics/pusupu_dynamics/core.py", 2),
                                             ("src/pusupu_dynamics/pusupu_dynamics/other.py", 2),
                                             ("src/pusupu_dynamics/pusupu_dynamics/more.py", 1),
                                             ("src/pusupu_common/pusupu_common/bad.py", 1),
                                             ("src/pusupu_common/package.xml", 0)}, listing(r["offenders"])


def test_every_import_inside_a_function_without_a_measured_lazy_comment_is_reported(tmp_path):
    tree = balanced()
    tree["pusupu_sim"]["modules"]["lazy.py"] = '''\
        import os


        def plain():
            import json


        def no_figure():
            import scipy  # lazy: it is slow


        def above():
            # lazy: scipy.signal costs ~2 s at start-up
            import scipy.signal


        def on_the_line():
            import numba  # lazy: numba costs 0.9 s


        class K:
            def method(self):
                from collections import (OrderedDict,
                                         defaultdict)   # lazy: 3 ms (a multi-line import)

            def two(self):
                import csv
                import zipfile
        '''
    write_tree(tmp_path, tree)
    r = measure(tmp_path)
    f = "src/pusupu_sim/pusupu_sim/lazy.py"
    assert offenders_of(r, "lazy") == {(f, 5), (f, 9), (f, 27), (f, 28)}, listing(r["offenders"])
    assert r["in_function_imports"]["total"] == 7 and r["in_function_imports"]["lazy"] == 4


def test_the_report_prints_the_figures(tmp_path):
    write_tree(tmp_path, balanced())
    out = subprocess.run([sys.executable, str(REPORT), "--root", str(tmp_path)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert "product code: 10 modules, 250 lines" in out.stdout
    assert "largest package: pusupu_bringup (20.0%; limit 30%)" in out.stdout
    assert "import circles: 0 between modules, 0 between packages" in out.stdout
