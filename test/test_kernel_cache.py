"""The numba kernel cache of the bootstrap: which files it covers and what warm_kernels.py
clears. Numba invalidates a cached kernel when its own file changes, not when a kernel it
calls in another file does (fast.solve_kernel calls mechanism_kernels and
distribution_kernels), so the bootstrap's stamp covers every kernel source and
warm_kernels.py removes their cached code before compiling again."""
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_tool(name: str):
    spec = importlib.util.spec_from_file_location(f"{name}_under_test", ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_kernel_sources_are_every_module_that_compiles_with_numba():
    bootstrap = load_tool("bootstrap")
    found = {p.relative_to(ROOT).as_posix() for p in bootstrap.kernel_sources()}
    compiled = {p.relative_to(ROOT).as_posix() for p in (ROOT / "src").glob("*/*/*.py")
                if p.parent.name == p.parent.parent.name and re.search(r"\bnjit\(", p.read_text())}
    assert found == compiled
    assert {"src/pusupu_dynamics/pusupu_dynamics/fast.py",
            "src/pusupu_dynamics/pusupu_dynamics/mechanism_kernels.py",
            "src/pusupu_dynamics/pusupu_dynamics/distribution_kernels.py",
            "src/pusupu_plant_sim/pusupu_plant_sim/kernels.py"} <= found


def test_warm_kernels_clears_the_cached_code_of_the_given_sources_only(tmp_path):
    warm = load_tool("warm_kernels")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    names = ["mech.pose_terms-75.py311.nbi", "mech.pose_terms-75.py311.1.nbc", "mech.cpython-311.pyc",
             "other.solve-3.py311.nbi", "mechanism.x-1.py311.nbi"]
    for n in names:
        (cache / n).write_bytes(b"")
    warm.clear_cache([tmp_path / "mech.py"])
    assert sorted(p.name for p in cache.iterdir()) == ["mech.cpython-311.pyc", "mechanism.x-1.py311.nbi",
                                                       "other.solve-3.py311.nbi"]
