"""No machine path in any committed file of bags/, docs/ and src/.

The committed reference bags' ``custom_data`` named the platform file by a developer's install
path (``/work/main/install/...``, issue #23, measured item 8); provenance now names installed
files ``package://PKG/...`` (stewart_sim.engines.scenario.portable_path). Files are read as
bytes, so the MCAP files' metadata records are checked too.
"""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: Home directories and the absolute prefix of this checkout (where a build lives).
PATTERNS = [rb'/home/[\w.-]+/', rb'/Users/[\w.-]+/', rb'/root/', rb'[A-Z]:\\\\Users\\\\',
            re.escape(str(ROOT).encode()), re.escape(str(ROOT.parent).encode()) + rb'/[\w.-]+/']


def _committed(*folders: str) -> list[Path]:
    out = subprocess.run(['git', 'ls-files', '-z', *folders], cwd=ROOT, capture_output=True,
                         check=True)
    return [ROOT / name for name in out.stdout.decode().split('\0') if name]


def _machine_paths(data: bytes) -> list[str]:
    return sorted({m.group(0).decode(errors='replace') for p in PATTERNS
                   for m in re.finditer(p, data)})


def test_the_patterns_find_a_machine_path() -> None:
    assert _machine_paths(f'{ROOT}/install/stewart_model/share/x.yaml'.encode())
    assert _machine_paths(b'params: /home/alice/ws/platform.yaml')
    assert not _machine_paths(b'params: package://stewart_model/config/platform.yaml')


@pytest.mark.parametrize('folder', ['bags', 'docs', 'src'])
def test_no_committed_file_holds_a_machine_path(folder: str) -> None:
    files = _committed(folder)
    assert files
    found = {str(f.relative_to(ROOT)): hits for f in files if f.is_file()
             and (hits := _machine_paths(f.read_bytes()))}
    assert not found, found


def test_a_run_names_the_installed_platform_file_portably() -> None:
    from stewart_sim.engines.scenario import build_run_spec, resolve_portable_path

    spec = build_run_spec('heave_300mm', engine='inprocess')
    for key in ('stewart/plant_params', 'stewart/controller_params'):
        assert spec.custom_data[key] == 'package://stewart_model/config/platform.yaml'
        assert resolve_portable_path(spec.custom_data[key]).is_file()


def test_portable_path_of_a_file_below_the_working_directory_and_elsewhere(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from stewart_sim.study.calibrate import truth_of_bag
    from stewart_sim.engines.scenario import portable_path, resolve_portable_path

    work, elsewhere = tmp_path / 'work', tmp_path / 'elsewhere'
    (work / 'runs').mkdir(parents=True)
    elsewhere.mkdir()
    (work / 'runs' / 'asbuilt.yaml').write_text('x: 1\n')
    (elsewhere / 'p.yaml').write_text('x: 2\n')
    monkeypatch.chdir(work)
    assert portable_path(work / 'runs' / 'asbuilt.yaml') == 'runs/asbuilt.yaml'
    assert resolve_portable_path('runs/asbuilt.yaml').read_text() == 'x: 1\n'
    assert portable_path(elsewhere / 'p.yaml') == str((elsewhere / 'p.yaml').resolve())
    # A committed reference bag names its plant file portably, and it is found here.
    truth = truth_of_bag(ROOT / 'bags' / 'heave_300mm')
    assert truth is not None and truth.name == 'platform.yaml'
