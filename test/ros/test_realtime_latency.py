"""The CPU wake-up latency request of a realtime process (stewart_ros.realtime)."""
from __future__ import annotations

import os
import struct

import pytest

from stewart_ros import realtime


def _current_limit_us() -> int:
    """Return the kernel's effective CPU latency limit (us), read from the PM QoS device."""
    fd = os.open(realtime.CPU_LATENCY_DEVICE, os.O_RDONLY)
    try:
        return struct.unpack('<i', os.read(fd, 4))[0]
    finally:
        os.close(fd)


def _writable() -> bool:
    return os.access(realtime.CPU_LATENCY_DEVICE, os.W_OK)


@pytest.mark.skipif(not _writable(), reason='/dev/cpu_dma_latency is not writable here '
                    '(needs root): the request cannot be made or observed')
def test_hold_sets_the_limit_to_zero_and_release_restores_it() -> None:
    before = _current_limit_us()
    assert realtime.hold_cpu_latency(0) == ''
    try:
        assert _current_limit_us() == 0
        assert realtime.hold_cpu_latency(0) == ''          # once per process: no second fd
    finally:
        realtime.release_cpu_latency()
    assert _current_limit_us() == before
    realtime.release_cpu_latency()                         # a second release does nothing


def test_without_the_device_the_reason_is_returned_and_nothing_held(monkeypatch,
                                                                     tmp_path) -> None:  # noqa: ANN001
    missing = tmp_path / 'no_such_device'
    monkeypatch.setattr(realtime, 'CPU_LATENCY_DEVICE', str(missing))
    why = realtime.hold_cpu_latency(0)
    assert str(missing) in why and 'No such file' in why
    assert realtime._latency_fd is None


@pytest.mark.skipif(not _writable(), reason='/dev/cpu_dma_latency is not writable here')
def test_a_realtime_process_holds_the_latency_until_made_normal() -> None:
    before = _current_limit_us()
    lines: list[tuple[str, str]] = []
    try:
        granted = realtime.make_process_realtime(10, lambda level, text: lines.append(
            (level, text)), 'probe')
        if not granted:
            pytest.skip(f'SCHED_FIFO not granted here: {lines}')
        assert _current_limit_us() == 0
        assert 'CPU wake-up latency held at 0 us' in lines[-1][1]
    finally:
        realtime.make_process_normal()
    assert _current_limit_us() == before
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
