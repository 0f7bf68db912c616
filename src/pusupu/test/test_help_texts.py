"""Every command's ``--help`` is a text for users: what the command does in a few lines,
the options, examples of the command typed as a user types it; no reST roles or
backticks, no module or class names, no design text (that is in the module docstrings
and docs/design.md). Checked for ``pusupu``, each subcommand (``bag``'s tools too) and
the two ``python -m`` tools."""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from pusupu import cli

from pusupu_sim import single_axis

from pusupu_experiments import tuning
from pusupu.commands import SUBCOMMANDS

BAG_TOOLS = ("repair",)
PUSUPU_COMMANDS = [[], *([name] for name in SUBCOMMANDS), *(["bag", tool] for tool in BAG_TOOLS)]
MODULE_TOOLS = {"python -m pusupu_experiments.tuning": tuning.main,
                "python -m pusupu_sim.single_axis": single_axis.main}
MAX_TEXT_LINES = 40         # the help without its option and argument lists
MAX_WIDTH = 80              # description and epilog are printed as written, never re-wrapped
SECTION = re.compile(r"^(positional arguments|options|optional arguments):$")
REST = re.compile(r"`|:(class|func|mod|meth|data|attr|exc|obj|ref|doc|term):")
CAMEL_CASE = re.compile(r"\b[A-Z][a-z]+[A-Z][a-z]+\w*")      # class names: GraphRun, BagWriter (not QoS)
# the packages' names (a module is named after its package): not the node /pusupu_replay
PACKAGES = sorted(p.name for p in Path(__file__).resolve().parents[2].glob("pusupu_*") if p.is_dir())
MODULE_NAME = re.compile(r"\b(%s)\b" % "|".join(PACKAGES))


def blocks(text: str) -> list[list[str]]:
    """The help's paragraphs (argparse separates usage, description, each argument list and
    the epilog's paragraphs by one blank line)."""
    out: list[list[str]] = [[]]
    for line in text.splitlines():
        if line.strip():
            out[-1].append(line)
        elif out[-1]:
            out.append([])
    return [b for b in out if b]


def user_text(text: str) -> list[list[str]]:
    """The paragraphs written for the command: neither usage nor an argument list."""
    return [b for b in blocks(text) if not b[0].startswith("usage:") and not SECTION.match(b[0])]


def examples(text: str) -> list[str]:
    found = [b for b in blocks(text) if b[0] == "examples:"]
    assert len(found) == 1, text
    return [line.strip() for line in found[0][1:]]


def pusupu_help(command: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as info:
        cli.main([*command, "--help"])
    assert info.value.code == 0
    return capsys.readouterr().out


def module_help(prog: str, capsys) -> str:
    with pytest.raises(SystemExit) as info:
        MODULE_TOOLS[prog](["--help"])
    assert info.value.code == 0
    return capsys.readouterr().out


def check_user_help(text: str, prog: str) -> None:
    assert text.startswith(f"usage: {prog} "), text[:200]
    assert not REST.search(text), REST.search(text).group(0)
    assert not CAMEL_CASE.search(text), CAMEL_CASE.search(text).group(0)
    assert not MODULE_NAME.search(text.replace(prog, "")), MODULE_NAME.search(text.replace(prog, "")).group(0)
    assert "design.md" not in text and "§" not in text
    own = user_text(text)
    lines = [line for b in own for line in b]
    assert len(lines) + len(own) <= MAX_TEXT_LINES, "\n".join(lines)   # with one blank line between paragraphs
    assert all(len(line) <= MAX_WIDTH for line in lines), [line for line in lines if len(line) > MAX_WIDTH]
    # what it does: a paragraph of its own above the options, then the examples below them
    assert own[0][0] != "examples:" and 1 <= len(own[0]) <= 5, own[0]
    assert any(e == prog or e.startswith(prog + " ") for e in examples(text)), examples(text)


@pytest.fixture(autouse=True)
def fixed_width(monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")      # argparse wraps the option lists to the terminal's width


@pytest.mark.parametrize("command", PUSUPU_COMMANDS, ids=lambda c: " ".join(["pusupu", *c]))
def test_pusupu_help_is_a_text_for_users(command, capsys):
    check_user_help(pusupu_help(command, capsys), " ".join(["pusupu", *command]))


@pytest.mark.parametrize("prog", list(MODULE_TOOLS))
def test_module_tool_help_is_a_text_for_users(prog, capsys):
    check_user_help(module_help(prog, capsys), prog)


def test_every_bag_tool_is_checked(capsys):
    text = pusupu_help(["bag"], capsys)
    listed = {m.group(1) for m in re.finditer(r"^    (\S+)\s", text, re.MULTILINE)}
    assert listed == set(BAG_TOOLS)


@pytest.mark.parametrize("command", PUSUPU_COMMANDS, ids=lambda c: " ".join(["pusupu", *c]))
def test_every_example_parses(command, capsys):
    """An example a user copies runs: each ``pusupu`` line of a help's examples is accepted by
    the parser (options, choices and types; VAR=value prefixes are the shell's)."""
    lines = examples(pusupu_help(command, capsys))
    words = [shlex.split(line) for line in lines]
    words = [[w for w in line if not re.fullmatch(r"[A-Z_]+=\S*", w)] for line in words]
    ours = [w[1:] for w in words if w[0] == "pusupu" and "--help" not in w]
    assert ours or command == ["bag"], lines
    for argv in ours:
        args = cli.build_parser(argv[0]).parse_args(argv)
        assert args.command == argv[0]
