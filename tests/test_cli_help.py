"""`drake-slip --version` and the help of every subcommand: a description and every default."""

from __future__ import annotations

import argparse
import importlib.metadata

import pytest

from drake_slip import __version__
from drake_slip.cli import build_parser, main


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def test_version_names_drake_slip_and_drake(capsys):
    """--version prints drake-slip's and Drake's versions and exits 0."""
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"drake-slip {__version__} ") and f"drake {importlib.metadata.version('drake')}" in out


@pytest.mark.parametrize("command", sorted(_subcommands()))
def test_every_subcommand_has_a_description_and_shows_its_defaults(command, capsys):
    """Each subcommand's --help starts with a description, and every option that has a default says it."""
    parser = _subcommands()[command]
    assert parser.description and len(parser.description) > 40
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "".join(parser.description.split()) in "".join(text.split())  # help wraps lines at hyphens too
    for action in parser._actions:
        if not action.option_strings or action.help is None or action.default in (None, argparse.SUPPRESS):
            continue
        if action.default is False or action.help == argparse.SUPPRESS or action.dest == "help":
            continue
        assert "default" in parser._get_formatter()._get_help_string(action), (command, action.option_strings)
    if command == "figures":
        assert "--mu MU friction coefficient of the slip figures [-] (default 0.15)" in text
    if command == "sweep":  # the sweep's dimensions show the paper-example's values
        assert "patch friction coefficient [-]: V or V1,V2,... or LOW:HIGH:NUM (LOW:HIGH with --samples) " \
            "(default 0.1)" in text
