"""The README stands on its own and its code runs.

Every ```python block runs as written, from the repository root, each in a fresh namespace;
every ``rodplan ...`` command of a ```bash block parses with the real parser (so every
subcommand and option it names exists), and every subcommand named anywhere answers
``--help``; the options the command table shows exist; the problem-file example is YAML whose
keys are the loader's; nothing refers to a file the README cannot stand without.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import shlex

import pytest
import yaml
from conftest import ROOT

from rodplan import problem
from rodplan.cli import build_parser, main

README = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
BLOCKS = re.findall(r"^```(\w*)\n(.*?)^```", README, re.S | re.M)
#: the subcommands named in code: inline (`rodplan plan ...`) or at the start of a line
COMMANDS = sorted(set(re.findall(r"(?:`|^|&& )rodplan ([a-z]+)\b", README, re.M)))


def _blocks(kind: str) -> list[str]:
    return [text for lang, text in BLOCKS if lang == kind]


def test_the_readme_has_the_blocks_this_test_reads():
    assert len(_blocks("python")) >= 2 and len(_blocks("bash")) >= 2 and _blocks("yaml")


@pytest.mark.parametrize("index", range(len(_blocks("python"))))
def test_python_block_runs(index, monkeypatch):
    monkeypatch.chdir(ROOT)
    code = _blocks("python")[index]
    exec(compile(code, f"README.md python block {index + 1}", "exec"), {"__name__": "readme"})


def _shell_commands() -> list[list[str]]:
    """The ``rodplan ...`` commands of the bash blocks, as argument lists (without rodplan)."""
    found = []
    for block in _blocks("bash"):
        for line in block.splitlines():
            for part in re.split(r"&&|\|\||;|\|", line.split("#")[0]):
                words = shlex.split(part)
                if words and words[0] == "rodplan":
                    found.append(words[1:])
    return found


def test_shell_commands_parse():
    commands = _shell_commands()
    assert len(commands) >= 5
    parser = build_parser()
    for words in commands:
        if words[-1:] == ["--help"]:
            continue  # --help exits; every subcommand's help is run below
        args = parser.parse_args(words)
        assert callable(args.run), words


@pytest.mark.parametrize("command", COMMANDS)
def test_every_subcommand_named_has_help(command):
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as e:
        main([command, "--help"])
    assert e.value.code == 0 and out.getvalue().startswith(f"usage: rodplan {command}")


def test_the_command_table_shows_real_options():
    table = re.search(r"^## Commands\n(.*?)^## ", README, re.S | re.M).group(1)
    rows = re.findall(r"^\| `rodplan ([a-z]+)([^`]*)`", table, re.M)
    assert len(rows) == 6
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    assert sorted(name for name, _ in rows) == sorted(sub)
    for name, syntax in rows:
        p = sub[name]
        nested = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if nested:  # `rodplan experiment connection ...`
            p = nested[0].choices[syntax.split()[0]]
        options = set(p._option_string_actions)
        for opt in re.findall(r"--[a-z-]+", syntax):
            assert opt in options, (name, opt)


def test_the_problem_file_example_uses_the_loaders_keys():
    (example,) = [b for b in _blocks("yaml") if "stiffness" in b]
    d = yaml.safe_load(example)
    for section, keys in problem._KEYS.items():
        given = d if section == "" else d[section]
        assert set(given) <= set(keys), (section, set(given) - set(keys))
    assert set(problem._KEYS[""]) <= set(d)  # every top-level key is shown


def test_it_stands_on_its_own():
    assert "CONTRACT" not in README
    for link in re.findall(r"\]\(([^)#]+)\)", README):
        if not link.startswith("http"):
            assert os.path.exists(os.path.join(ROOT, link)), link
