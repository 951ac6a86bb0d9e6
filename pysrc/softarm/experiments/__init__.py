"""The applications: experiments built from a plant, a controller, a reference and the one loop.

- :mod:`~softarm.experiments.scenario` — what one co-simulated run is;
- :mod:`~softarm.experiments.runner` — the one runner every experiment uses;
- :mod:`~softarm.experiments.cosim` — ``softarm-cosimulate`` (one scenario);
- :mod:`~softarm.experiments.compare` — ``softarm-compare`` (the main job);
- :mod:`~softarm.experiments.paper` — ``softarm-paper`` (the paper's simulations);
- :mod:`~softarm.experiments.hil` — ``softarm-hil`` (the rig, or its emulator).
"""
