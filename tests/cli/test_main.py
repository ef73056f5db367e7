"""The `kinrec` entry point: subcommands listed, usage errors exit 2, help texts rendered whole."""

from __future__ import annotations

import re

import pytest
import typer

from kinrec.cli.main import app, main

COMMANDS = ("train", "recognize", "evaluate", "capture", "segment", "db", "render")


def test_help_lists_every_subcommand(capsys, monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "200")
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in COMMANDS + ("describe",):
        assert re.search(rf"^\W*{name}\b", out, re.M), name


def test_a_command_without_its_arguments_is_a_usage_error(capsys) -> None:
    assert main(["render"]) == 2
    err = capsys.readouterr().err
    assert "kinrec" in err and "Traceback" not in err


def _commands(group, prefix=()):  # noqa: ANN001, ANN202
    for name, cmd in group.commands.items():
        if hasattr(cmd, "commands"):
            yield from _commands(cmd, prefix + (name,))
        else:
            yield prefix + (name,), cmd


_ALL = list(_commands(typer.main.get_command(app)))


@pytest.mark.parametrize("path,cmd", _ALL, ids=[" ".join(p) for p, _ in _ALL])
def test_option_help_keeps_bracketed_words(path, cmd, capsys, monkeypatch) -> None:
    """Rich reads `[word]` as markup and drops it: help that names TOML tables must escape them."""
    monkeypatch.setenv("COLUMNS", "250")
    assert main([*path, "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    for param in cmd.params:
        for token in re.findall(r"\\?\[[A-Za-z_]+\]", getattr(param, "help", None) or ""):
            assert token.lstrip("\\") in out, f"{' '.join(path)} {param.name}: {token} lost from --help"
