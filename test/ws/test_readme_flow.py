"""The README's calibration flow writes into ``runs/`` (git-ignored), not the repository root.

Following it once left ``asbuilt.yaml``, ``calibrated.yaml`` and ``calibrated.report.json`` in
the root (issue #23, measured item 8). The flow's commands are read from the README itself;
the slow test runs them as written, in an empty directory.
"""
from __future__ import annotations

import shlex
import subprocess
from pathlib import Path

import pytest

from stewart_sim.engines.procs import resolve_executable, ros_environment

ROOT = Path(__file__).resolve().parents[2]
OUTPUT_OPTIONS = ('-o', '--output', '--out', '--report')


def calibration_flow() -> list[list[str]]:
    """Return the ``stewart-sim`` commands of the README's bash block with ``perturb``."""
    text = (ROOT / 'README.md').read_text(encoding='utf-8')
    blocks = text.split('```bash\n')[1:]
    block = next(b.split('```', 1)[0] for b in blocks if 'stewart-sim perturb' in b)
    commands = []
    for line in block.replace('\\\n', ' ').splitlines():
        words = shlex.split(line, comments=True)
        if words and words[0] == 'stewart-sim':
            commands.append(words[1:])
    return commands


def _outputs(command: list[str]) -> list[str]:
    return [command[i + 1] for i, w in enumerate(command[:-1]) if w in OUTPUT_OPTIONS]


def test_the_flow_is_found_and_names_its_outputs() -> None:
    flow = calibration_flow()
    assert [c[0] for c in flow] == ['perturb', 'run', 'calibrate', 'run', 'study']
    for command in flow[:4]:
        assert _outputs(command), command          # every step says where it writes


def test_every_output_of_the_flow_is_under_runs() -> None:
    for command in calibration_flow():
        for out in _outputs(command):
            assert Path(out).parts[0] == 'runs', f'{shlex.join(command)} writes {out}'


def test_perturb_creates_the_folder_it_writes_into(tmp_path: Path) -> None:
    from stewart_sim.cli.main import main

    assert main(['perturb', '--worst-case', '5.3', '-o',
                 str(tmp_path / 'runs' / 'asbuilt.yaml')]) == 0
    assert (tmp_path / 'runs' / 'asbuilt.yaml').is_file()


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_the_flow_as_written_leaves_only_runs(tmp_path: Path) -> None:
    """Run perturb, the calibration run, calibrate and the calibrated run from the README."""
    exe = resolve_executable('stewart_sim', 'stewart-sim')
    for command in calibration_flow()[:4]:
        extra = ['--no-analysis'] if command[0] == 'run' else []
        out = subprocess.run([str(exe), *command, *extra], cwd=tmp_path, env=ros_environment(),
                             capture_output=True, text=True, timeout=1500)
        assert out.returncode == 0, shlex.join(command) + out.stdout[-2000:] + out.stderr[-2000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ['runs']
    runs = tmp_path / 'runs'
    assert (runs / 'asbuilt.yaml').is_file() and (runs / 'calibrated.yaml').is_file()
    assert (runs / 'calibrated.report.json').is_file()
