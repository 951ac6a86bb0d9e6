"""The two wire codecs, pure functions of bytes: shared by the host, the emulator and the firmware doc.

- :mod:`~softarm.rig.protocols.pressure` — the pressure controller's framed
  protocol (``docs/pressure-protocol.md``);
- :mod:`~softarm.rig.protocols.ndi` — the NDI Combined API subset the Aurora
  speaks (``docs/tracker.md``).
"""
