"""The rig's chain in simulated time for the end-to-end tests: :class:`CosimRig`.

It is :class:`softarm.plants.rig_chain.RigChain` (same actuation, tracker
frames, noise and velocity estimator as the rig; see that module), under the
name the tests use.
"""

import math

import numpy as np

from softarm.plants.rig_chain import RigChain as CosimRig

__all__ = ["CosimRig", "rms"]


def rms(values) -> float:
    values = np.asarray(values, dtype=float)
    return math.sqrt(float(np.mean(values ** 2)))
