"""The documented two-command path: ``scripts/rig_emulator.py --json``, then ``scripts/hil_experiment.py``.

Unlike ``--emulator`` (the HIL script starts the emulator itself), here the
emulator is started on its own, as a lab would start it in a second terminal,
and the HIL script is given its two ports.
"""

import contextlib
import json
import select
import signal
import subprocess
import sys
from pathlib import Path

from support import REPO_ROOT
from support.rig_hil_runs import HIL_SCRIPT, env

EMULATOR_SCRIPT = REPO_ROOT / "scripts" / "rig_emulator.py"


@contextlib.contextmanager
def standalone_emulator(events_path, *args, startup_timeout=30.0):
    """Run ``scripts/rig_emulator.py --json --events PATH ARGS``; yield its ports dict."""
    command = [sys.executable, str(EMULATOR_SCRIPT), "--json", "--events", str(events_path), *args]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env())
    try:
        ready, _, _ = select.select([proc.stdout], [], [], startup_timeout)
        line = proc.stdout.readline() if ready else ""
        try:
            ports = json.loads(line)
        except ValueError:
            proc.kill()
            raise AssertionError(f"the emulator announced no ports: {line!r}; {proc.stderr.read()}")
        yield ports
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


def hil_on_ports(ports, out_dir, *args):
    """The HIL command line of the documented standalone path (plus ``args``)."""
    return [sys.executable, str(HIL_SCRIPT), "--pressure-port", ports["pressure_port"],
            "--tracker-port", ports["tracker_port"], "--controller", "observer", "--reference", "sine",
            "--out", str(out_dir), "--json", *args]


def wait_for_rows(out_dir, rows=30, timeout=30.0):
    """True once the run streamed ``rows`` rows to ``live.csv``."""
    import time

    live = Path(out_dir) / "live.csv"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if live.exists() and live.read_text().count("\n") > rows:
            return True
        time.sleep(0.05)
    return False


def froze(run_dir, events_path) -> bool:
    """True when the host's pacer or the emulator saw this machine freeze a process
    (the criterion of ``support.rig_hil_runs.run_hil``)."""
    from softarm.emulator.faults import read_event_log
    from support.rig_hil_runs import HOST_STALL_MS

    try:
        meta = json.loads((Path(run_dir) / "metadata.json").read_text(encoding="utf-8"))
        log = read_event_log(events_path)
    except (OSError, ValueError):
        return False
    host_worst = (meta.get("pacing") or {}).get("period_error_max_ms") or 0.0
    return host_worst > HOST_STALL_MS or any(e.kind == "descheduled" for e in log)
