"""Is a run's process still alive? Shared by the runner, the sweep and the report.

Kept free of heavy imports: the report uses it and must not load torch or robosuite.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any


def pid_alive(pid: Any) -> bool:
    """Whether a process with this id runs on this machine (a zombie does not)."""
    if isinstance(pid, bool) or not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):
        return False
    except PermissionError:
        return True
    try:  # a killed child that its parent has not reaped yet is a zombie
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except (OSError, IndexError):
        return True
