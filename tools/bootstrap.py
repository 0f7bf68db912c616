#!/usr/bin/env python3
"""Set up pusupu's virtual environment in the repository, idempotently.

Stdlib only, so it runs on any CPython 3.10-3.13 before the venv exists.
Steps, each skipped when a stamp in .venv/.pusupu-stamps says it is current:

1. create ``.venv`` (``python3 -m venv``);
2. ``pip install -r requirements.txt`` (ROS 2 Jazzy from PyPI wheels, pinned);
3. rewrite the CMake export files of those wheels: they name include paths of
   the machine the wheels were built on (``/opt/python/cp3XX-cp3XX/...``),
   which CMake refuses when they do not exist here (docs/design.md §15);
4. configure, build and install ``src/pusupu_msgs`` with CMake into the venv
   prefix, so the generated messages import with no environment set;
5. install the ament_python packages of ``src/`` into the venv in editable
   mode (the ``pusupu`` console command comes from the ``pusupu`` package), and lay
   out what a colcon install has and an editable wheel does not: each
   package's ``data_files`` (its ament index entry, ``share/<pkg>/package.xml``
   and configs; symlinks to the sources) and its console scripts in
   ``lib/<pkg>/``, where ``ros2 run`` looks for executables;
6. compile the numba kernels once into their cache;
7. write ``.venv/setup.bash``: sourced (``source .venv/setup.bash``), it gives a
   shell the venv's ``bin/`` on PATH and the venv as a ROS prefix
   (AMENT_PREFIX_PATH, LD_LIBRARY_PATH), so ROS tools and scripts find
   pusupu's packages and interfaces; ``./with-venv`` sources it too.

Writes nothing outside the repository and its venv; needs no root and no ROS
install. Run as ``python3 tools/bootstrap.py`` or through ``./with-venv``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shlex
import subprocess
import sys
import sysconfig
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / ".venv"
STAMPS = VENV / ".pusupu-stamps.json"
MSG_PACKAGE = ROOT / "src" / "pusupu_msgs"
BUILD_DIR = ROOT / "build" / "bootstrap" / "pusupu_msgs"
# Order matters only for readability: editable installs take --no-deps.
PIP_VERSION = "26.3"
PYTHON_PACKAGES = [
    "pusupu_common",
    "pusupu_ros",
    "pusupu_dynamics",
    "pusupu_position_ctrl",
    "pusupu_force_ctrl",
    "pusupu_plant_sim",
    "pusupu_scenarios",
    "pusupu_bag",
    "pusupu_bag_transport",
    "pusupu_sim",
    "pusupu_analysis",
    "pusupu_bringup",
    "pusupu_experiments",
    "pusupu",
    "pusupu_testing",
]


def log(message: str) -> None:
    print(f"[bootstrap] {message}", file=sys.stderr, flush=True)


def run(cmd: list[str], quiet: bool = False, **kwargs) -> None:
    """Run ``cmd``; with ``quiet``, show its output only when it fails."""
    if quiet:
        kwargs.update(stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    result = subprocess.run(cmd, **kwargs)
    if result.returncode != 0:
        if quiet:
            sys.stderr.write(result.stdout[-20000:])
        raise SystemExit(f"[bootstrap] command failed ({result.returncode}): {' '.join(cmd)}")


def digest(paths: list[Path]) -> str:
    h = hashlib.sha256()
    for path in sorted(paths):
        h.update(str(path.relative_to(ROOT)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def files_under(directory: Path, suffixes: tuple[str, ...]) -> list[Path]:
    return [p for p in directory.rglob("*") if p.is_file() and p.suffix in suffixes
            and "__pycache__" not in p.parts and ".egg-info" not in str(p)]


def load_stamps() -> dict:
    try:
        return json.loads(STAMPS.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def save_stamps(stamps: dict) -> None:
    STAMPS.write_text(json.dumps(stamps, indent=1))


def venv_python() -> Path:
    return VENV / "bin" / "python"


def ensure_venv() -> None:
    if venv_python().exists():
        return
    if not ((3, 10) <= sys.version_info[:2] <= (3, 13)):
        raise SystemExit(f"[bootstrap] Python {sys.version.split()[0]} is not supported: "
                         "ROS 2 Jazzy wheels exist for CPython 3.10-3.13")
    log(f"creating {VENV}")
    run([sys.executable, "-m", "venv", str(VENV)])


def python_of_venv(code: str) -> str:
    out = subprocess.run([str(venv_python()), "-c", code], capture_output=True, text=True, check=True,
                         env=clean_env())
    return out.stdout.strip()


def clean_env() -> dict:
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    env.pop("AMENT_PREFIX_PATH", None)
    env.pop("CMAKE_PREFIX_PATH", None)
    return env


def install_requirements(stamps: dict) -> None:
    requirements = ROOT / "requirements.txt"
    key = digest([requirements]) + sys.version
    if stamps.get("requirements") == key:
        return
    log("installing pinned requirements into .venv (ROS 2 Jazzy wheels, numpy, ...)")
    pip = [str(venv_python()), "-m", "pip", "install", "--disable-pip-version-check"]
    # A current pip builds the editable installs of step 5 through PEP 660.
    run(pip + [f"pip=={PIP_VERSION}"], quiet=True, env=clean_env())
    run(pip + ["-r", str(requirements)], quiet=True, env=clean_env())
    stamps["requirements"] = key
    stamps.pop("cmake_paths", None)
    stamps.pop("msgs", None)
    save_stamps(stamps)


# The wheels are built in manylinux containers whose interpreter lives in
# /opt/python/cp3XX-cp3XX. Their exported CMake targets keep those paths.
FOREIGN_PREFIX = re.compile(r"/opt/python/cp3\d+-cp3\d+")


def rewrite_cmake_paths(stamps: dict) -> None:
    if stamps.get("cmake_paths") == stamps.get("requirements"):
        return
    include_dir = python_of_venv("import sysconfig; print(sysconfig.get_paths()['include'])")
    numpy_include = python_of_venv("import numpy; print(numpy.get_include())")
    purelib = python_of_venv("import sysconfig; print(sysconfig.get_paths()['purelib'])")
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    count = 0
    for path in (VENV / "share").rglob("*.cmake"):
        text = path.read_text(errors="surrogateescape")
        if "/opt/python/" not in text:
            continue
        new = re.sub(FOREIGN_PREFIX.pattern + r"/lib/python3\.\d+/site-packages/numpy/_core/include",
                     numpy_include, text)
        new = re.sub(FOREIGN_PREFIX.pattern + r"/include/python3\.\d+", include_dir, new)
        new = re.sub(FOREIGN_PREFIX.pattern + r"/lib/python3\.\d+/site-packages", purelib, new)
        new = FOREIGN_PREFIX.sub(str(VENV), new)
        if new != text:
            path.write_text(new, errors="surrogateescape")
            count += 1
    log(f"rewrote build-machine paths in {count} CMake files of the ROS wheels ({version})")
    stamps["cmake_paths"] = stamps.get("requirements")
    save_stamps(stamps)


def build_messages(stamps: dict) -> None:
    key = digest(files_under(MSG_PACKAGE, (".msg", ".txt", ".xml"))) + str(stamps.get("requirements"))
    if stamps.get("msgs") == key and python_ok("import pusupu_msgs.msg"):
        return
    log("building pusupu_msgs with CMake into .venv")
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    env = clean_env()
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    run(["cmake", "-S", str(MSG_PACKAGE), "-B", str(BUILD_DIR),
         f"-DCMAKE_INSTALL_PREFIX={VENV}", f"-DCMAKE_PREFIX_PATH={VENV}",
         f"-DPython3_EXECUTABLE={venv_python()}", "-DBUILD_TESTING=OFF",
         "-DCMAKE_BUILD_TYPE=Release"], quiet=True, env=env)
    jobs = str(max(1, min(2, os.cpu_count() or 1)))
    run(["cmake", "--build", str(BUILD_DIR), "-j", jobs], quiet=True, env=env)
    run(["cmake", "--install", str(BUILD_DIR)], quiet=True, env=env)
    if not python_ok("import pusupu_msgs.msg"):
        raise SystemExit("[bootstrap] pusupu_msgs was built but does not import")
    stamps["msgs"] = key
    save_stamps(stamps)


def python_ok(code: str) -> bool:
    return subprocess.run([str(venv_python()), "-c", code], capture_output=True,
                          env=clean_env()).returncode == 0


def install_python_packages(stamps: dict) -> None:
    setup_files = [ROOT / "src" / name / f for name in PYTHON_PACKAGES
                   for f in ("setup.py", "setup.cfg", "package.xml")]
    # The shipped YAML too: a new or removed config file changes the data_files.
    setup_files += [p for name in PYTHON_PACKAGES for p in files_under(ROOT / "src" / name / name, (".yaml",))]
    key = digest([p for p in setup_files if p.exists()]) + str(stamps.get("requirements"))
    if stamps.get("python_packages") == key and (VENV / "bin" / "pusupu").exists() \
            and (VENV / "lib" / "pusupu" / "pusupu").exists():
        return
    log("installing the pusupu ament_python packages (editable) into .venv")
    cmd = [str(venv_python()), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
           "--no-deps", "--no-build-isolation"]
    for name in PYTHON_PACKAGES:
        cmd += ["-e", str(ROOT / "src" / name)]
    run(cmd, quiet=True, env=clean_env())
    install_ament_layout()
    stamps["python_packages"] = key
    save_stamps(stamps)


# Run by the venv's python in each package directory: the data_files and console
# scripts that setup.py declares, read from setup.py itself (as colcon does).
_SETUP_LAYOUT = """
import json, setuptools
kw = {}
setuptools.setup = lambda **attrs: kw.update(attrs)   # what setup() is given, nothing run
exec(compile(open("setup.py").read(), "setup.py", "exec"), {"__name__": "__main__", "__file__": "setup.py"})
scripts = [e.split("=")[0].strip() for e in kw.get("entry_points", {}).get("console_scripts", [])]
print(json.dumps({"data_files": kw.get("data_files", []), "console_scripts": scripts}))
"""


def install_ament_layout() -> None:
    """Give each editable package the prefix layout of a colcon install.

    pip's editable wheels install neither ``data_files`` nor scripts outside
    ``bin/``; without them the packages are missing from the ament index and
    ``ros2 run PKG EXE`` (which runs ``<prefix>/lib/PKG/EXE``) finds nothing.
    Data files are symlinked to the sources, like ``colcon build
    --symlink-install``; each console script pip wrote to ``bin/`` is copied to
    ``lib/<pkg>/`` (``bin/`` keeps them, so ``pusupu`` stays on the PATH)."""
    import shutil

    for name in PYTHON_PACKAGES:
        src = ROOT / "src" / name
        out = subprocess.run([str(venv_python()), "-c", _SETUP_LAYOUT], cwd=src, capture_output=True,
                             text=True, env=clean_env())
        if out.returncode != 0:
            sys.stderr.write(out.stderr[-5000:])
            raise SystemExit(f"[bootstrap] could not read data_files of {src / 'setup.py'}")
        layout = json.loads(out.stdout.strip().splitlines()[-1])
        # Everything under share/<pkg> and lib/<pkg> is this package's alone: start clean
        # so a file dropped from setup.py does not linger.
        for own in (VENV / "share" / name, VENV / "lib" / name):
            if own.is_symlink() or own.is_file():
                own.unlink()
            elif own.exists():
                shutil.rmtree(own)
        for dest_dir, files in layout["data_files"]:
            dest = VENV / dest_dir
            dest.mkdir(parents=True, exist_ok=True)
            for f in files:
                target = dest / Path(f).name
                if target.is_symlink() or target.exists():
                    target.unlink()
                target.symlink_to(src / f)
        lib = VENV / "lib" / name
        for script in layout["console_scripts"]:
            lib.mkdir(parents=True, exist_ok=True)
            shutil.copy2(VENV / "bin" / script, lib / script)


NUMBA_IMPORT = re.compile(r"^(from numba import|import numba)", re.MULTILINE)


def kernel_sources() -> list[Path]:
    """The numba kernel sources: every product module (``src/<pkg>/<pkg>/*.py``) that
    imports numba, found by reading them, so a new kernel module needs no list here."""
    return sorted(p for p in (ROOT / "src").glob("*/*/*.py")
                  if p.parent.name == p.parent.parent.name and NUMBA_IMPORT.search(p.read_text()))


def warm_kernels(stamps: dict) -> None:
    """Compile the numba kernels once into their cache (``__pycache__`` beside the
    sources), so processes started later load them instead of compiling in parallel.

    The stamp covers every kernel source and the warm-up script: numba notices a change
    of a kernel's own file only, not of a kernel it calls in another file, so
    warm_kernels.py clears the cache of every source it is given and compiles anew."""
    sources = kernel_sources()
    key = digest(sources + [ROOT / "tools" / "warm_kernels.py"]) + str(stamps.get("requirements"))
    if stamps.get("kernels") == key:
        return
    log("compiling the numba kernels once (about 30 s)")
    run([str(venv_python()), str(ROOT / "tools" / "warm_kernels.py"), *map(str, sources)], quiet=True,
        env=clean_env())
    stamps["kernels"] = key
    save_stamps(stamps)


def setup_script_text(venv: Path) -> str:
    """The text of ``venv/setup.bash``: what a shell needs to use ``venv`` as a ROS prefix.

    POSIX sh, so bash, zsh and dash can source it. It does what a colcon install's
    ``setup.bash`` does for its packages: the prefix first on AMENT_PREFIX_PATH (the ament
    index: ``ros2 pkg prefix``, ``ros2 interface show``, ``ros2 run``) and on
    CMAKE_PREFIX_PATH (``find_package`` of a package built on top), its libraries
    on LD_LIBRARY_PATH (the message libraries have no RPATH: without it ``ldd`` and any
    program that is not the venv's python find neither them nor the ROS wheels' bundled
    libraries in ``site-packages/ros_*.libs``), plus what ``bin/activate`` does (PATH,
    VIRTUAL_ENV) and the ROS_DISTRO variables of ROS's own setup. Each list entry is
    added once: sourcing it again changes nothing."""
    libs = [venv / "lib", *sorted(venv.glob("lib/python3*/site-packages/ros_*.libs"))]
    q = shlex.quote
    lines = [
        "# Written by tools/bootstrap.py when the venv changes: edit that, not this file.",
        "# In bash, zsh or sh:  source .venv/setup.bash",
        "# Afterwards ROS tools and rclpy scripts find pusupu's packages and interfaces.",
        "_pusupu_prepend() {  # VAR DIR: DIR first in the list VAR, unless VAR has it already",
        '    eval "_pusupu_list=\\${$1:-}"',
        '    case ":$_pusupu_list:" in',
        '        *":$2:"*) ;;',
        '        *) eval "$1=\\$2\\${_pusupu_list:+:\\$_pusupu_list}" ;;',
        "    esac",
        '    export "$1"',
        "    unset _pusupu_list",
        "}",
        f"_pusupu_prepend PATH {q(str(venv / 'bin'))}",
        f"_pusupu_prepend AMENT_PREFIX_PATH {q(str(venv))}",
        f"_pusupu_prepend CMAKE_PREFIX_PATH {q(str(venv))}",
        *(f"_pusupu_prepend LD_LIBRARY_PATH {q(str(d))}" for d in reversed(libs)),
        "unset -f _pusupu_prepend",
        f"VIRTUAL_ENV={q(str(venv))}",
        "export VIRTUAL_ENV",
        "unset PYTHONHOME",
        "ROS_DISTRO=jazzy ROS_VERSION=2 ROS_PYTHON_VERSION=3",
        "export ROS_DISTRO ROS_VERSION ROS_PYTHON_VERSION",
        "hash -r 2>/dev/null || true",
    ]
    return "\n".join(lines) + "\n"


def write_setup_script(venv: Path) -> bool:
    """Write ``venv/setup.bash`` when its text changed (True then), else leave it alone."""
    path = venv / "setup.bash"
    text = setup_script_text(venv)
    try:
        if path.read_text() == text:
            return False
    except FileNotFoundError:
        pass
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    log(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")
    return True


def main() -> int:
    ensure_venv()
    stamps = load_stamps()
    install_requirements(stamps)
    rewrite_cmake_paths(stamps)
    build_messages(stamps)
    install_python_packages(stamps)
    warm_kernels(stamps)
    write_setup_script(VENV)
    return 0


if __name__ == "__main__":
    sys.exit(main())
