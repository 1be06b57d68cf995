"""Running the docs' command lines: ``uwlpd`` through click's runner, tools as real processes,
synopses checked against the commands' options."""

from __future__ import annotations

import argparse
import glob
import os
import re
import runpy
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from unittest import mock

import click
from click.testing import CliRunner, Result

from tests.docs.markdown import ROOT
from uwlpd.cli.main import cli


def expanded(words: Sequence[str]) -> list[str]:
    """Words with shell globs expanded (as the shell would, against the files there now)."""
    return [w for word in words for w in (sorted(glob.glob(word)) or [word] if "*" in word else [word])]


def uwlpd(args: Sequence[str], env: Mapping[str, str | None] | None = None, ok: bool = True) -> Result:
    """``uwlpd ARGS`` in this process; with ``ok`` its exit status must be 0."""
    words = list(args[1:] if args and args[0] == "uwlpd" else args)
    result = CliRunner().invoke(cli, words, env=env, prog_name="uwlpd")
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    if ok:
        assert result.exit_code == 0, (words, result.stdout, result.stderr)
    return result


def run_line(words: Sequence[str]) -> str:
    """One shell line of the docs: ``uwlpd ...`` with an optional ``> FILE`` at the end; its stdout."""
    words = list(words)
    target = None
    if len(words) > 2 and words[-2] == ">":
        words, target = words[:-2], words[-1]
    out = uwlpd(expanded(words)).stdout
    if target is not None:
        Path(target).write_text(out)
    return out


def subprocess_env(**extra: str) -> dict[str, str]:
    """The environment of a child process that imports this checkout of uwlpd."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    env.update(extra)
    return env


def python(args: Sequence[str], timeout_s: float = 600, env: Mapping[str, str] | None = None
           ) -> subprocess.CompletedProcess[str]:
    """``.venv/bin/python ARGS`` (or ``python``) as a child process of this interpreter's venv."""
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=timeout_s,
                          env=dict(env) if env is not None else subprocess_env(), check=False)


def doc_python(words: Sequence[str]) -> list[str]:
    """A docs line that runs Python (``nice -n -10 .venv/bin/python tools/x.py ...``) as arguments
    of :func:`python`: the venv's interpreter is this one, ``nice`` and ``PYTHONPATH=.`` are dropped
    (the child gets this checkout on its path either way)."""
    words = list(words)
    while words and (words[0] == "nice" or re.fullmatch(r"-n|-?\d+|PYTHONPATH=\S*", words[0])):
        words = words[1:]
    assert words and words[0] in (".venv/bin/python", "python"), words
    return words[1:]


# --- synopses -----------------------------------------------------------------------------

PLACEHOLDER = re.compile(r"^[A-Z][A-Za-z0-9_./<>-]*(\.\.\.)?$|^<.*>$")
"""A value that stands for something (``DATASET``, ``RECORDINGS...``, ``COLSxROWS``)."""

DEFAULT_LIKE = re.compile(r"^-?\d+(\.\d+)?(x\d+)?$")
"""A shown value that claims to be the default (``450``, ``1.0``, ``9x6``, ``400x300``)."""


@dataclass
class Word:
    """One word of a synopsis and whether it was inside ``[...]``."""

    text: str
    optional: bool


def synopsis_lines(block: str) -> list[str]:
    """The command lines of a synopsis block: indented lines continue the one above, comments dropped."""
    out: list[str] = []
    for raw in block.replace("\\\n", " ").splitlines():
        line = raw.split("  #")[0].rstrip()
        if not line.strip():
            continue
        if raw[:1].isspace() and out:
            out[-1] += " " + line.strip()
        else:
            out.append(line.strip())
    return out


def synopsis_words(line: str) -> list[Word]:
    """The words of a synopsis line, each marked optional when inside brackets."""
    words, depth = [], 0
    for token in line.split():
        opening = token.count("[")
        text = token.replace("[", "").replace("]", "")
        if text:
            words.append(Word(text, depth + opening > 0))
        depth += opening - token.count("]")
    return words


def command_of(words: Sequence[str]) -> tuple[click.Command, int]:
    """The click command a ``uwlpd ...`` line names, and how many words named it."""
    command: click.Command = cli
    i = 1
    while isinstance(command, click.Group) and i < len(words) and words[i] in command.commands:
        command = command.commands[words[i]]
        i += 1
    return command, i


def _option(command: click.Command, flag: str) -> click.Option:
    for param in command.params:
        if isinstance(param, click.Option) and (flag in param.opts or flag in param.secondary_opts):
            return param
    raise AssertionError(f"uwlpd {command.name} has no option {flag}")


def check_synopsis(line: str) -> list[str]:
    """Check a ``uwlpd`` synopsis line against the command; return its required words.

    Every option it names must exist; a shown list ``a|b|c`` must be the option's choices; a
    value shown in brackets that is no placeholder (``[--frames 450]``, ``[-o calib.json]``) must
    be its default.
    """
    words = synopsis_words(line)
    command, used = command_of([w.text for w in words])
    assert used > 1, f"no uwlpd command in {line!r}"
    required = [w.text for w in words[:used]]
    i = used
    while i < len(words):
        word = words[i]
        if not word.text.startswith("-") or word.text in ("-", "..."):
            if not word.optional:
                required.append(word.text)
            i += 1
            continue
        flag, _, inline = word.text.partition("=")
        option = _option(command, flag)
        value = inline or None
        if not inline and not (option.is_flag or option.count) and i + 1 < len(words):
            value = words[i + 1].text
            i += 1
        if value is not None:
            _check_value(command, option, value, word.optional)
        if not word.optional:
            required += [flag] + ([value] if value is not None else [])
        i += 1
    return required


def _check_value(command: click.Command, option: click.Option, value: str, optional: bool) -> None:
    name = f"uwlpd {command.name} {option.opts[-1]}"
    if "|" in value and isinstance(option.type, click.Choice):
        assert set(value.split("|")) == set(option.type.choices), (name, value, option.type.choices)
    elif optional and not PLACEHOLDER.match(value) and option.default is not None and not option.multiple \
            and not callable(option.default):
        assert _same(value, option.default), f"{name}: the synopsis shows {value}, the default is {option.default}"


def _same(shown: str, default: Any) -> bool:
    if isinstance(default, bool):
        return False
    if isinstance(default, int | float):
        return float(shown) == float(default)
    return shown == str(default)


def fill(words: Sequence[str], values: Mapping[str, str | Sequence[str]]) -> list[str]:
    """Words with each placeholder replaced by its value (a list spreads into several words)."""
    out: list[str] = []
    for word in words:
        if word in values:
            value = values[word]
            out += [value] if isinstance(value, str) else list(value)
        else:
            assert not PLACEHOLDER.match(word) or word.startswith("-"), f"no value for {word!r}"
            out.append(word)
    return out


# --- tools (argparse) ---------------------------------------------------------------------

class _Parsed(Exception):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        super().__init__()
        self.parser = parser


def tool_parser(path: str) -> argparse.ArgumentParser:
    """The argument parser a ``tools/*.py`` script builds in its ``main()`` (stopped there)."""
    def stop(self: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> Any:
        raise _Parsed(self)

    with mock.patch.object(argparse.ArgumentParser, "parse_args", stop), mock.patch.object(sys, "argv", [path]):
        try:
            runpy.run_path(str(ROOT / path), run_name="__main__")
        except _Parsed as parsed:
            return parsed.parser
    raise AssertionError(f"{path} did not parse arguments")


def check_tool_synopsis(words: Sequence[Word]) -> None:
    """A ``tools/x.py [--opt VALUE] ...`` synopsis: every option exists; shown numbers are defaults."""
    parser = tool_parser(words[0].text)
    actions = {flag: action for action in parser._actions for flag in action.option_strings}
    for i, word in enumerate(words[1:], start=1):
        if not word.text.startswith("--"):
            continue
        assert word.text in actions, f"{words[0].text} has no option {word.text}"
        value = words[i + 1].text if i + 1 < len(words) else ""
        if word.optional and DEFAULT_LIKE.match(value):
            default = actions[word.text].default
            assert _same(value, default), f"{words[0].text} {word.text}: shown {value}, default {default}"
