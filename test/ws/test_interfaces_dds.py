"""Every project message and service crosses DDS intact between two separate processes."""
from __future__ import annotations

import subprocess
import time

import pytest

from stewart_interfaces import msg as smsg
from stewart_sim.interfaces_demo import MESSAGE_TYPES, SERVICE_TYPES, fill_sample
from stewart_sim.engines.procs import start_node


def _leaf_values(message: object) -> list[object]:
    values: list[object] = []
    for name in message.get_fields_and_field_types():  # type: ignore[attr-defined]
        value = getattr(message, name)
        if hasattr(value, 'get_fields_and_field_types'):
            values += _leaf_values(value)
        else:
            values.append(value)
    return values


@pytest.mark.parametrize('msg_type', [*MESSAGE_TYPES, *(t.Request for t in SERVICE_TYPES)])
def test_sample_changes_every_field_from_its_default(msg_type: type) -> None:
    # Otherwise a message delivered with default content would compare equal to the sample.
    for default, filled in zip(_leaf_values(msg_type()), _leaf_values(fill_sample(msg_type(), 1))):
        assert list(filled) != list(default) if hasattr(default, '__len__') else filled != default


def test_all_project_types_are_exchanged() -> None:
    import stewart_interfaces.srv as ssrv

    declared_msgs = {n for n in dir(smsg) if not n.startswith('_') and n[0].isupper()}
    declared_srvs = {n for n in dir(ssrv) if not n.startswith('_') and n[0].isupper()
                     and not n.endswith(('_Request', '_Response', '_Event'))}
    assert declared_msgs == {t.__name__ for t in MESSAGE_TYPES}
    assert declared_srvs == {t.__name__ for t in SERVICE_TYPES}


@pytest.mark.graph
def test_two_processes_exchange_every_type(graph_env: dict[str, str], tmp_path) -> None:
    talker = start_node('stewart_sim', 'interfaces_demo', ['talker'], env=graph_env,
                        log_path=tmp_path / 'talker.log')
    listener = start_node('stewart_sim', 'interfaces_demo', ['listener', '--timeout', '30'],
                          env=graph_env, log_path=tmp_path / 'listener.log')
    try:
        deadline = time.monotonic() + 60
        while listener.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert listener.poll() == 0, listener.log_tail()
        assert f'{len(MESSAGE_TYPES)}/{len(MESSAGE_TYPES)} messages' in listener.log_tail()
    finally:
        listener.stop()
        talker.stop()
    assert talker.popen.returncode is not None


def test_message_fields_are_documented() -> None:
    """Every field and constant line of every .msg/.srv carries a comment (units, frames)."""
    from pathlib import Path

    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory('stewart_interfaces'))
    files = sorted([*share.glob('msg/*.msg'), *share.glob('srv/*.srv')])
    assert len(files) == len(MESSAGE_TYPES) + len(SERVICE_TYPES)
    for path in files:
        for line_no, line in enumerate(path.read_text().splitlines(), 1):
            stripped = line.strip()
            if stripped and not stripped.startswith('#') and stripped != '---':
                assert '#' in stripped, f'{path.name}:{line_no} has no comment: {stripped!r}'


def test_cli_demo_exits_zero(graph_env: dict[str, str]) -> None:
    out = subprocess.run(['stewart-sim', 'demo', '--timeout', '30'], env=graph_env,
                         capture_output=True, text=True, timeout=90)
    assert out.returncode == 0, out.stdout + out.stderr
