"""What can be said about the two configured ports before any is opened.

A port that does not exist, a regular file, a directory, an unknown URL
scheme or the same port named for both devices is a mistake in the command
line or the configuration (exit code 2, nothing opened), not a rig fault: a
rig fault ("port vanished", exit 3) is a port that worked and went away.
Only the file system is looked at (``os.stat``, ``os.access``) and pyserial's
URL handlers are imported; no port is opened.
"""

from __future__ import annotations

import importlib
import os
import stat
from typing import List, Optional

from softarm.errors import Problem

__all__ = ["port_problems", "same_port"]


def _scheme(url: str) -> Optional[str]:
    return url.split("://", 1)[0] if "://" in url else None


def _url_problem(location: str, url: str) -> Optional[str]:
    scheme = _scheme(url)
    if scheme is not None:
        try:
            importlib.import_module(f"serial.urlhandler.protocol_{scheme}")
        except ImportError:
            return (f"{url!r}: pyserial has no {scheme}:// handler; use a device path "
                    "(/dev/ttyACM0, COM3) or socket://host:port")
        if scheme == "loop":
            return f"{url!r} is a loopback (it echoes the host's own frames), not a device"
        return None
    if os.name != "posix":
        return None  # COM3 and the like: only opening them tells
    try:
        info = os.stat(url)
    except FileNotFoundError:
        return (f"no such port {url!r}: check the device name (ls /dev/ttyACM* /dev/ttyUSB*) "
                "and that it is plugged in")
    except OSError as exc:
        return f"cannot look at {url!r}: {exc.strerror}"
    if stat.S_ISDIR(info.st_mode):
        return f"{url!r} is a directory, not a serial port"
    if not stat.S_ISCHR(info.st_mode):
        return f"{url!r} is a regular file or other non-device, not a serial port"
    if not os.access(url, os.R_OK | os.W_OK):
        return (f"no permission to read and write {url!r}: add the user to the port's group "
                "(usually dialout) and log in again")
    return None


def same_port(a: str, b: str) -> bool:
    """True when the two port names point at the same device (symlinks resolved)."""
    if _scheme(a) or _scheme(b):
        return a.strip() == b.strip()
    return os.path.realpath(a) == os.path.realpath(b)


def port_problems(pressure_port: str, tracker_port: str) -> List[Problem]:
    """Every problem with the two configured ports, each with its configuration key."""
    found = []
    for key, url in (("ports.pressure_port", pressure_port), ("ports.tracker_port", tracker_port)):
        problem = _url_problem(key, url)
        if problem:
            found.append(Problem(key, problem))
    if same_port(pressure_port, tracker_port):
        found.append(Problem("ports.tracker_port", f"{tracker_port!r} is also the pressure port: "
                                                   "the two devices need their own ports"))
    return found
