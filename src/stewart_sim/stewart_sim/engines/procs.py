"""Start the suite's node processes the way `ros2 run` does, with DDS kept on this machine.

`ros2 run PKG EXE` resolves ``get_package_prefix(PKG)/lib/PKG/EXE``
(ros2run.api.get_executable_path) and runs it with the remaining arguments. The ros2 CLI is
not installable from PyPI, so the orchestrator and the tests resolve executables here,
exactly that way.

Every process started here gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (unless the caller's
environment already chose a range) and an explicit ``ROS_DOMAIN_ID``, so no DDS packet leaves
loopback and parallel runs do not cross-talk; and the suite's Fast DDS discovery profile
(:mod:`stewart_ros.discovery`: processes started together find each other within their first
second, not at the 3 s announcement), unless the environment chose a profile file.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

from stewart_ros.discovery import with_discovery_profile

__all__ = [
    'ExecutableNotFoundError', 'ros_environment', 'resolve_executable', 'NodeProcess',
    'start_node', 'stop_all', 'allocate_domain_id',
]

DEFAULT_DISCOVERY_RANGE = 'LOCALHOST'


class ExecutableNotFoundError(RuntimeError):
    """Raised when `ros2 run PKG EXE` would fail to find the executable."""


def ros_environment(base: Mapping[str, str] | None = None,
                    domain_id: int | None = None) -> dict[str, str]:
    """Return a process environment whose DDS traffic stays on loopback.

    Parameters
    ----------
    base
        Environment to start from (default: ``os.environ``).
    domain_id
        ``ROS_DOMAIN_ID`` to set; ``None`` keeps the base's value, or 0 if it has none.

    Returns
    -------
    dict
        A copy of ``base`` with ``ROS_AUTOMATIC_DISCOVERY_RANGE`` defaulted to LOCALHOST,
        the Fast DDS profile defaulted to the suite's discovery profile, and ``ROS_DOMAIN_ID``
        set.
    """
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', DEFAULT_DISCOVERY_RANGE)
    with_discovery_profile(env)
    if domain_id is not None:
        if not 0 <= domain_id <= 232:
            raise ValueError(f'ROS_DOMAIN_ID must be in [0, 232], got {domain_id}')
        env['ROS_DOMAIN_ID'] = str(domain_id)
    else:
        env.setdefault('ROS_DOMAIN_ID', '0')
    env.setdefault('PYTHONUNBUFFERED', '1')  # node logs reach the orchestrator as they happen
    return env


def resolve_executable(package: str, executable: str) -> Path:
    """Resolve an executable as ``ros2 run`` does (ros2run.api.get_executable_path).

    Raises
    ------
    ExecutableNotFoundError
        If the package is not in the ament index or has no such executable.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise ExecutableNotFoundError(
            f"Package '{package}' not found in the ament index "
            f"(AMENT_PREFIX_PATH={os.environ.get('AMENT_PREFIX_PATH', '')!r}); "
            'source tools/env.sh') from None
    path = Path(prefix) / 'lib' / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        available = sorted(p.name for p in (Path(prefix) / 'lib' / package).glob('*')
                           if p.is_file() and os.access(p, os.X_OK))
        raise ExecutableNotFoundError(
            f"No executable '{executable}' in package '{package}' ({path}); "
            f'available: {", ".join(available) or "none"}')
    return path


@dataclass
class NodeProcess:
    """A node process started by :func:`start_node`; stop it with :meth:`stop`."""

    name: str
    popen: subprocess.Popen[bytes]
    log_path: Path | None = None
    started_s: float = field(default_factory=time.monotonic)

    def poll(self) -> int | None:
        """Return the exit code, or None while it runs."""
        return self.popen.poll()

    def stop(self, timeout_s: float = 5.0) -> int:
        """SIGINT (clean rclpy shutdown), then SIGTERM, then SIGKILL; return the exit code."""
        for sig, wait_s in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 2.0),
                            (signal.SIGKILL, 2.0)):
            if self.popen.poll() is not None:
                break
            self.popen.send_signal(sig)
            try:
                self.popen.wait(wait_s)
            except subprocess.TimeoutExpired:
                continue
        return self.popen.wait()

    def log_tail(self, lines: int = 20) -> str:
        """Return the last lines of the node's log file (empty if none)."""
        if self.log_path is None or not self.log_path.exists():
            return ''
        return '\n'.join(self.log_path.read_text(errors='replace').splitlines()[-lines:])


def stop_all(procs: Sequence[NodeProcess], timeout_s: float | Sequence[float] = 5.0
             ) -> list[int]:
    """Stop several processes as :meth:`NodeProcess.stop` does, all at once; return the codes.

    Each gets SIGINT in the order given before any is waited for, so their shutdowns (rclpy's,
    a few tenths of a second each) overlap instead of adding up. Each is then waited for up to
    ``timeout_s`` after the signals (one value, or one per process); those still running after
    every wait get :meth:`NodeProcess.stop`'s SIGTERM and SIGKILL.
    """
    timeouts = ([float(timeout_s)] * len(procs) if isinstance(timeout_s, (int, float))
                else [float(t) for t in timeout_s])
    for proc in procs:
        if proc.poll() is None:
            proc.popen.send_signal(signal.SIGINT)
    signalled = time.monotonic()
    for proc, wait_s in zip(procs, timeouts):
        try:
            proc.popen.wait(max(signalled + wait_s - time.monotonic(), 0.0))
        except subprocess.TimeoutExpired:
            pass
    return [proc.stop(timeout_s=0.0) for proc in procs]


def _die_with_parent() -> None:
    """Ask for SIGTERM when the parent dies (in the child, before exec; Linux prctl).

    So a killed orchestrator or test never leaves node processes running.
    """
    try:
        import ctypes

        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def start_node(package: str, executable: str, args: Sequence[str] = (), *,
               env: Mapping[str, str] | None = None, log_path: Path | None = None,
               name: str | None = None) -> NodeProcess:
    """Start ``ros2 run PACKAGE EXECUTABLE ARGS...`` as a child process.

    ``env`` should come from :func:`ros_environment`; it is passed through it again so that the
    loopback rule holds even for a hand-made environment. Output goes to ``log_path`` (or is
    inherited when None).
    """
    path = resolve_executable(package, executable)
    child_env = ros_environment(env)
    out = open(log_path, 'wb') if log_path is not None else None  # noqa: SIM115 (owned by child)
    try:
        popen = subprocess.Popen([str(path), *args], env=child_env, stdout=out,
                                 stderr=subprocess.STDOUT if out else None,
                                 stdin=subprocess.DEVNULL, preexec_fn=_die_with_parent)
    finally:
        if out is not None:
            out.close()
    return NodeProcess(name or executable, popen, log_path)


def allocate_domain_id() -> tuple[int, object]:
    """Take a ROS domain ID no other run on this machine holds (domain_coordinator).

    Returns the ID and a context object to keep alive while the ID is in use (close it, or let
    it be collected, to release the ID).
    """
    import domain_coordinator

    ctx = domain_coordinator.domain_id()
    domain = int(ctx.__enter__())
    return domain, ctx
