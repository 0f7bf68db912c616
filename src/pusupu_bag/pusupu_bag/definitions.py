"""Message types as a bag holds them, without ROS imports: the ``ros2msg`` definition
text of a type (from the ``share/<pkg>/msg/*.msg`` files installed here), its RIHS01
type hash, the comparison of a bag's schema with the installed definition, and the
stamp at the start of a message's CDR bytes. :func:`message_class` is the one function
that imports a generated message module, and only when called (the recorder and the
player make their publishers and subscriptions with it).
"""

from __future__ import annotations

import importlib
import json
import os
import re
import struct
import sys
from pathlib import Path
from typing import Iterable

from mcap.records import Schema

from pusupu_common.validation import InputError

_SEPARATOR = "=" * 80

_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring"})


def split_type(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, Type); refuse anything else."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise InputError("message type", type_name, "a type name 'pkg/msg/Type', e.g. sensor_msgs/msg/JointState")


def share_dirs() -> list[Path]:
    """Where ``share/<pkg>/msg/*.msg`` are looked up: AMENT_PREFIX_PATH entries, then the
    running interpreter's prefix (the venv, where the PyPI wheels install them)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    out: list[Path] = []
    for p in prefixes:
        d = Path(p) / "share"
        if d.is_dir() and d not in out:
            out.append(d)
    return out


def _msg_file(pkg: str, name: str, suffix: str, dirs: Iterable[Path]) -> Path | None:
    for d in dirs:
        f = d / pkg / "msg" / f"{name}{suffix}"
        if f.is_file():
            return f
    return None


def _dependencies(text: str, pkg: str) -> set[str]:
    """Complex field types used by a ``.msg`` text, as ``pkg/Type``."""
    deps = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        ftype = line.split()[0]
        base = re.sub(r"\[.*\]$", "", ftype)          # arrays: T[], T[3], T[<=3]
        base = re.sub(r"<=\d+$", "", base)             # bounded strings: string<=10
        if base in _PRIMITIVES:
            continue
        if "/" in base:
            dpkg, dname = split_type(base)
        else:
            dpkg, dname = pkg, base
        deps.add(f"{dpkg}/{dname}")
    return deps


def message_class(type_name: str):
    """The generated Python class of ``pkg/msg/Type`` (imports ``pkg.msg``); InputError
    when it is not installed in this environment."""
    pkg, _, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise InputError("message type", type_name, "a message type installed in this environment") from None


def message_definition(type_name: str, dirs: Iterable[Path] | None = None) -> str:
    """Full ``ros2msg`` definition text of ``type_name`` with all its dependencies.

    The root type's ``.msg`` text, then for each dependency (depth first, each once,
    dependencies of one type in sorted order) a line of 80 ``=``, ``MSG: pkg/Type`` and
    that type's ``.msg`` text: the layout rosbag2 writes and ROS 2 MCAP readers parse.
    """
    dirs = list(share_dirs() if dirs is None else dirs)
    pkg, name = split_type(type_name)
    seen: set[str] = {f"{pkg}/{name}"}

    def text_of(p: str, n: str) -> str:
        f = _msg_file(p, n, ".msg", dirs)
        if f is None:
            raise InputError("message type", f"{p}/msg/{n}",
                             "a type whose .msg file is installed under share/<pkg>/msg/ in "
                             + ", ".join(str(d) for d in dirs))
        return f.read_text()

    def expand(p: str, n: str) -> str:
        text = text_of(p, n)
        out = text
        for dep in sorted(_dependencies(text, p)):
            if dep in seen:
                continue
            seen.add(dep)
            dp, dn = dep.split("/")
            out += ("" if out.endswith("\n") else "\n") + f"{_SEPARATOR}\nMSG: {dep}\n" + expand(dp, dn)
        return out

    return expand(pkg, name)


def type_hash(type_name: str, dirs: Iterable[Path] | None = None) -> str:
    """The RIHS01 type hash from ``share/<pkg>/msg/<Type>.json`` ('' when not found)."""
    pkg, name = split_type(type_name)
    f = _msg_file(pkg, name, ".json", list(share_dirs() if dirs is None else dirs))
    if f is None:
        return ""
    full = f"{pkg}/msg/{name}"
    for entry in json.loads(f.read_text()).get("type_hashes", []):
        if entry.get("type_name") == full:
            return entry.get("hash_string", "")
    return ""


# --------------------------------------------------------------------------- stamps from CDR

def starts_with_header(type_name: str, dirs: Iterable[Path] | None = None) -> bool:
    """True when the type's first field is a ``std_msgs/Header`` (so its CDR bytes start,
    after the 4-byte encapsulation, with the stamp's int32 sec and uint32 nanosec)."""
    pkg, name = split_type(type_name)
    if (pkg, name) == ("rosgraph_msgs", "Clock"):
        return True          # builtin_interfaces/Time clock: same byte layout at the start
    f = _msg_file(pkg, name, ".msg", list(share_dirs() if dirs is None else dirs))
    if f is None:
        return False
    for line in f.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line:          # blank, comment, constant
            continue
        return line.split()[0] in ("std_msgs/Header", "std_msgs/msg/Header", "Header")
    return False


def cdr_stamp_ns(data: bytes) -> int:
    """The leading ``builtin_interfaces/Time`` of a CDR message (Header stamp, or a Clock)
    in nanoseconds, read from the bytes without deserializing."""
    if len(data) < 12:
        raise InputError("CDR message length", len(data), "at least 12 bytes (encapsulation + stamp)")
    # encapsulation id: CDR_LE = 0x0001, CDR_BE = 0x0000
    sec, nsec = (_STAMP_LE if data[1] & 1 else _STAMP_BE).unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


_STAMP_LE = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")

# --------------------------------------------------------------------------- schemas

_SECTION_LINE = re.compile(r"^={3,}\s*$", re.MULTILINE)
_MSG_LINE = re.compile(r"^MSG:\s+(\S+)\s*$", re.MULTILINE)
# a field or constant line: type (bounded string, array), name, then a default or "=" value
_FIELD_LINE = re.compile(r"([A-Za-z][A-Za-z0-9_/]*(?:<=\d+)?(?:\[(?:<=)?\d*\])?)\s+"
                         r"([A-Za-z][A-Za-z0-9_]*)(\s*=.*|\s.*)?")


def short_type(name: str) -> str:
    """``pkg/msg/Type`` or ``pkg/Type`` -> ``pkg/Type``."""
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) in (2, 3) else name


def same_type(a: str, b: str) -> bool:
    """Whether two type names (``pkg/msg/Type`` or ``pkg/Type``) name the same type."""
    return short_type(a) == short_type(b)


def _uncommented(line: str) -> str:
    """A definition line without its comment (a ``#`` inside quotes is a value's)."""
    quote = None
    for i, c in enumerate(line):
        if quote:
            quote = None if c == quote else quote
        elif c in "\"'":
            quote = c
        elif c == "#":
            return line[:i].strip()
    return line.strip()


def definition_fields(type_name: str, text: str) -> dict[str, tuple]:
    """The messages a ``ros2msg`` definition text (a type's ``.msg`` text, then each
    dependency after a line of ``=`` and ``MSG: pkg/Type``) defines, as their CDR bytes
    carry them: ``{pkg/Type: ((field type, field name), ...)}`` in order, every field type
    written ``pkg/Type``; comments, spacing, constants and default values are left out
    (they are not in the bytes), so two writers' texts of one type compare equal.
    ValueError when a line is no field or constant."""
    out: dict[str, tuple] = {}
    name = short_type(type_name)
    for k, section in enumerate(_SECTION_LINE.split(text)):
        m = _MSG_LINE.search(section)
        if m:
            name = short_type(m.group(1))
            section = section[:m.start()] + section[m.end():]
        elif k:
            raise ValueError(f"section {k + 1} has no 'MSG: pkg/Type' line")
        pkg = name.split("/")[0]
        fields = []
        for line in section.splitlines():
            line = _uncommented(line)
            if not line:
                continue
            m = _FIELD_LINE.fullmatch(line)
            if m is None:
                raise ValueError(f"{line[:80]!r} in {name} is no field or constant")
            ftype, fname, tail = m.groups()
            if tail and tail.lstrip().startswith("="):
                continue                                  # a constant
            base = re.sub(r"\[[^\]]*\]$", "", ftype)
            array = ftype[len(base):]
            if re.sub(r"<=\d+$", "", base) not in _PRIMITIVES:
                base = (short_type(base) if "/" in base else
                        "std_msgs/Header" if base == "Header" else f"{pkg}/{base}")
            fields.append((base + array, fname))
        if name in out:
            raise ValueError(f"{name} is defined twice")
        out[name] = tuple(fields)
    return out


def definition_difference(type_name: str, text: str, expected: str) -> str | None:
    """How the ``ros2msg`` definition ``text`` of ``type_name`` differs from ``expected``
    (:func:`definition_fields` of the types the root reaches, in words), or None when
    they define the same messages."""
    try:
        got = definition_fields(type_name, text)
    except ValueError as exc:
        return f"it does not parse ({exc})"
    want = definition_fields(type_name, expected)
    todo, seen = [short_type(type_name)], set()
    while todo:
        t = todo.pop()
        if t in seen:
            continue
        seen.add(t)
        if t not in got:
            return f"it does not define {t}"
        if got[t] != want.get(t):
            mine, theirs = [" ".join(e) for e in got[t]], [" ".join(e) for e in want.get(t, ())]
            first = next((i for i, (a, b) in enumerate(zip(mine, theirs)) if a != b), min(len(mine), len(theirs)))
            a = mine[first] if first < len(mine) else "(nothing)"
            b = theirs[first] if first < len(theirs) else "(nothing)"
            return f"{t} field {first + 1} is {a!r}, the installed definition has {b!r}"
        for ftype, _ in want[t]:
            base = re.sub(r"\[[^\]]*\]$", "", ftype)
            if "/" in base:
                todo.append(base)
    return None


def check_schema(topic: str, schema: Schema | None, type_name: str, expected: str, file: str | Path) -> None:
    """Refuse ``topic``'s channel unless its schema is a ``ros2msg`` definition of
    ``type_name`` that defines the same messages as ``expected`` (:func:`definition_difference`)."""
    quantity = f"schema of topic {topic} in {file}"
    if schema is None or schema.encoding != "ros2msg" or not same_type(schema.name, type_name):
        got = "(none)" if schema is None else f"{schema.name} ({schema.encoding or 'no encoding'})"
        raise InputError(quantity, got, f"a ros2msg schema of {type_name}")
    try:
        text = bytes(schema.data).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(quantity, f"{schema.name} with bytes that are not UTF-8 text (byte {exc.start})",
                         f"the ros2msg definition of {type_name}") from None
    diff = definition_difference(type_name, text, expected)
    if diff is not None:
        raise InputError(quantity, f"{schema.name} with another definition: {diff}",
                         f"the definition of {type_name} installed here (the type the readers' layouts are made from)")
