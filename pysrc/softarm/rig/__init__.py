"""The host side of the rig: what the host needs to drive real hardware.

Configuration (:mod:`~softarm.rig.config`), the rig plant
(:mod:`~softarm.rig.plant`), moment-to-pressure actuation, the pressure link
and the tracker (with its backends), velocity estimation, orientation maths,
pacing, real-time scheduling and the vent-first safety policy. The wire
codecs are in :mod:`softarm.rig.protocols`; the device side (the emulator) is
:mod:`softarm.emulator`, and the HIL experiment is
:mod:`softarm.experiments.hil`.
"""
