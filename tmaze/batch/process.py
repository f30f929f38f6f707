"""Is the process that wrote a status file still the one running under its pid?

A pid alone does not say: after the writer dies (SIGKILL, a reboot) the kernel hands its pid to
another process sooner or later. So the writer records, beside its pid, a start token: the boot
id and the process's start time in clock ticks since boot (/proc). A reader counts the writer
alive only when a process of that pid exists and has the same token. Where /proc is missing (not
Linux) the token is None and the pid's existence is all there is to go on.
"""

import os

MAX_PID = 2**31 - 1


def _boot_id() -> str | None:
    try:
        with open("/proc/sys/kernel/random/boot_id") as f:
            return f.read().strip() or None
    except OSError:
        return None


def start_token(pid: int) -> str | None:
    """`BOOT_ID:START_TICKS` of process `pid`, or None when it cannot be read (no /proc, no such
    process)."""
    try:
        with open(f"/proc/{int(pid)}/stat", "rb") as f:
            stat = f.read()
    except (OSError, ValueError, OverflowError):
        return None
    # pid (comm) state ppid ...: comm may hold spaces and parentheses, so split after the last ')'
    fields = stat[stat.rfind(b")") + 2 :].split()
    boot = _boot_id()
    if len(fields) < 20 or boot is None:
        return None
    return f"{boot}:{fields[19].decode('ascii', 'replace')}"  # field 22 of stat: starttime


def valid_pid(pid) -> bool:
    """A pid a process can have (an int, not a bool, in 1 .. 2**31-1)."""
    return type(pid) is int and 0 < pid <= MAX_PID


def is_running(pid, token: str | None = None) -> bool:
    """A process `pid` exists and, when `token` is given and this system can tell, it is the one
    that had `token` (not a later process that was given the same pid)."""
    if not valid_pid(pid):
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # it exists (another user's)
    except OSError:
        return False
    if token is None:
        return True
    now = start_token(pid)
    if now is None:
        return start_token(os.getpid()) is None  # this system cannot tell: the pid exists
    return now == token
