"""The Fast DDS discovery profile every process of the project starts with.

Fast DDS announces a new participant five times, 100 ms apart, and then every 3 s. The suite's
node processes come up together over one to two seconds on two cores, so a process that missed
another's first five announcements found it only at its next one, up to 3 s later: the start-up
of a run was bimodal, 2.3 s or 4.5-5.1 s from the processes' start to the first lockstep step
(docs/PERFORMANCE.md, *Start-up*). :data:`PROFILE_PATH` (``fastdds_discovery.xml`` beside this
module, installed with it) announces 30 times 100 ms apart and then every second. It also runs
each participant's timed-events thread under ``SCHED_BATCH``, so that the thread a reliable
publish wakes does not preempt the publishing node in the middle of its step (the profile's
comment and docs/PERFORMANCE.md say what that measured).

:func:`with_discovery_profile` points Fast DDS at it unless the environment already chose a
profile file; a user's own profile wins. It sets timing and scheduling: where announcements go
is still ``ROS_AUTOMATIC_DISCOVERY_RANGE``'s (LOCALHOST for everything the project starts). No
rclpy here: the CLI reads this before deciding whether ROS is needed.
"""
from __future__ import annotations

from pathlib import Path
from typing import MutableMapping

__all__ = ['PROFILE_PATH', 'PROFILE_VARIABLES', 'with_discovery_profile']

PROFILE_PATH = Path(__file__).resolve().with_name('fastdds_discovery.xml')

# Fast DDS 2.x reads the first, 3.x the second; either set by the user means "mine, not yours".
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def with_discovery_profile(env: MutableMapping[str, str]) -> MutableMapping[str, str]:
    """Set ``FASTRTPS_DEFAULT_PROFILES_FILE`` in ``env`` to :data:`PROFILE_PATH`, unless set.

    Nothing changes when either of :data:`PROFILE_VARIABLES` is already in ``env`` (even
    empty: an empty value is a choice of no profile). Returns ``env``.
    """
    if not any(name in env for name in PROFILE_VARIABLES):
        env[PROFILE_VARIABLES[0]] = str(PROFILE_PATH)
    return env
