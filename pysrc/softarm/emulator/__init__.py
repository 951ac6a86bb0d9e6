"""The device side of the rig, emulated: what the host talks to when there is no hardware.

- :mod:`~softarm.emulator.pressure_device` — the reference pressure controller
  (the firmware's behaviour, in Python);
- :mod:`~softarm.emulator.ndi_device` and :mod:`~softarm.emulator.ndi_server`
  — the NDI Aurora subset the host uses;
- :mod:`~softarm.emulator.pty_port` — pseudo-terminals the host opens as ports;
- :mod:`~softarm.emulator.faults` — fault injection and the event log;
- :mod:`~softarm.emulator.rig` — the whole emulated rig, with the committed
  plant FMU as its physics (``python -m softarm.emulator``);
- :mod:`~softarm.emulator.process` — starts that as a child process.

The device side shares only the wire codecs (:mod:`softarm.rig.protocols`)
and the configuration with the host side; no host module imports it.
"""
