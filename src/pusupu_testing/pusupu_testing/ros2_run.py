"""What `ros2 run PKG EXE [ARGS...]` does, for machines without ros2cli (it is not
on PyPI): find PKG's prefix in the ament index (AMENT_PREFIX_PATH, through
ament_index_python, as ros2pkg's get_executable_path does) and execute
``<prefix>/lib/PKG/EXE`` with ARGS. The process becomes the node (exec), so its
pid is the node's. ``--which PKG EXE`` prints the resolved path instead.

Usage: python -m pusupu_testing.ros2_run [--which] PKG EXE [ARGS...]
"""
import os
import sys

from ament_index_python.packages import PackageNotFoundError, get_package_prefix


def executable_path(package: str, executable: str) -> str:
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        sys.exit(f"Package '{package}' not found")
    path = os.path.join(prefix, "lib", package, executable)
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        sys.exit(f"No executable found: {path}")
    return path


if __name__ == "__main__":
    args = sys.argv[1:]
    which = bool(args) and args[0] == "--which"
    if which:
        args = args[1:]
    if len(args) < 2:
        sys.exit(__doc__)
    path = executable_path(args[0], args[1])
    if which:
        print(path)
    else:
        os.execv(path, [path, *args[2:]])
