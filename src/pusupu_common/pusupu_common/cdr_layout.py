"""Where the numbers of a fixed-layout CDR message are (no ROS import).

A lockstep publisher's messages have the same strings and array lengths every step
(:data:`pusupu_common.contract.LAYOUTS`), so the byte offset of every number is fixed.
:func:`cdr_layout` walks a message's fields in CDR (XCDR1, little-endian) order and gives
those offsets; it is the one walk both sides use: ``pusupu_ros.cdr.CdrTemplate`` walks an
rclpy message (and checks the result against rclpy's ``serialize_message``), and the
ROS-free readers walk a ``ros2msg`` definition with the contract's strings and lengths
(:func:`definition_layout`), so a bag is read with the layout its publisher wrote.
"""

from __future__ import annotations

import re
import struct
from typing import Any, Callable, Iterable, Mapping

from pusupu_common.validation import InputError

# IDL primitive type names (as rclpy's get_fields_and_field_types spells them) -> struct code
PRIMITIVES = {"boolean": "?", "octet": "B", "uint8": "B", "int8": "b", "char": "B", "int16": "h",
              "uint16": "H", "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q",
              "float": "f", "double": "d"}
# .msg primitive names that IDL spells otherwise
_MSG_TO_IDL = {"float64": "double", "float32": "float", "bool": "boolean", "byte": "octet", "char": "uint8"}

#: fields_of(node) -> (name, IDL type, value) per field, in declaration order; the value is
#: the nested node of a message field, the text of a string, the strings of a string
#: sequence, and a number array's values or its length
FieldsOf = Callable[[Any], Iterable[tuple[str, str, Any]]]


_U32 = struct.Struct("<I")


def _align(pos: int, n: int) -> int:
    return pos + (-pos) % n


def _string(text: str, pos: int, fixed: list) -> int:
    """A CDR string at ``pos``: its length (with the NUL) and bytes, one fixed range."""
    pos = _align(pos, 4)
    data = text.encode()
    fixed.append((pos + 4, pos + 8 + len(data) + 1, _U32.pack(len(data) + 1) + data + b"\0"))
    return pos + 4 + len(data) + 1


def cdr_layout(root: Any, fields_of: FieldsOf) -> tuple[int, dict, list]:
    """(size, numbers, fixed) of a message: its CDR stream's length after the 4-byte
    encapsulation, ``numbers[path] = (byte offset, struct code, count)`` for every primitive
    or primitive array (count 0 for a scalar; offsets from the start of the message,
    encapsulation included) and ``fixed``: the (start, end, bytes) ranges of the string and
    sequence-length parts (the same in every message of the layout)."""
    numbers: dict = {}
    fixed: list = []
    size = _walk(root, fields_of, "", 0, numbers, fixed)
    return size, numbers, fixed


def _walk(node, fields_of: FieldsOf, prefix: str, pos: int, numbers: dict, fixed: list) -> int:
    for name, t, v in fields_of(node):
        path = prefix + name
        if t in PRIMITIVES:
            size = struct.calcsize(PRIMITIVES[t])
            pos = _align(pos, size)
            numbers[path] = (pos + 4, PRIMITIVES[t], 0)
            pos += size
        elif t == "string":
            pos = _string(v, pos, fixed)
        elif t.startswith("sequence<") or t.endswith("]"):
            n = v if isinstance(v, int) else len(v)
            if t.startswith("sequence<"):
                inner = t[len("sequence<"):-1].split(",")[0].strip()
                pos = _align(pos, 4)
                fixed.append((pos + 4, pos + 8, _U32.pack(n)))
                pos += 4
            else:
                inner = t[:t.index("[")]
            if inner == "string":
                for text in v:
                    pos = _string(text, pos, fixed)
            elif inner in PRIMITIVES:
                size = struct.calcsize(PRIMITIVES[inner])
                if n:           # no alignment for zero elements (CDR); an empty array has
                    pos = _align(pos, size)      # no numbers (count 0 would read as a scalar)
                    numbers[path] = (pos + 4, PRIMITIVES[inner], n)
                pos += size * n
            else:
                raise InputError("CDR template field", path, "primitive, string or arrays of them")
        elif "/" in t:
            pos = _walk(v, fields_of, path + ".", pos, numbers, fixed)
        else:
            raise InputError("CDR template field", f"{path}: {t}", "a known ROS 2 field type")
    return pos


def idl_type(msg_type: str) -> str:
    """A ``.msg`` field type as IDL spells it: ``float64[]`` -> ``sequence<double>``,
    ``float64[6]`` -> ``double[6]``, ``string[<=3]`` -> ``sequence<string, 3>``."""
    m = re.fullmatch(r"(.*?)(\[(<=)?(\d*)\])?", msg_type)
    base, array, bounded, n = m.group(1), m.group(2), m.group(3), m.group(4)
    base = _MSG_TO_IDL.get(base, base)
    if not array:
        return base
    if n and not bounded:
        return f"{base}[{n}]"
    return f"sequence<{base}, {n}>" if n else f"sequence<{base}>"


def definition_layout(type_name: str, definitions: Mapping[str, tuple], values: Mapping[str, Any]
                      ) -> tuple[int, dict, list]:
    """:func:`cdr_layout` of a message described by its ``ros2msg`` definition:
    ``definitions``: ``{pkg/Type: ((field type, field name), ...)}`` (as
    ``pusupu_bag.definitions.definition_fields`` parses it), ``values``: field path -> the
    strings or array lengths of the layout (:data:`pusupu_common.contract.LAYOUTS`; a
    field not named is empty)."""
    def short(t: str) -> str:
        parts = t.split("/")
        return f"{parts[0]}/{parts[-1]}"

    def fields_of(node):
        tname, prefix = node
        for ftype, fname in definitions[tname]:
            t = idl_type(ftype)
            path = prefix + fname
            if "/" in t and not t.startswith("sequence<") and not t.endswith("]"):
                yield fname, t, (short(t), path + ".")
            elif t.endswith("]"):                # a fixed-size array: its declared length
                yield fname, t, int(t[t.index("[") + 1:-1])
            else:
                default = "" if t == "string" else ()
                yield fname, t, values.get(path, default)

    return cdr_layout((short(type_name), ""), fields_of)
