"""Strict YAML loading: the one way pusupu reads a parameter or scenario file.

A file with an unknown key, a missing required key or a value of the wrong kind
is refused with an :class:`~pusupu_common.validation.InputError` that names the
file and the key, before anything runs. So is a file that is not YAML text: one
larger than :data:`MAX_FILE_BYTES`, one that is not UTF-8 (a binary file), one
nested deeper than :data:`MAX_DEPTH` levels, or a mapping that gives the same key
twice (YAML 1.2 forbids it; PyYAML would silently keep the last value). Anchors and
aliases may share a block, but together they may add at most :data:`MAX_ALIAS_NODES`
nodes to the document and may not refer to themselves: a few hundred bytes of nested
aliases ("billion laughs") would otherwise stand for 10^9 values, which any walk over
the data or ``repr`` of it builds in full. :func:`parse_yaml` reads YAML text (a
``--set`` value, a bag's ``metadata.yaml``) with the same rules.
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import yaml

from pusupu_common.validation import InputError

#: the largest YAML file pusupu reads [bytes] (the shipped ones are a few kB)
MAX_FILE_BYTES = 4 * 1024 * 1024
#: the deepest nesting of mappings and lists accepted (the shipped files use 3)
MAX_DEPTH = 32
#: the most nodes anchors and aliases may add to a document, each alias counted as a
#: copy of what it names (the shipped files use none; a shared block of gains is tens)
MAX_ALIAS_NODES = 10_000


class _Strict:
    """The rules both loaders share: no key twice in a mapping, and aliases that neither
    expand beyond MAX_ALIAS_NODES nodes, nor nest beyond MAX_DEPTH, nor refer to
    themselves (checked on the composed node graph, before anything is built from it)."""

    name = None             # the file (or option) InputErrors name

    def get_single_node(self):
        node = super().get_single_node()
        if node is not None:
            self._check_aliases(node)
        return node

    def _check_aliases(self, root) -> None:
        # An alias is the very node its anchor names, so the composed document is a graph;
        # each node's size and height with every alias expanded are computed once (memo).
        memo: dict[int, tuple[int, int]] = {}       # id(node) -> (nodes, nesting levels)
        open_nodes: set[int] = set()

        def walk(node, above: int) -> tuple[int, int]:
            key = id(node)
            if key in open_nodes:
                raise InputError("alias", f"to the anchor at line {node.start_mark.line + 1}, inside itself",
                                 "aliases to a node outside themselves (a recursive alias never ends)",
                                 self.name)
            if key not in memo:
                if isinstance(node, yaml.MappingNode):
                    kids = [n for pair in node.value for n in pair]
                else:
                    kids = node.value if isinstance(node, yaml.SequenceNode) else []
                if isinstance(node, yaml.CollectionNode) and above + 1 > MAX_DEPTH:
                    raise InputError("nesting depth", f"more than {MAX_DEPTH} levels, aliases expanded "
                                     f"(line {node.start_mark.line + 1})",
                                     f"at most {MAX_DEPTH} nested mappings or lists", self.name)
                open_nodes.add(key)
                below = [walk(k, above + 1) for k in kids]
                open_nodes.discard(key)
                memo[key] = (1 + sum(n for n, _ in below),
                             int(isinstance(node, yaml.CollectionNode)) + max((h for _, h in below), default=0))
            size, height = memo[key]
            if above + height > MAX_DEPTH:
                raise InputError("nesting depth", f"more than {MAX_DEPTH} levels, aliases expanded "
                                 f"(line {node.start_mark.line + 1})",
                                 f"at most {MAX_DEPTH} nested mappings or lists", self.name)
            return size, height

        added = walk(root, 0)[0] - len(memo)
        if added > MAX_ALIAS_NODES:
            raise InputError("anchors and aliases", f"{added} nodes added by expanding them",
                             f"aliases that add at most {MAX_ALIAS_NODES} nodes to the document "
                             "(write the values out instead)", self.name)

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":   # '<<' merges may override
                continue
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                if key in seen:
                    raise InputError(f"key {key!r}", f"given twice (lines {seen[key]} and {line})",
                                     "each key once in a mapping", self.name)
                seen[key] = line
            except TypeError:       # an unhashable key: SafeConstructor refuses it below
                continue
        return super().construct_mapping(node, deep=deep)


class _Loader(_Strict, yaml.SafeLoader):
    """SafeLoader that also reads ``2.0e7`` and ``1e-3`` as floats.

    YAML 1.1 (PyYAML) requires a dot and a signed exponent, so ``2.0e7`` would
    silently become the string "2.0e7"; YAML 1.2 and every engineer read it as
    a number. It also refuses duplicate keys, aliases beyond their bound and nesting
    beyond MAX_DEPTH (the composer recurses once per level: 20 000 levels would be a
    RecursionError).
    """

    _depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.ScalarEvent, yaml.AliasEvent):     # leaves do not nest
            return super().compose_node(parent, index)
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise InputError("nesting depth", f"more than {MAX_DEPTH} levels at line {mark.line + 1}",
                                 f"at most {MAX_DEPTH} nested mappings or lists", self.name)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


# libyaml's parser, when PyYAML has it (about 8 times faster, for long machine-written
# files such as a bag's metadata.yaml); libyaml itself stops at 1000 levels, so the
# nesting is checked after composing (_Strict), before anything is built.
_FastLoader = type("_FastLoader", (_Strict, getattr(yaml, "CSafeLoader", _Loader)), {})

for _cls in (_Loader, _FastLoader):
    _cls.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
        list("-+0123456789."))


def parse_yaml(text: str, where: str, fast: bool = False) -> Any:
    """The value of the YAML text ``text`` under the rules of :func:`read_yaml` (no key
    twice, bounded nesting and aliases), any kind of value; ``where`` (a file, an option)
    is named by the InputError of a text that breaks them or is not YAML. ``fast``: with
    libyaml's parser, for long machine-written texts."""
    loader = None
    try:
        loader = (_FastLoader if fast else _Loader)(text)      # the reader checks the characters here
        loader.name = where           # InputErrors raised while loading name it
        return loader.get_single_data()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
        raise InputError("YAML", f"{problem}{at}", "valid YAML text", where) from None
    finally:
        if loader is not None:
            loader.dispose()


def read_yaml(path: str | Path, fast: bool = False) -> dict:
    """Read a YAML mapping from ``path``; refuse anything else, naming the file.
    ``fast``: libyaml's parser (:func:`parse_yaml`), for long machine-written files."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise InputError("file", str(path), f"a readable YAML file ({exc.strerror})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise InputError("file size", f"more than {MAX_FILE_BYTES} bytes", f"a YAML file of at most "
                         f"{MAX_FILE_BYTES} bytes", str(path))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError("file", str(path), f"a UTF-8 text YAML file (byte {exc.start} is not UTF-8: "
                         "is it a binary file?)") from None
    if "\0" in text:
        raise InputError("file", str(path), "a YAML text file (it holds NUL bytes: is it a binary file?)")
    data = parse_yaml(text, str(path), fast)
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


@lru_cache(maxsize=1)
def _plant_schema() -> dict:
    # read once per process: every controller and the planner ask for drive constants
    ref = resources.files("pusupu_plant_sim") / "schema" / "plant.yaml"
    with resources.as_file(ref) as path:
        return read_yaml(path, fast=True)


def drive_value(key: str) -> float:
    """One constant of the drives (the ``pusupu_plant_sim`` plant schema's parameter
    ``drive.<key>``, its default): the single source of what the controllers must know of
    the drives they command (the screw lead, the speed limit). Read from the schema file
    as YAML, without importing the plant."""
    entry = _plant_schema().get("parameters", {}).get(f"drive.{key}")
    if not isinstance(entry, Mapping) or "default" not in entry:
        raise InputError("pusupu_plant_sim/schema/plant.yaml: parameters", f"drive.{key}",
                         "a drive parameter with a default")
    return float(entry["default"])
