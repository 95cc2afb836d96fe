"""Exit codes: one table, in the README and in docs/RELIABILITY.md, and the code keeps it.

``stewart-sim run nosuch`` and a bad ``--set`` exited 1 while the README said 2 for a bad
command line (issue #23, measured item 8). The malformed ``--set`` cases are
test/faults/test_bad_configuration.py; the node codes test/faults and test/ros.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BEGIN, END = '<!-- exit-codes:begin -->', '<!-- exit-codes:end -->'


def _table(path: Path) -> str:
    text = path.read_text(encoding='utf-8')
    assert text.count(BEGIN) == 1 and text.count(END) == 1, path
    return text.split(BEGIN, 1)[1].split(END, 1)[0]


def _rows(table: str) -> dict[int, list[str]]:
    rows = {}
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        if cells and re.fullmatch(r'\d', cells[0]):
            rows[int(cells[0])] = cells[1:]
    return rows


def test_readme_and_reliability_hold_the_same_table() -> None:
    assert _table(ROOT / 'README.md') == _table(ROOT / 'docs' / 'RELIABILITY.md')


def test_the_table_gives_the_codes_the_code_uses() -> None:
    from stewart_ros.node import EXIT_BAD_CONFIGURATION, EXIT_OK
    from stewart_sim.cli.main import EXIT_BAD_COMMAND_LINE, EXIT_RUN_FAILED
    from stewart_sim.analysis.verdict import EXIT_VERDICT_FAILED

    rows = _rows(_table(ROOT / 'README.md'))
    assert sorted(rows) == [0, 1, 2, 3]
    run = {code: cells[0] for code, cells in rows.items()}
    node = {code: cells[1] for code, cells in rows.items()}
    assert 'passed its verdict' in run[EXIT_OK]
    assert 'could not complete' in run[EXIT_RUN_FAILED]
    assert 'bad command line' in run[EXIT_BAD_COMMAND_LINE]
    assert 'failed its verdict' in run[EXIT_VERDICT_FAILED]
    assert 'bad parameter' in node[EXIT_BAD_CONFIGURATION] and 'SIGTERM' in node[EXIT_OK]


@pytest.mark.parametrize('argv, expected', [
    (['run', 'nosuch'], "unknown scenario 'nosuch'"),
    (['run', 'heave_300mm', '--set', 'plant.rate_hz=fast'], 'rate_hz'),
    (['sweep', 'heave_300mm', '--models', 'magic'], "unknown model 'magic'"),
    (['sweep', 'heave_300mm', '--compensations', 'maybe'], "got 'maybe'"),
])
def test_a_bad_command_line_exits_2_before_anything_starts(argv: list[str], expected: str,
                                                           tmp_path: Path, capsys) -> None:
    from stewart_sim.cli.main import EXIT_BAD_COMMAND_LINE, main

    code = main([*argv, '--out', str(tmp_path / 'run')])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_COMMAND_LINE == 2, err
    assert expected in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'run').exists()


def test_an_existing_bag_at_out_is_a_bad_command_line(tmp_path: Path, capsys) -> None:
    from stewart_sim.cli.main import main

    (tmp_path / 'run' / 'bag').mkdir(parents=True)
    assert main(['run', 'heave_300mm', '--engine', 'inprocess', '--no-analysis', '--out',
                 str(tmp_path / 'run')]) == 2
    assert 'exists already' in capsys.readouterr().err
