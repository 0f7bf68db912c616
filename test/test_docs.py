"""The documentation matches the tree it is in.

* Every ``docs/design.md §N.M`` reference in the repository (code comments, YAML,
  message definitions, tools, benches, Markdown) names a numbered heading that exists
  in ``docs/design.md``, and every bare ``§N.M`` inside ``docs/design.md`` does too, so
  renumbering or removing a section without its references fails here.
* No reference to the old, external design notes is left (they were cited as the
  upper-case word followed by a section number).
* The topic table of ``docs/design.md`` is the graph of ``pusupu_ros.lockstep``.
* The docs name no paths of a particular machine.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "docs" / "design.md"

HEADING = re.compile(r"^#{2,6}[ \t]+(\d+(?:\.\d+)*)\.?[ \t]+\S", re.M)
SECTION = r"§\s*(\d+(?:\.\d+)*)"
# "docs/design.md §3.2", also "`docs/design.md` §3.2" and "docs/design.md §2.4, §3.2 and §11.5"
REFERENCE = re.compile(r"docs/design\.md`?((?:(?:\s*,\s*|\s+and\s+|\s+)§\s*\d+(?:\.\d+)*)+)")
# the old external notes' citation form, built so this file does not match itself
OLD_CITATION = re.compile(r"\b" + "DES" + r"IGN(?:\s+section)?\s+\d")
SKIP_DIRS = {".git", ".venv", "venv", "build", "install", "log", "runs", "__pycache__", ".pytest_cache"}
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".msg", ".txt", ".cfg", ".xml", ".toml", ".ini", ".sh"}
MACHINE_PATHS = re.compile(r"(?<![\w.])/(?:work|root|home|tmp)/")


def section_numbers(design_text: str) -> set[str]:
    return set(HEADING.findall(design_text))


def references(text: str) -> list[tuple[int, str]]:
    """(line number, section) of every ``docs/design.md §N.M`` reference in ``text``."""
    out = []
    for m in REFERENCE.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        out += [(line, s) for s in re.findall(SECTION, m.group(1))]
    return out


def self_references(design_text: str) -> list[tuple[int, str]]:
    """(line number, section) of every bare ``§N.M`` inside the design document."""
    return [(design_text.count("\n", 0, m.start()) + 1, m.group(1)) for m in re.finditer(SECTION, design_text)]


def broken_references(files: dict[str, str], sections: set[str]) -> list[str]:
    return [f"{path}:{line}: §{s}" for path, text in files.items() for line, s in references(text)
            if s not in sections]


def tree_texts() -> dict[str, str]:
    """Relative path -> text of every text file of the working tree (build output skipped)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(ROOT):
        dirnames[:] = [d for d in dirnames if d not in SKIP_DIRS and not d.endswith(".egg-info")]
        for name in filenames:
            path = Path(dirpath) / name
            if path.suffix not in TEXT_SUFFIXES and name not in ("with-venv", "run"):
                continue
            try:
                out[str(path.relative_to(ROOT))] = path.read_text(encoding="utf-8")
            except (UnicodeDecodeError, OSError):
                continue
    return out


def test_design_sections_are_numbered_consistently():
    numbers = HEADING.findall(DESIGN.read_text(encoding="utf-8"))
    assert len(numbers) == len(set(numbers)), "a section number is used twice"
    top = [int(n) for n in numbers if "." not in n]
    assert top == list(range(1, len(top) + 1)), f"top-level sections not 1..n in order: {top}"
    for n in numbers:
        parent = n.rsplit(".", 1)[0]
        assert "." not in n or parent in numbers, f"§{n} has no parent section §{parent}"


def test_every_design_reference_names_an_existing_section():
    design = DESIGN.read_text(encoding="utf-8")
    sections = section_numbers(design)
    files = tree_texts()
    found = sum(len(references(t)) for t in files.values())
    assert found >= 20, f"only {found} references to docs/design.md found: is the pattern still right?"
    broken = broken_references(files, sections)
    broken += [f"docs/design.md:{line}: §{s}" for line, s in self_references(design) if s not in sections]
    assert not broken, "references to missing sections of docs/design.md:\n" + "\n".join(broken)


def test_checker_reports_a_reference_to_a_renamed_section():
    # the checker itself can fail: a reference to a section that is not (or no longer) there
    design = "# T\n\n## 1. One\n\n### 1.1 First\n\n## 2. Two\n"
    sections = section_numbers(design)
    assert sections == {"1", "1.1", "2"}
    files = {"a.py": "x = 1  # see docs/design.md §1.1\n",
             "b.yaml": "# docs/design.md §1.1, §1.2 and §3\n",
             "c.md": "see `docs/design.md` §2\n"}
    assert broken_references(files, sections) == ["b.yaml:1: §1.2", "b.yaml:1: §3"]
    renumbered = section_numbers(design.replace("### 1.1 First", "### 1.2 First"))
    assert broken_references(files, renumbered) == ["a.py:1: §1.1", "b.yaml:1: §1.1", "b.yaml:1: §3"]


def test_no_citation_of_the_old_design_notes_is_left():
    stale = [f"{path}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)}"
             for path, text in tree_texts().items() for m in OLD_CITATION.finditer(text)]
    assert not stale, ("citations of design notes that are not in the repository (point them to a "
                       "section of docs/design.md):\n" + "\n".join(stale))


def _design_topic_rows() -> dict[str, tuple[str, str, set[str]]]:
    """topic -> (type, publisher, subscribers) from the table with a 'topic | type' header."""
    rows, in_table = {}, False
    for line in DESIGN.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[:4] == ["topic", "type", "publisher", "subscribers"]:
            in_table = True
            continue
        if in_table and not line.startswith("|"):
            break
        if in_table and cells[0].startswith("`/"):
            subs = {s.strip() for s in cells[3].split(",")}
            rows[cells[0].strip("`")] = (cells[1].strip("`"), cells[2], subs)
    return rows


def test_design_topic_table_is_the_lockstep_graph():
    from pusupu_ros import lockstep as ls

    rows = _design_topic_rows()
    assert set(rows) == set(ls.TOPIC), "topics of docs/design.md §11.2 differ from lockstep.TOPICS"
    for topic, t in ls.TOPIC.items():
        assert rows[topic][0] == t.type, topic
    for topic, (publisher, subscribers) in ls.GRAPH.items():
        _, pub, subs = rows[topic]
        assert pub == publisher, topic
        assert subs == set(subscribers), topic


def test_docs_name_no_machine_paths():
    docs = [p for p in (ROOT / "docs").rglob("*.md")] + [ROOT / "CONTRIBUTING.md", ROOT / "README.md"]
    found = [f"{p.relative_to(ROOT)}: {m.group(0)}" for p in docs
             for m in MACHINE_PATHS.finditer(p.read_text(encoding="utf-8"))]
    assert not found, "paths of one machine in the docs:\n" + "\n".join(found)


def test_readme_links_the_design_and_the_contributing_guide():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for target in ("docs/design.md", "CONTRIBUTING.md"):
        assert f"]({target})" in readme, target
        assert (ROOT / target).is_file(), target
