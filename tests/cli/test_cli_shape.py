"""The command line's one shape: one parser (``cli.build_parser``), one module with one
``run(args) -> int`` per command, and one error path (``cli.common.error``)."""

from __future__ import annotations

import argparse
import importlib
import warnings

import pytest

from ik_viewer.cli import SUBCOMMANDS, build_parser, main
from ik_viewer.cli.common import EXIT_ERROR, UsageError, error, show_warning, warn
from ik_viewer.errors import IKViewerError


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_command_runs_its_own_module_run() -> None:
    subs = _subparsers(build_parser())
    assert tuple(subs) == SUBCOMMANDS
    for name, sub in subs.items():
        module = importlib.import_module(f"ik_viewer.cli.{name.replace('-', '_')}")
        assert sub.get_default("func") is module.run, name


def test_the_parser_and_every_subparser_raise_usage_errors() -> None:
    with pytest.raises(UsageError):
        build_parser().parse_args(["--no-such-option"])
    for name in SUBCOMMANDS:
        with pytest.raises(UsageError):
            build_parser().parse_args([name, "--no-such-option"])


def test_error_prints_one_line_and_gives_status_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert error(IKViewerError("f.amc:3: bad")) == EXIT_ERROR == 2
    warn("careful")
    with warnings.catch_warnings():
        warnings.showwarning = show_warning
        warnings.warn("two ROOTs", UserWarning, stacklevel=1)
    out, err = capsys.readouterr()
    assert out == "" and err == "error: f.amc:3: bad\nwarning: careful\nwarning: two ROOTs\n"


def test_main_takes_every_error_through_the_one_path(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: list[object] = []

    def spy(message: object) -> int:
        seen.append(message)
        return 7

    monkeypatch.setattr("ik_viewer.cli.error", spy)
    assert main(["fk", "--frame", "x"]) == 7  # argparse's mistake
    assert main(["fk", "no_such_file.asf"]) == 7  # a user error of the command
    assert len(seen) == 2 and str(seen[0]).endswith("(see ik-viewer fk --help)")
    assert isinstance(seen[1], IKViewerError)
