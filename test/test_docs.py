"""The documentation matches the tree it is in.

* Every ``docs/design.md §N.M`` reference in the repository (code comments, YAML,
  message definitions, tools, benches, Markdown) names a numbered heading that exists
  in ``docs/design.md``, and every bare ``§N.M`` inside ``docs/design.md`` does too, so
  renumbering or removing a section without its references fails here.
* No reference to the old, external design notes is left (they were cited as the
  upper-case word followed by a section number).
* The generated reference (``docs/reference/*.md``) is what ``tools/docs_reference.py``
  writes from the code now: a topic, a parameter, a key set, an option or a package
  changed without the pages fails here.
* The site builds offline with ``mkdocs build --strict`` (no warning: every page in the
  navigation, every link and anchor found), and every relative link of ``docs/``,
  ``README.md`` and ``CONTRIBUTING.md`` resolves.
* The README stays a front page: at most 200 lines, the two commands, links to the
  design, the contributing guide and the docs.
* The docs name no paths of a particular machine.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from markdown.extensions.toc import slugify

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


# --------------------------------------------------------------------------- the README

README_MAX_LINES = 200


def test_readme_is_a_front_page():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= README_MAX_LINES, "the README grew: move the detail into docs/"
    # the two set-up commands, exactly, and CI runs the second
    assert "```bash\n./with-venv pusupu run\n./with-venv pytest\n```" in text
    assert (ROOT / ".ci" / "run").read_text(encoding="utf-8").rstrip().endswith("./with-venv pytest")
    for page in ("docs/guide/first-run.md", "docs/guide/outputs.md", "docs/results.md", "docs/benchmarks.md",
                 "docs/reference/parameters.md"):
        assert f"]({page})" in text, page


@pytest.mark.slow
def test_readme_python_block_runs_as_written(tmp_path):
    """The README's API example is a script a user can run: it does what it says."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    (block,) = re.findall(r"```python\n(.*?)```", text, re.S)
    script = tmp_path / "readme_example.py"
    script.write_text(block)
    env = dict(os.environ, PUSUPU_RUNS=str(tmp_path / "runs"))
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    (run,) = [d for d in (tmp_path / "runs").iterdir() if d.name != "latest"]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["force_controller"] == "pi"
    assert r.stdout.strip() == str(summary["branch_force_error_N"]["mean_abs"])


# --------------------------------------------------------------------------- the generated reference

def reference_generator():
    """tools/docs_reference.py as a module (a script, not a package: loaded from its file)."""
    spec = importlib.util.spec_from_file_location("docs_reference", ROOT / "tools" / "docs_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_generated_reference_is_current():
    gen = reference_generator()
    texts = gen.pages()
    assert set(texts) == {"topics.md", "parameters.md", "summary-keys.md", "cli.md", "packages.md"}
    # argparse lays --help out differently across Python versions: the command-line page
    # is compared on the version that wrote it (the one CI runs)
    wrote = re.search(r"argparse's of Python (\d+\.\d+)", (gen.OUT / "cli.md").read_text(encoding="utf-8"))
    if wrote and wrote.group(1) != "%d.%d" % sys.version_info[:2]:
        texts.pop("cli.md")
    stale = gen.stale(texts, gen.OUT)
    assert not stale, ("docs/reference is stale (run ./with-venv python tools/docs_reference.py): "
                       + ", ".join(stale))


def test_reference_pages_hold_the_code_tables():
    from pusupu_common import contract

    gen = reference_generator()
    assert contract.topics_markdown() in (gen.OUT / "topics.md").read_text(encoding="utf-8")
    params = (gen.OUT / "parameters.md").read_text(encoding="utf-8")
    assert gen.parameter_tables() in params
    for node, schema in gen.node_schemas().items():
        assert f"## {node}\n" in params
        assert all(f"| `{name}` |" in params for name in schema.names()), node
    cli_text = (gen.OUT / "cli.md").read_text(encoding="utf-8")
    assert all(f"## pusupu {name}\n" in cli_text for name in gen.command_names())


def test_staleness_check_names_a_changed_or_missing_page(tmp_path):
    gen = reference_generator()
    texts = {"a.md": "one\n", "b.md": "two\n"}
    (tmp_path / "a.md").write_text("one\n")
    (tmp_path / "b.md").write_text("two\n")
    assert gen.stale(texts, tmp_path) == []
    (tmp_path / "b.md").write_text("two, edited by hand\n")
    assert gen.stale(texts, tmp_path) == ["b.md"]
    (tmp_path / "a.md").unlink()
    assert gen.stale(texts, tmp_path) == ["a.md", "b.md"]


# --------------------------------------------------------------------------- the site and its links

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", re.S | re.M)
INLINE_CODE = re.compile(r"`[^`\n]*`")


def anchors(markdown_text: str) -> set[str]:
    """The heading anchors of a page, as the site's table of contents makes them."""
    text = FENCE.sub("", markdown_text)
    out: set[str] = set()
    for title in re.findall(r"^#{1,6}[ \t]+(.+?)[ \t]*#*[ \t]*$", text, re.M):
        base = slugify(INLINE_CODE.sub(lambda m: m.group(0).strip("`"), title), "-")
        slug, n = base, 0
        while slug in out:             # a repeated heading gets _1, _2, ...
            n += 1
            slug = f"{base}_{n}"
        out.add(slug)
    return out


def broken_links(files: dict[Path, str]) -> list[str]:
    """Each relative link of ``files`` (path -> Markdown) whose file or anchor is missing."""
    found = []
    for path, text in files.items():
        for target in LINK.findall(INLINE_CODE.sub("", FENCE.sub("", text))):
            if re.match(r"[a-z][a-z0-9+.-]*:", target):            # http:, mailto: ...
                continue
            file_part, _, anchor = target.partition("#")
            dest = (path.parent / file_part).resolve() if file_part else path
            if dest not in files and not dest.exists():
                found.append(f"{path}: {target} (no such file)")
            elif anchor and dest.suffix == ".md":
                dest_text = files.get(dest) or dest.read_text(encoding="utf-8")
                if anchor not in anchors(dest_text):
                    found.append(f"{path}: {target} (no such heading)")
    return found


def doc_files() -> dict[Path, str]:
    paths = sorted((ROOT / "docs").rglob("*.md")) + [ROOT / "README.md", ROOT / "CONTRIBUTING.md"]
    return {p.resolve(): p.read_text(encoding="utf-8") for p in paths}


def test_every_relative_link_resolves():
    files = doc_files()
    n = sum(len(LINK.findall(t)) for t in files.values())
    assert n >= 100, f"only {n} links found: is the pattern still right?"
    broken = broken_links(files)
    assert not broken, "broken links:\n" + "\n".join(broken)


def test_link_checker_reports_a_missing_file_or_heading(tmp_path):
    a, b = tmp_path / "a.md", tmp_path / "b.md"
    b.write_text("# B\n\n## 2.1 Packages and `pusupu`\n")
    files = {a: "[ok](b.md) [ok](b.md#21-packages-and-pusupu) [ok](#a) `[not a link](x.md)`\n# A\n"
                "[gone](c.md) [renamed](b.md#22-packages) <https://example.org> [web](https://example.org)\n",
             b: b.read_text()}
    assert broken_links(files) == [f"{a}: c.md (no such file)", f"{a}: b.md#22-packages (no such heading)"]


def test_site_builds_offline_without_warnings(tmp_path):
    site = tmp_path / "site"
    # a proxy that does not exist: anything the build tried to fetch would fail it
    env = dict(os.environ, HTTP_PROXY="http://127.0.0.1:9", HTTPS_PROXY="http://127.0.0.1:9",
               http_proxy="http://127.0.0.1:9", https_proxy="http://127.0.0.1:9", NO_PROXY="", no_proxy="")
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "WARNING" not in r.stdout + r.stderr
    pages = sorted(p.relative_to(ROOT / "docs").with_suffix(".html") for p in (ROOT / "docs").rglob("*.md"))
    missing = [str(p) for p in pages if not (site / p).is_file()]
    assert not missing, missing
    # nothing the pages load comes from another host: the site works offline
    remote = [f"{p.name}: {m}" for p in site.rglob("*.html")
              for m in re.findall(r"<(?:script|link|img)[^>]*(?:src|href)=\"(?:https?:)?//[^\"]+\"",
                                  p.read_text(encoding="utf-8"))]
    assert not remote, remote
