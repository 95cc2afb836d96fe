"""`stewart-sim perturb`: the file it writes is the model's draw, bit for bit."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stewart_model import build_platform, default_params, load_params
from stewart_model.asbuilt import draw_as_built, load_tolerance_spec, worst_case_as_built
from stewart_sim.cli import main as cli

ROOT = Path(__file__).resolve().parents[2]
TOLERANCES = ROOT / 'src' / 'stewart_model' / 'config' / 'tolerances.yaml'


def _same_platform(a, b) -> None:  # noqa: ANN001
    pa, pb = build_platform(a), build_platform(b)
    np.testing.assert_array_equal(pa.base_joints_world, pb.base_joints_world)
    np.testing.assert_array_equal(pa.top_joints_platform, pb.top_joints_platform)
    np.testing.assert_array_equal(pa.encoder_offsets_m, pb.encoder_offsets_m)
    np.testing.assert_array_equal(pa.per_leg.lower_mass_kg, pb.per_leg.lower_mass_kg)
    np.testing.assert_array_equal(pa.per_leg.screw_friction_coefficient,
                                  pb.per_leg.screw_friction_coefficient)


def test_seeded_draw_is_the_model_draw(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / 'asbuilt.yaml'
    assert cli.main(['perturb', '--tolerances', str(TOLERANCES), '--seed', '7', '-o',
                     str(out)]) == 0
    expected = draw_as_built(default_params(), load_tolerance_spec(TOLERANCES), 7)
    _same_platform(load_params(out), expected)
    assert 'seed 7' in out.read_text().splitlines()[1]
    text = capsys.readouterr().out
    assert 'quasi-static surge_under_heave' in text and 'joint errors: max' in text


def test_worst_case_is_the_documented_pattern(tmp_path: Path,
                                              capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / 'wc.yaml'
    assert cli.main(['perturb', '--worst-case', '5.3', '-o', str(out)]) == 0
    _same_platform(load_params(out), worst_case_as_built(default_params(), 5.3))
    # docs/MODEL.md: 2.51 % coupled surge, quasi-statically
    assert '(2.506 % of the demand)' in capsys.readouterr().out


@pytest.mark.parametrize('args, message', [
    ([], 'give --tolerances'),
    (['--worst-case', '5.3', '--seed', '1'], 'takes no --tolerances or --seed'),
    (['--tolerances', str(TOLERANCES), '--seed', '-1'], '--seed: must be >= 0'),
    (['--worst-case', '5.3', '--nominal', '/nonexistent.yaml'], 'nonexistent'),
])
def test_bad_input_exits_1_naming_it(tmp_path: Path, capsys: pytest.CaptureFixture,
                                     args: list, message: str) -> None:
    assert cli.main(['perturb', *args, '-o', str(tmp_path / 'x.yaml')]) == 1
    assert message in capsys.readouterr().err
    assert not (tmp_path / 'x.yaml').exists()
