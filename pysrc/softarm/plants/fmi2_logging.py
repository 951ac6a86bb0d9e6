"""One process-wide FMI 2 logger for every FMU instance the package creates.

FMPy formats the variadic FMI 2 log message in a native proxy
(``fmpy.logging.addLoggerProxy``) that keeps the Python logger it wraps in a
single native global. A logger per instance would therefore receive the
messages of the newest instance only, and once it is garbage-collected the
global dangles and the next message crashes the process. So there is one
logger, alive as long as the module, and it routes each message to the sink
registered under the instance's ``componentEnvironment`` key.
"""

import ctypes
import itertools
from typing import Callable, Dict

from fmpy import calloc, free
from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

__all__ = ["callbacks_for", "release"]

Sink = Callable[[int, bytes], None]

_SINKS: Dict[int, Sink] = {}
_KEYS = itertools.count(1)


def _dispatch(environment, instance, status, category, message):
    sink = _SINKS.get(environment)
    if sink is not None:
        sink(status, message)


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


def callbacks_for(sink: Sink):
    """FMI 2 callback functions whose log messages go to ``sink(status, message)``.

    Returns
    -------
    (fmi2CallbackFunctions, int)
        The callbacks to pass to ``FMU2Slave.instantiate`` and the key to give
        :func:`release` once the instance is freed.
    """
    key = next(_KEYS)
    _SINKS[key] = sink
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _LOGGER
    callbacks.allocateMemory = _ALLOCATE
    callbacks.freeMemory = _FREE
    callbacks.componentEnvironment = key
    addLoggerProxy(ctypes.byref(callbacks))
    return callbacks, key


def release(key: int) -> None:
    """Stop routing messages to the sink registered under ``key``."""
    _SINKS.pop(key, None)
