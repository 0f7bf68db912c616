"""Strict YAML loading: the one way pusupu reads a parameter or scenario file.

A file with an unknown key, a missing required key or a value of the wrong kind
is refused with an :class:`~pusupu_common.validation.InputError` that names the
file and the key, before anything runs.
"""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import yaml

from .validation import InputError


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``2.0e7`` and ``1e-3`` as floats.

    YAML 1.1 (PyYAML) requires a dot and a signed exponent, so ``2.0e7`` would
    silently become the string "2.0e7"; YAML 1.2 and every engineer read it as
    a number.
    """


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def read_yaml(path: str | Path) -> dict:
    """Read a YAML mapping from ``path``; refuse anything else, naming the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError("file", str(path), f"a readable YAML file ({exc.strerror})") from None
    try:
        data = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        raise InputError("file", str(path), f"valid YAML ({exc})".replace("\n", " ")) from None
    if not isinstance(data, dict):
        raise InputError("top level", type(data).__name__, "a mapping of keys to values", str(path))
    return data


# A node of a graph run reads the copies in its run folder (<dir>/<package>/<NAME>),
# taken before the run was validated, not the installed files (set_config_dir).
_config_dir: Path | None = None


def set_config_dir(path: str | Path | None) -> None:
    """Read every ``config/NAME`` of :func:`shipped_yaml` from ``path/<package>/NAME``
    from now on (None or "": the installed files again)."""
    global _config_dir
    _config_dir = Path(path) if path else None


def shipped_yaml(package: str, name: str) -> dict:
    """Read the YAML file ``config/NAME`` shipped inside a pusupu package."""
    if _config_dir is not None:
        return read_yaml(shipped_path(package, name))
    ref = resources.files(package) / "config" / name
    with resources.as_file(ref) as path:
        return read_yaml(path)


def shipped_path(package: str, name: str) -> Path:
    """Filesystem path of ``config/NAME`` shipped inside a pusupu package."""
    if _config_dir is not None:
        return _config_dir / package / name
    ref = resources.files(package) / "config" / name
    with resources.as_file(ref) as path:
        return Path(path)


def check_keys(data: Mapping[str, Any], required: set[str] | frozenset[str],
               optional: set[str] | frozenset[str] = frozenset(), where: str = "") -> None:
    """Refuse unknown and missing keys of a mapping, naming them."""
    if not isinstance(data, Mapping):
        raise InputError("section", type(data).__name__, "a mapping of keys to values", where or None)
    allowed = set(required) | set(optional)
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise InputError(f"key {unknown[0]!r}", data[unknown[0]],
                         "one of the known keys: " + ", ".join(sorted(allowed)), where or None)
    missing = sorted(set(required) - set(data))
    if missing:
        raise InputError(f"key {missing[0]!r}", "missing", "it is required", where or None)
