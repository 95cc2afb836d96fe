"""Every `stewart-sim` subcommand's `--help` works and shows its defaults and choices."""
from __future__ import annotations

import subprocess

import pytest

from stewart_sim.cli.main import build_parser, main
from stewart_sim.engines.procs import resolve_executable, ros_environment


def _subcommands() -> list[str]:
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == '_SubParsersAction')
    return sorted(action.choices)


def test_the_subcommands_include_the_documented_ones() -> None:
    assert {'run', 'sweep', 'analyse', 'demo'} <= set(_subcommands())


@pytest.mark.parametrize('command', _subcommands())
def test_help_of_every_subcommand(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main([command, '--help'])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert 'usage:' in text and '--help' in text
    if command in ('run', 'sweep'):
        assert '(default: ' in text and 'heave_300mm' in text and 'roll_13deg' in text
    if command == 'run':
        assert '{dds,inprocess}' in text and '{none,rigid,enhanced,enhanced_paper,exact}' in text


def test_top_level_help_through_the_installed_executable() -> None:
    exe = resolve_executable('stewart_sim', 'stewart-sim')
    out = subprocess.run([str(exe), '--help'], env=ros_environment(), capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0
    for command in _subcommands():
        assert command in out.stdout
