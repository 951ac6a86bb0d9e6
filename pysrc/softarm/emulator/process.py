"""The rig emulator as a child process (what ``hil_experiment.py --emulator`` starts).

A separate process keeps the emulator's 1 kHz physics loop off the HIL loop's
interpreter (no shared GIL), as the real rig is off the host. The child is
``python -m softarm.emulator.rig --json ...``; its first stdout line names the
ports.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
from pathlib import Path
from typing import List, Optional, Sequence

from softarm.emulator.rig import EmulatorPorts, build_parser

__all__ = ["emulator_arg_problems", "EmulatorError", "EmulatorProcess"]


def _same_package_env() -> dict:
    """Environment in which the child imports this very ``softarm`` (not another install)."""
    import softarm

    package_parent = str(Path(softarm.__file__).resolve().parents[1])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_parent, env.get("PYTHONPATH", "")) if p)
    return env


class EmulatorError(RuntimeError):
    """The emulator process did not start or announce its ports.

    ``usage`` is True when it refused its arguments or configuration (its exit
    code 2): a usage error of the caller, not a rig fault.
    """

    def __init__(self, message: str, usage: bool = False):
        super().__init__(message)
        self.usage = usage


def emulator_arg_problems(args: Sequence[str], config) -> List[str]:
    """What the emulator would refuse in ``args`` with the rig configuration ``config``.

    Lets the caller exit 2 at once instead of starting a child that refuses
    to start. An argument argparse does not know still exits 2 (argparse's
    own message).
    """
    from softarm.emulator.rig import EmulatorOptions, options_from_args

    parsed = build_parser().parse_args(list(args))
    options = options_from_args(parsed, config)
    return [f"--emulator-arg: {problem}" for problem in EmulatorOptions.problems(options)]


class EmulatorProcess:
    """Start, query and stop ``softarm.emulator.rig`` in a child process.

    Parameters
    ----------
    args
        Extra emulator arguments (``--noise-rad``, fault flags, ``--config``,
        ``--events``); ``--json`` is added.
    startup_timeout
        Longest wait for the ports line [s].
    """

    def __init__(self, args: Sequence[str] = (), startup_timeout: float = 20.0):
        self.args: List[str] = list(args)
        self.parsed = build_parser().parse_args(self.args)  # bad arguments fail here, before start
        self.startup_timeout = float(startup_timeout)
        self.process: Optional[subprocess.Popen] = None
        self.ports: Optional[EmulatorPorts] = None

    def noise_rad(self, config) -> float:
        """The tracker noise the emulator will use [rad]."""
        return config.emulator.noise_rad if self.parsed.noise_rad is None else self.parsed.noise_rad

    def start(self) -> EmulatorPorts:
        """Start the child and return its ports (raises :class:`EmulatorError`)."""
        command = [sys.executable, "-m", "softarm.emulator.rig", "--json", "--exit-with-parent", *self.args]
        # Its own session: a Ctrl-C in the terminal reaches the HIL process only, which
        # vents first and then stops the emulator (not the other way round).
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True, start_new_session=True, env=_same_package_env())
        ready, _, _ = select.select([self.process.stdout], [], [], self.startup_timeout)
        line = self.process.stdout.readline() if ready else ""
        try:
            self.ports = EmulatorPorts(**json.loads(line))
        except (ValueError, TypeError):
            exited = self.process.poll()
            if exited is None and ready and not line:
                # End of its output: it is exiting; its code says whether it refused its arguments.
                try:
                    exited = self.process.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    exited = None
            error = self._stop_and_collect()
            if exited is not None:
                raise EmulatorError(f"the rig emulator exited with code {exited} before announcing its "
                                    f"ports: {error}", usage=exited == 2) from None
            raise EmulatorError(f"the rig emulator did not announce its ports within "
                                f"{self.startup_timeout:g} s (got {line!r}); its stderr: {error}") from None
        return self.ports

    def stop(self, timeout: float = 5.0) -> int:
        """SIGTERM the child (it vents and closes), wait; kill if it hangs. Returns its exit code."""
        self._stop_and_collect(timeout)
        return self.process.returncode if self.process is not None else 0

    def _stop_and_collect(self, timeout: float = 5.0) -> str:
        process = self.process
        if process is None:
            return ""
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
        try:
            _, err = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            _, err = process.communicate()
        return (err or "").strip()

    def __enter__(self) -> EmulatorPorts:
        return self.start()

    def __exit__(self, *exc_info) -> None:
        self.stop()
