"""Strict YAML loading: the one way pusupu reads a parameter or scenario file.

A file with an unknown key, a missing required key or a value of the wrong kind
is refused with an :class:`~pusupu_common.validation.InputError` that names the
file and the key, before anything runs.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import yaml

from .validation import InputError


def read_yaml(path: str | Path) -> dict:
    """Read a YAML mapping from ``path``; refuse anything else, naming the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError("file", str(path), f"a readable YAML file ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputError("file", str(path), f"valid YAML ({exc})".replace("\n", " ")) from None
    if not isinstance(data, dict):
        raise InputError("top level", type(data).__name__, "a mapping of keys to values", str(path))
    return data


def shipped_yaml(package: str, name: str) -> dict:
    """Read the YAML file ``config/NAME`` shipped inside a pusupu package."""
    ref = resources.files(package) / "config" / name
    with resources.as_file(ref) as path:
        return read_yaml(path)


def shipped_path(package: str, name: str) -> Path:
    """Filesystem path of ``config/NAME`` shipped inside a pusupu package."""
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
