"""The process tree of a run and its programs' names, from Linux ``/proc`` (bench helpers)."""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ['descendants', 'program_name']


def descendants(root: int) -> list[int]:
    """``root`` and every process below it (``/proc/PID/task/TID/children``; gone ones skipped)."""
    found, todo = [], [root]
    while todo:
        pid = todo.pop()
        found.append(pid)
        try:
            for tid in os.listdir(f'/proc/{pid}/task'):
                with open(f'/proc/{pid}/task/{tid}/children', encoding='ascii') as f:
                    todo.extend(int(c) for c in f.read().split())
        except OSError:
            continue
    return found


def program_name(pid: int) -> str:
    """Return the program a process runs: its script's name for Python, '' once it is gone.

    A node process is ``python .../lib/stewart_sim/plant --ros-args ...``: its name is
    ``plant``. A process that is exiting has an empty command line, hence ''.
    """
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            argv = [a.decode(errors='replace') for a in f.read().split(b'\0') if a]
    except OSError:
        return ''
    if not argv:
        return ''
    name = Path(argv[0]).name
    return Path(argv[1]).name if name.startswith('python') and len(argv) > 1 else name
