#!/usr/bin/env python3
"""The structure of the product code, measured: lines per package and per file, the
import graph between modules and between packages, and every place that breaks one
of the project's structure rules (CONTRIBUTING.md, "Package layout").

Product code is every module of a package, ``src/<pkg>/<pkg>/**/*.py``: not the
packages' tests (``src/<pkg>/test``), not ``setup.py``, and not the test-support
package ``pusupu_testing`` (tests' code, which product code never imports).

The rules, each reported as a list of offenders (file, line, what):

``share``
    no package holds more than ``MAX_PACKAGE_SHARE`` of the product lines;
``file_lines``
    no product file is longer than ``MAX_FILE_LINES`` lines;
``circle``
    no import circle, between packages or between modules. The module graph holds
    every import of one of our modules, at module level and inside functions alike;
    ``from pkg import name`` is an edge to ``pkg.name`` when that is a module, else
    to ``pkg``; importing ``pkg.mod`` does not add an edge to ``pkg`` (Python runs
    ``pkg/__init__`` first, but a partly initialised package is no circle);
    ``if TYPE_CHECKING:`` imports are left out (they never run);
``undeclared``
    a package imports only the pusupu packages and ROS packages its ``package.xml``
    declares as ``<exec_depend>`` (or ``<depend>``): the declared pusupu packages are
    the documented list of what it may import;
``layering``
    a package declares (in ``package.xml``) no pusupu package of a higher layer
    than its own (``LAYERS``), and the declared dependencies have no circle (colcon
    could not order the build);
``ros_import``
    a ROS-free module imports neither rclpy nor a ROS message package nor one of our
    ROS packages. ROS-free are every module of ``ROS_FREE_PACKAGES`` and every module
    of the model packages (``MODEL_PACKAGES``) except their node modules, whose file
    name ends in ``_node.py``: a model package is a numerical core and a thin node.
    A ROS-free package's ``package.xml`` declares no ROS package either;
``lazy``
    an import inside a function carries a ``# lazy: <reason>`` comment on its line
    (or the line above) whose reason gives the measured cost (a figure, e.g.
    ``# lazy: scipy.signal costs ~2 s at start-up``); anything else belongs at the
    top of its module.

Run it to print the figures and the offenders (exit status 0 either way; the
rules are enforced, with a list of tolerated offenders, by test/test_structure.py):

    ./with-venv python tools/structure_report.py            # the figures, readable
    ./with-venv python tools/structure_report.py --json     # everything, as JSON
    python3 tools/structure_report.py --root <a repository> # any tree laid out as src/<pkg>/<pkg>

Stdlib only.
"""

from __future__ import annotations

import argparse
import ast
import io
import json
import re
import sys
import tokenize
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field
from pathlib import Path

MAX_PACKAGE_SHARE = 0.30
MAX_FILE_LINES = 600
TEST_SUPPORT_PACKAGES = {"pusupu_testing"}

# The layering, lowest first: a package may depend on packages of its own layer (the
# import graph must still have no circle) and of lower layers, never on a higher one.
LAYERS = [
    {"pusupu_msgs", "pusupu_common"},
    {"pusupu_ros", "pusupu_dynamics", "pusupu_position_ctrl", "pusupu_force_ctrl", "pusupu_plant_sim"},
    {"pusupu_scenarios", "pusupu_bag"},
    {"pusupu_bag_transport", "pusupu_sim", "pusupu_analysis"},
    {"pusupu_bringup"},
    {"pusupu_experiments"},
    {"pusupu"},
]
ROS_FREE_PACKAGES = {"pusupu_common", "pusupu_scenarios", "pusupu_bag", "pusupu_sim", "pusupu_analysis"}
MODEL_PACKAGES = {"pusupu_dynamics", "pusupu_position_ctrl", "pusupu_force_ctrl", "pusupu_plant_sim"}
NODE_MODULE_SUFFIX = "_node.py"
# Our packages that are the ROS side: ROS-free code imports none of them.
OUR_ROS_PACKAGES = {"pusupu_msgs", "pusupu_ros", "pusupu_bag_transport", "pusupu_bringup"}
ROS_MODULES = {"rclpy", "rosidl_runtime_py", "rosidl_parser", "rpyutils", "launch", "launch_ros",
               "ament_index_python", "message_filters", "tf2_ros", "ros2cli"}
ROS_MODULE_SUFFIXES = ("_msgs", "_srvs", "_interfaces", "_actions")
LAZY_COMMENT = re.compile(r"#\s*lazy:\s*(.*)$")


@dataclass
class Import:
    line: int
    target: str                  # absolute module name as written (resolved when relative)
    in_function: bool
    type_checking: bool
    lazy_reason: str | None      # the text after "# lazy:" on the line or the line above
    names: list[str] = field(default_factory=list)   # from-import names


@dataclass
class Module:
    name: str                    # dotted module name, e.g. pusupu_dynamics.fast
    package: str                 # top-level package
    path: str                    # relative to the root
    lines: int
    imports: list[Import]


@dataclass
class Offender:
    kind: str
    file: str
    line: int
    what: str
    target: str = ""             # what the offence is about: the imported module, the declared package


def product_modules(root: Path) -> list[Module]:
    """Every product module under ``root/src`` (see the module docstring)."""
    modules = []
    for pkg_dir in sorted(p for p in (root / "src").iterdir() if p.is_dir()):
        code = pkg_dir / pkg_dir.name
        if pkg_dir.name in TEST_SUPPORT_PACKAGES or not (code / "__init__.py").is_file():
            continue
        for path in sorted(code.rglob("*.py")):
            if "__pycache__" in path.parts:
                continue
            parts = list(path.relative_to(pkg_dir).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            text = path.read_text(encoding="utf-8")
            name = ".".join(parts)
            modules.append(Module(name=name, package=pkg_dir.name, path=path.relative_to(root).as_posix(),
                                  lines=len(text.splitlines()),
                                  imports=imports_of(text, name, path.name == "__init__.py")))
    return modules


def _comments(text: str) -> dict[int, str]:
    out = {}
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type == tokenize.COMMENT:
            out[tok.start[0]] = tok.string
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return ((isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
            or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"))


def imports_of(text: str, module: str, is_init: bool) -> list[Import]:
    """Every import statement of a module's source, relative ones resolved."""
    tree = ast.parse(text)
    comments = _comments(text)
    package = module if is_init else module.rpartition(".")[0]
    found: list[Import] = []

    def lazy_reason(node: ast.stmt) -> str | None:
        for line in range(node.lineno - 1, (node.end_lineno or node.lineno) + 1):
            m = LAZY_COMMENT.search(comments.get(line, ""))
            if m:
                return m.group(1).strip()
        return None

    def visit(node: ast.AST, in_function: bool, type_checking: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                if isinstance(child, ast.Import):
                    targets = [(a.name, []) for a in child.names]
                else:
                    base = child.module or ""
                    if child.level:
                        anchor = package.split(".")
                        anchor = anchor[:len(anchor) - (child.level - 1)]
                        base = ".".join(anchor + ([base] if base else []))
                    targets = [(base, [a.name for a in child.names])]
                for target, names in targets:
                    found.append(Import(line=child.lineno, target=target, in_function=in_function,
                                        type_checking=type_checking, lazy_reason=lazy_reason(child),
                                        names=names))
            elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child, True, type_checking)
            elif isinstance(child, ast.If) and _is_type_checking(child.test):
                for stmt in child.body:
                    visit(ast.Module(body=[stmt], type_ignores=[]), in_function, True)
                for stmt in child.orelse:
                    visit(ast.Module(body=[stmt], type_ignores=[]), in_function, type_checking)
            else:
                visit(child, in_function, type_checking)

    visit(tree, False, False)
    return found


def is_ros_module(name: str) -> bool:
    top = name.split(".")[0]
    return top in ROS_MODULES or top in OUR_ROS_PACKAGES or top.endswith(ROS_MODULE_SUFFIXES)


def is_ros_free(module: Module) -> bool:
    if module.package in ROS_FREE_PACKAGES:
        return True
    return module.package in MODEL_PACKAGES and not module.path.endswith(NODE_MODULE_SUFFIX)


def declared_dependencies(root: Path, package: str) -> set[str]:
    xml = root / "src" / package / "package.xml"
    if not xml.is_file():
        return set()
    tree = ET.parse(xml)
    return {e.text.strip() for tag in ("exec_depend", "depend") for e in tree.iter(tag) if e.text}


def edges(modules: list[Module]) -> list[tuple[Module, Import, str]]:
    """(module, import, target module) for every import of one of our product modules."""
    known = {m.name for m in modules}
    out = []
    for m in modules:
        for imp in m.imports:
            targets = [f"{imp.target}.{n}" if f"{imp.target}.{n}" in known else imp.target for n in imp.names] \
                if imp.names else [imp.target]
            for t in dict.fromkeys(targets):
                if t in known:
                    out.append((m, imp, t))
    return out


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one member (or a self-loop)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def connect(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph.get(v, ()):
                out.append(sorted(comp))

    sys.setrecursionlimit(max(10000, sys.getrecursionlimit()))
    for v in sorted(graph):
        if v not in index:
            connect(v)
    return sorted(out)


def _cycle_through(graph: dict[str, set[str]], comp: list[str]) -> list[str]:
    """One cycle inside a strongly connected component, starting at its first member."""
    members = set(comp)
    start = comp[0]
    prev = {start: None}
    queue = [start]
    while queue:                         # breadth first: the shortest way back to start
        v = queue.pop(0)
        for w in sorted(graph.get(v, ())):
            if w == start:
                path = [v]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                return path[::-1] + [start]
            if w in members and w not in prev:
                prev[w] = v
                queue.append(w)
    return comp + [comp[0]]


def measure(root: Path) -> dict:
    """Figures and offenders of the tree at ``root`` (a repository laid out as src/<pkg>/<pkg>)."""
    root = root.resolve()
    modules = product_modules(root)
    by_name = {m.name: m for m in modules}
    packages = sorted({m.package for m in modules})
    lines = {p: sum(m.lines for m in modules if m.package == p) for p in packages}
    total = sum(lines.values())
    offenders: list[Offender] = []

    for p in packages:
        if total and lines[p] / total > MAX_PACKAGE_SHARE:
            offenders.append(Offender("share", f"src/{p}", 0,
                                      f"{p} holds {lines[p]} of {total} product lines "
                                      f"({lines[p] / total:.1%} > {MAX_PACKAGE_SHARE:.0%})"))
    for m in modules:
        if m.lines > MAX_FILE_LINES:
            offenders.append(Offender("file_lines", m.path, m.lines,
                                      f"{m.lines} lines (> {MAX_FILE_LINES})"))

    # circles between modules and between packages (TYPE_CHECKING imports never run)
    graph: dict[str, set[str]] = {m.name: set() for m in modules}
    where: dict[tuple[str, str], tuple[str, int]] = {}
    pkg_graph: dict[str, set[str]] = {p: set() for p in packages}
    pkg_where: dict[tuple[str, str], tuple[str, int]] = {}
    for m, imp, target in edges(modules):
        if imp.type_checking:
            continue
        graph[m.name].add(target)
        where.setdefault((m.name, target), (m.path, imp.line))
        tp = by_name[target].package
        if tp != m.package:
            pkg_graph[m.package].add(tp)
            pkg_where.setdefault((m.package, tp), (m.path, imp.line))
    module_circles = [_cycle_through(graph, c) for c in strongly_connected(graph)]
    package_circles = [_cycle_through(pkg_graph, c) for c in strongly_connected(pkg_graph)]
    for cycle, at in [(c, where) for c in module_circles] + [(c, pkg_where) for c in package_circles]:
        hops = [f"{a} -> {b} ({at[(a, b)][0]}:{at[(a, b)][1]})" for a, b in zip(cycle, cycle[1:])]
        first = at[(cycle[0], cycle[1])]
        kind = "packages" if at is pkg_where else "modules"
        offenders.append(Offender("circle", first[0], first[1],
                                  f"import circle between {kind}: " + "; ".join(hops), " -> ".join(cycle)))

    # declared dependencies, layering, ROS-free modules, in-function imports
    declared = {p: declared_dependencies(root, p) for p in packages}
    layer_of = {p: i for i, layer in enumerate(LAYERS) for p in layer}
    for p in packages:
        for dep in sorted(declared[p]):
            if dep.startswith("pusupu") and p in layer_of and dep in layer_of and layer_of[dep] > layer_of[p]:
                offenders.append(Offender("layering", f"src/{p}/package.xml", 0,
                                          f"{p} (layer {layer_of[p]}) declares {dep} (layer {layer_of[dep]})", dep))
    declared_graph = {p: {d for d in declared[p] if d in declared} for p in packages}
    for comp in strongly_connected(declared_graph):
        cycle = _cycle_through(declared_graph, comp)
        offenders.append(Offender("layering", f"src/{cycle[0]}/package.xml", 0,
                                  "circle of declared dependencies: " + " -> ".join(cycle), cycle[1]))
    for p in sorted(ROS_FREE_PACKAGES & set(packages)):
        for dep in sorted(d for d in declared[p] if is_ros_module(d)):
            offenders.append(Offender("ros_import", f"src/{p}/package.xml", 0,
                                      f"the ROS-free {p} declares the ROS package {dep}", dep))
    in_function = {"total": 0, "lazy": 0, "by_package": {p: 0 for p in packages}}
    for m in modules:
        for imp in m.imports:
            top = imp.target.split(".")[0]
            if ((top.startswith("pusupu") or is_ros_module(top)) and top != m.package
                    and top not in declared[m.package]):
                offenders.append(Offender("undeclared", m.path, imp.line,
                                          f"imports {imp.target}: {top} is not an <exec_depend> "
                                          f"of src/{m.package}/package.xml", top))
            if is_ros_free(m) and is_ros_module(imp.target):
                offenders.append(Offender("ros_import", m.path, imp.line,
                                          f"imports {imp.target} in a ROS-free module", imp.target))
            if imp.in_function:
                in_function["total"] += 1
                in_function["by_package"][m.package] += 1
                if imp.lazy_reason is not None:
                    in_function["lazy"] += 1
                if not (imp.lazy_reason and re.search(r"\d", imp.lazy_reason)):
                    offenders.append(Offender("lazy", m.path, imp.line,
                                              f"imports {imp.target} inside a function without a "
                                              "'# lazy: <measured cost>' comment", imp.target))

    largest = max(modules, key=lambda m: m.lines) if modules else None
    return {
        "root": str(root),
        "total_lines": total,
        "package_lines": lines,
        "largest_package": max(lines, key=lines.get) if lines else None,
        "largest_share": max(lines.values()) / total if total else 0.0,
        "largest_file": {"file": largest.path, "lines": largest.lines} if largest else None,
        "files_over_limit": sorted(((m.path, m.lines) for m in modules if m.lines > MAX_FILE_LINES),
                                   key=lambda x: -x[1]),
        "modules": len(modules),
        "in_function_imports": in_function,
        "module_circles": module_circles,
        "package_circles": package_circles,
        "package_graph": {p: sorted(v) for p, v in pkg_graph.items()},
        "offenders": [asdict(o) for o in offenders],
    }


def print_report(r: dict, out=sys.stdout) -> None:
    total = r["total_lines"]
    print(f"product code: {r['modules']} modules, {total} lines", file=out)
    print(f"{'package':24} {'lines':>6} {'share':>6} {'in-function imports':>20}", file=out)
    for p, n in sorted(r["package_lines"].items(), key=lambda x: -x[1]):
        print(f"{p:24} {n:6d} {n / total:6.1%} {r['in_function_imports']['by_package'][p]:20d}", file=out)
    print(f"largest package: {r['largest_package']} ({r['largest_share']:.1%}; limit {MAX_PACKAGE_SHARE:.0%})",
          file=out)
    lf = r["largest_file"]
    print(f"largest file: {lf['file']} ({lf['lines']} lines; limit {MAX_FILE_LINES})", file=out)
    for path, n in r["files_over_limit"]:
        print(f"  over the limit: {path} ({n})", file=out)
    f = r["in_function_imports"]
    print(f"imports inside functions: {f['total']} ({f['lazy']} with a '# lazy:' comment)", file=out)
    print(f"import circles: {len(r['module_circles'])} between modules, "
          f"{len(r['package_circles'])} between packages", file=out)
    for c in r["module_circles"] + r["package_circles"]:
        print("  " + " -> ".join(c), file=out)
    kinds: dict[str, list[dict]] = {}
    for o in r["offenders"]:
        kinds.setdefault(o["kind"], []).append(o)
    print(f"offenders: {len(r['offenders'])}"
          + "".join(f", {k} {len(v)}" for k, v in sorted(kinds.items())), file=out)
    for k, v in sorted(kinds.items()):
        for o in v:
            print(f"  [{k}] {o['file']}:{o['line']}: {o['what']}", file=out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", type=Path, default=Path(__file__).resolve().parent.parent,
                    help="the repository to measure (default: this one)")
    ap.add_argument("--json", action="store_true", help="print everything as JSON")
    args = ap.parse_args(argv)
    report = measure(args.root)
    if args.json:
        json.dump(report, sys.stdout, indent=1)
        print()
    else:
        print_report(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
