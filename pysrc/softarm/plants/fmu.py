"""The plant FMU (FMI 2.0 or 3.0 co-simulation) behind the Plant protocol.

:class:`FmuPlant` extracts the FMU once, checks parameter overrides against
its modelDescription, and at each :meth:`~FmuPlant.start` instantiates it with
FMPy's ``FMU2Slave`` / ``FMU3Slave``. The per-step path (:meth:`apply`,
:meth:`advance`) calls the FMI functions with ctypes arrays built once, so a
communication step costs about one FMI round trip and no list conversions.

Inputs of the committed plant FMU: ``u`` (bending moment), ``tau_ext``,
``F_tip_x``, ``F_tip_y`` (tip force, docs/model.md section 1); outputs ``q``, ``qd``,
``z``.
"""

import ctypes
import math
import os
import shutil
import struct
import weakref
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Tuple, Union

from softarm.plants import fmi2_logging
from softarm.errors import ProblemsError
from softarm.plants.base import PlantError, PlantSample

__all__ = ["FmuError", "FmuPlant", "FmuStartError", "INPUTS", "MAX_MESSAGES", "OUTPUTS", "parse_bool",
           "PlantConfigError", "TIP_LOAD_DIRECTIONS"]

INPUTS = ("u", "tau_ext", "F_tip_x", "F_tip_y")
OUTPUTS = ("q", "qd", "z")
_REAL_TYPES = ("Real", "Float64", "Float32")
_INTEGER_TYPES = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
_TRUE = ("true", "1", "yes", "on")
_FALSE = ("false", "0", "no", "off")
_new_sample = tuple.__new__
_THREE_DOUBLES = struct.Struct("=3d").unpack_from
MAX_MESSAGES = 100

TIP_LOAD_DIRECTIONS = ("lateral", "axial")
"""How a tip weight pulls: over a pulley in the bending plane, or hanging from the tip."""


def _raw(function):
    """The same C function as a prototype without argtypes (see ``_bind_fast_path``)."""
    if isinstance(function, ctypes._CFuncPtr):
        return ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.cast(function, ctypes.c_void_p).value)
    return function


class FmuError(ProblemsError):
    """The FMU file cannot be used (missing, not a zip, bad modelDescription)."""


class FmuStartError(PlantError):
    """The FMU could not be loaded or initialised (nothing was simulated)."""


class PlantConfigError(ProblemsError):
    """Bad plant configuration; ``problems`` lists every problem found."""


def parse_bool(text: Union[str, bool, int]) -> bool:
    """``true/false/1/0/yes/no/on/off`` (any case) or a bool/int 0/1 as bool."""
    if isinstance(text, bool):
        return text
    if isinstance(text, int) and text in (0, 1):
        return bool(text)
    word = str(text).strip().lower()
    if word in _TRUE:
        return True
    if word in _FALSE:
        return False
    raise ValueError(f"{text!r} is not a Boolean (use true or false)")


class FmuPlant:
    """One plant FMU driven in fixed communication steps.

    Parameters
    ----------
    fmu_path : path-like
        FMI 2.0 or 3.0 FMU with co-simulation; the version is read from its
        modelDescription (``fmiVersion``).
    step_size : float
        Communication step [s], 1 ms by default.
    parameters : mapping, optional
        Parameter overrides ``{name: value}``; names are checked against the
        FMU's parameters (an unknown name lists the valid ones), values are
        converted to the variable's type (strings are accepted, as from a
        command line).
    tau_ext : float
        Constant external moment [N m].
    tip_load_g : float
        A weight of this many grams on the tip, ``tip_load_g/1000 * g`` with
        the plant's ``g``, pulling as ``tip_load_direction`` says.
    tip_load_direction : {"lateral", "axial"}
        ``"lateral"`` (default): a horizontal line over a pulley, in the
        bending plane (``F_tip_x``); ``"axial"``: the weight hangs from the
        tip, along the undeformed axis (``F_tip_y``). docs/model.md section 1: the
        paper does not say which.
    tip_force : (float, float), optional
        Constant tip force ``(F_tip_x, F_tip_y)`` [N]; added to the tip load.
    instance_name : str
        FMU instance name.
    reuse_instance : bool
        Keep the FMU instance across runs: :meth:`stop` terminates it and the
        next :meth:`start` resets it (``fmi2Reset`` / ``fmi3Reset``: back to
        the state right after instantiation) instead of freeing and
        instantiating again. The results are bitwise those of a fresh
        instance (tests/simulation/test_plant_reuse.py); :meth:`close` frees
        it. After an FMU error the instance is always freed.

    Raises
    ------
    FmuError
        The file is missing or not a readable FMU with co-simulation.
    PlantConfigError
        Unknown parameter names, badly typed values, bad step size or loads.
    """

    extra_columns: Tuple[str, ...] = ()

    def __init__(self, fmu_path: Union[str, os.PathLike], step_size: float = 1e-3,
                 parameters: Optional[Mapping[str, object]] = None, tau_ext: float = 0.0,
                 tip_load_g: float = 0.0, tip_force: Optional[Tuple[float, float]] = None,
                 instance_name: str = "plant", tip_load_direction: str = "lateral",
                 reuse_instance: bool = False):
        import fmpy

        self.fmu_path = Path(fmu_path)
        if not self.fmu_path.is_file():
            raise FmuError(f"FMU not found: {self.fmu_path}")
        try:
            self.model_description = fmpy.read_model_description(str(self.fmu_path), validate=False)
        except Exception as exc:
            raise FmuError(f"cannot read FMU {self.fmu_path}: {exc}") from None
        md = self.model_description
        if md.coSimulation is None:
            raise FmuError(f"FMU {self.fmu_path} has no co-simulation interface")
        self.fmi_version = int(str(md.fmiVersion).split(".")[0])
        if self.fmi_version not in (2, 3):
            raise FmuError(f"FMU {self.fmu_path} is FMI {md.fmiVersion}; FMI 2.0 or 3.0 is needed")
        if fmpy.platform_tuple not in fmpy.supported_platforms(str(self.fmu_path)) \
                and fmpy.platform not in fmpy.supported_platforms(str(self.fmu_path)):
            raise FmuError(f"FMU {self.fmu_path} has no binary for this platform "
                           f"({fmpy.platform}); it has {fmpy.supported_platforms(str(self.fmu_path))}")
        self._variables = {v.name: v for v in md.modelVariables}

        problems = []
        missing = [n for n in INPUTS + OUTPUTS if n not in self._variables]
        if missing:
            problems.append(f"FMU lacks the plant variables {missing}")
        if not (isinstance(step_size, (int, float)) and math.isfinite(step_size) and step_size > 0):
            problems.append(f"step_size must be a positive number of seconds, not {step_size!r}")
        self.step_size = float(step_size) if not problems else 1e-3
        self.configure(parameters, tau_ext=tau_ext, tip_load_g=tip_load_g, tip_force=tip_force,
                       tip_load_direction=tip_load_direction, _problems=problems)
        self.instance_name = instance_name
        self._vr_in = [self._variables[n].valueReference for n in INPUTS]
        self._vr_out = [self._variables[n].valueReference for n in OUTPUTS]
        self.reuse_instance = bool(reuse_instance)

        self.unzip_dir = fmpy.extract(str(self.fmu_path))
        self._cleanup = weakref.finalize(self, shutil.rmtree, self.unzip_dir, True)
        self._fmu = None
        self._kept = None
        self._errored = False
        self.messages: List[str] = []
        """The FMU's latest log messages (at most ``MAX_MESSAGES``)."""

    def configure(self, parameters: Optional[Mapping[str, object]] = None, tau_ext: float = 0.0,
                  tip_load_g: float = 0.0, tip_force: Optional[Tuple[float, float]] = None,
                  tip_load_direction: str = "lateral", _problems: Optional[List[str]] = None) -> None:
        """Replace the parameter overrides and the constant loads for the next :meth:`start`.

        Same arguments and checks as the constructor; on a problem nothing
        changes and :class:`PlantConfigError` lists every one.
        """
        problems = [] if _problems is None else _problems
        if not (math.isfinite(tau_ext)):
            problems.append(f"tau_ext must be finite, not {tau_ext!r}")
        if not (math.isfinite(tip_load_g) and tip_load_g >= 0):
            problems.append(f"tip_load_g must be a non-negative number of grams, not {tip_load_g!r}")
        if tip_load_direction not in TIP_LOAD_DIRECTIONS:
            problems.append(f"tip_load_direction must be one of {', '.join(TIP_LOAD_DIRECTIONS)}, "
                            f"not {tip_load_direction!r}")
        overrides = self._convert_overrides(parameters or {}, problems)
        if problems:
            raise PlantConfigError(problems)
        self.overrides = overrides
        self.parameters = {**self.start_values(), **self.overrides}
        fx, fy = (0.0, 0.0) if tip_force is None else (float(tip_force[0]), float(tip_force[1]))
        g = float(self.parameters.get("g", 9.81))
        self.tip_load_g = float(tip_load_g)
        self.tip_load_direction = tip_load_direction
        weight = self.tip_load_g * 1e-3 * g
        lateral = tip_load_direction == "lateral"
        self.inputs = {"u": 0.0, "tau_ext": float(tau_ext),
                       "F_tip_x": fx + (weight if lateral else 0.0),
                       "F_tip_y": fy + (0.0 if lateral else weight)}

    # -- configuration -------------------------------------------------

    def parameter_names(self) -> List[str]:
        """Names of the FMU's parameters (what ``parameters`` may override), sorted."""
        return sorted(n for n, v in self._variables.items() if v.causality == "parameter")

    def start_values(self) -> Dict[str, object]:
        """The FMU's parameter start values, typed (float, int or bool)."""
        values = {}
        for name in self.parameter_names():
            v = self._variables[name]
            if v.start is not None:
                values[name] = self._typed(v, v.start)
        return values

    def _typed(self, variable, value):
        if variable.type in _REAL_TYPES:
            number = float(value)
            if not math.isfinite(number):
                raise ValueError(f"{value!r} is not a finite number")
            return number
        if variable.type in _INTEGER_TYPES:
            number = float(value)
            if not number.is_integer():
                raise ValueError(f"{value!r} is not an integer")
            return int(number)
        if variable.type == "Boolean":
            return parse_bool(value)
        raise ValueError(f"type {variable.type} is not supported")

    def _convert_overrides(self, overrides: Mapping[str, object], problems: List[str]) -> Dict[str, object]:
        converted, unknown = {}, False
        for name, value in overrides.items():
            variable = self._variables.get(name)
            if variable is None or variable.causality != "parameter":
                what = "unknown parameter" if variable is None else f"{variable.causality} variable, not a parameter"
                problems.append(f"{name!r}: {what}")
                unknown = True
                continue
            if variable.variability == "constant":
                problems.append(f"{name!r}: constant, cannot be overridden")
                continue
            try:
                converted[name] = self._typed(variable, value)
            except (TypeError, ValueError) as exc:
                problems.append(f"{name!r} ({variable.type}): {exc}")
        if unknown:
            problems.append(f"valid parameters: {', '.join(self.parameter_names())}")
        return converted

    # -- Plant protocol ----------------------------------------------

    def start(self, start_time: float = 0.0) -> PlantSample:
        """Instantiate and initialise the FMU; return the sample at ``start_time``."""
        from fmpy import fmi2, fmi3

        self.stop()
        self.messages.clear()
        self._errored = False
        md = self.model_description
        common = dict(guid=md.guid, unzipDirectory=self.unzip_dir,
                      modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=self.instance_name)
        self._t0 = self._t = float(start_time)
        kept, self._kept = self._kept, None
        try:
            if self.fmi_version == 2:
                if kept is not None:
                    fmu = self._fmu = kept
                    fmu.reset()
                else:
                    fmu = fmi2.FMU2Slave(**common)
                    self._fmu = fmu
                    fmu.instantiate(callbacks=self._fmi2_callbacks())
                fmu.setupExperiment(startTime=self._t0)
                self._set_parameters(fmu)
                fmu.setReal(self._vr_in, [self.inputs[n] for n in INPUTS])
                fmu.enterInitializationMode()
                fmu.exitInitializationMode()
            else:
                if kept is not None:
                    fmu = self._fmu = kept
                    fmu.reset()
                else:
                    fmu = fmi3.FMU3Slave(**common)
                    self._fmu = fmu
                    fmu.instantiate(logMessage=self._log_fmi3)
                self._set_parameters(fmu)
                fmu.setFloat64(self._vr_in, [self.inputs[n] for n in INPUTS])
                fmu.enterInitializationMode(startTime=self._t0)
                fmu.exitInitializationMode()
        except Exception as exc:
            self._errored = True
            self.stop()
            raise FmuStartError(f"FMU {self.fmu_path.name} failed to load or initialise: {exc}"
                                + self._last_errors(), self._t0) from None
        self._bind_fast_path(fmu)
        return self._first

    def _set_parameters(self, fmu) -> None:
        for name, value in self.overrides.items():
            v = self._variables[name]
            vr = [v.valueReference]
            if v.type in _REAL_TYPES:
                (fmu.setReal if self.fmi_version == 2 else fmu.setFloat64)(vr, [value])
            elif v.type == "Boolean":
                fmu.setBoolean(vr, [value])
            elif self.fmi_version == 2:
                fmu.setInteger(vr, [value])
            else:
                getattr(fmu, "set" + v.type)(vr, [value])

    def _bind_fast_path(self, fmu) -> None:
        # FMPy's wrappers build ctypes arrays from lists on every call; here
        # the arrays are built once, the loaded C functions are called
        # directly, and apply/advance are closures over local names (no
        # attribute lookups per step). They replace the methods on the
        # instance until stop().
        #
        # The C functions are called through prototypes without argtypes,
        # with every argument a prebuilt ctypes object of the exact C type:
        # FMPy's argtypes convert each argument in Python on every call
        # (about 0.5 us of a 1 us GetReal; benchmarks/sweep_scaling.py).
        # The values passed are the same doubles, so results do not change.
        functions = getattr(fmu, "_functions", {})
        v2 = self.fmi_version == 2
        prefix, real = ("fmi2", "Real") if v2 else ("fmi3", "Float64")
        set_real = _raw(functions.get(f"{prefix}Set{real}") or getattr(fmu, f"{prefix}Set{real}"))
        get_real = _raw(functions.get(f"{prefix}Get{real}") or getattr(fmu, f"{prefix}Get{real}"))
        do_step = _raw(functions.get(f"{prefix}DoStep") or getattr(fmu, f"{prefix}DoStep"))
        comp = ctypes.c_void_p(fmu.component)
        vr_u = (ctypes.c_uint32 * 1)(self._vr_in[0])
        u_value = (ctypes.c_double * 1)(0.0)
        vr_y = (ctypes.c_uint32 * 3)(*self._vr_out)
        y = (ctypes.c_double * 3)()
        one, three = ctypes.c_size_t(1), ctypes.c_size_t(3)
        t0, h = self._t0, self.step_size
        t_arg, h_arg = ctypes.c_double(t0), ctypes.c_double(h)
        if v2:
            set_args = (comp, vr_u, one, u_value)
            get_args = (comp, vr_y, three, y)
            step_args = (comp, t_arg, h_arg, ctypes.c_int(1))
            terminate_flag = None
        else:
            flags = [ctypes.c_bool() for _ in range(3)]
            set_args = (comp, vr_u, one, u_value, one)
            get_args = (comp, vr_y, three, y, three)
            step_args = ((comp, t_arg, h_arg, ctypes.c_bool(True))
                         + tuple(ctypes.byref(f) for f in flags) + (ctypes.byref(ctypes.c_double()),))
            terminate_flag = flags[1]
        # The three doubles read in one struct call: iterating the ctypes
        # array builds them one by one (0.6 us a step against 0.15).
        read_y = _THREE_DOUBLES
        inf = math.inf
        fail = self._fail
        new_sample = _new_sample
        sample_type = PlantSample
        k = 0

        def fail_at(message: str):
            self._t = t0 + k * h
            fail(message)

        def apply(u: float) -> None:
            try:
                u_value[0] = u
                status = set_real(*set_args)
            except Exception as exc:
                fail_at(f"setting u = {u!r} failed: {exc}")
            if status > 1:
                fail_at(f"setting u = {u!r} failed (FMI status {status})")

        def advance() -> PlantSample:
            nonlocal k
            t_arg.value = t0 + k * h
            try:
                status = do_step(*step_args)
            except Exception as exc:
                fail_at(f"doStep failed: {exc}")
            if status > 1:
                fail_at(f"doStep from t = {t0 + k * h:.6g} s failed (FMI status {status})")
            if terminate_flag is not None and terminate_flag.value:
                fail_at("the FMU requested termination")
            k += 1
            # Time from the step count, so 20 000 steps of 1 ms end at exactly 20 s.
            t = t0 + k * h
            if get_real(*get_args) > 1:
                fail_at("reading the outputs failed (FMI status > 1)")
            q, qd, z = read_y(y)
            if not (-inf < q < inf and -inf < qd < inf) or z != z:
                fail_at(f"non-finite output q = {q}, qd = {qd}, z = {z}")
            return new_sample(sample_type, (t, q, qd, z))

        def apply_advance(u: float) -> PlantSample:
            # apply(u) then advance() in one call (the loop's common case).
            try:
                u_value[0] = u
                status = set_real(*set_args)
            except Exception as exc:
                fail_at(f"setting u = {u!r} failed: {exc}")
            if status > 1:
                fail_at(f"setting u = {u!r} failed (FMI status {status})")
            return advance()

        self.apply, self.advance, self.apply_advance = apply, advance, apply_advance
        status = get_real(*get_args)
        if status > 1:
            fail(f"reading the initial outputs failed (FMI status {status})")
        self._first = new_sample(sample_type, (t0, y[0], y[1], y[2]))

    def apply(self, u: float) -> None:
        """Set the bending moment [N m] held over the next step."""
        raise PlantError("FmuPlant.apply before start()", getattr(self, "_t", 0.0))

    def advance(self) -> PlantSample:
        """One ``doStep`` of ``step_size``; the sample at the new time.

        Raises :class:`PlantError` (naming the time) on an FMI error status,
        a termination request, or a non-finite output; the instance is then
        already freed.
        """
        raise PlantError("FmuPlant.advance before start()", getattr(self, "_t", 0.0))

    def _fail(self, message: str):
        t = self._t
        self._errored = True
        self.stop()
        raise PlantError(f"FMU {self.fmu_path.name}: {message}{self._last_errors()}", t)

    # -- FMU log messages -----------------------------------------------
    # Collected, not printed: stdout may carry a JSON summary, and the
    # errors belong in the PlantError's message.

    def _record(self, status: int, message: bytes) -> None:
        label = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")[status] if 0 <= status < 6 else str(status)
        self.messages.append(f"[{label}] {message.decode('utf-8', 'replace') if message else ''}")
        del self.messages[:-MAX_MESSAGES]

    def _fmi2_callbacks(self):
        # Kept on self: the callbacks must outlive the instance.
        self._callbacks, self._log_key = fmi2_logging.callbacks_for(self._record)
        return self._callbacks

    def _log_fmi3(self, environment, status, category, message) -> None:
        self._record(status, message)

    def _last_errors(self) -> str:
        errors = [m for m in self.messages if m.startswith(("[ERROR]", "[FATAL]"))]
        return f" ({'; '.join(errors[-3:])})" if errors else ""

    def extra_values(self) -> Tuple[float, ...]:
        """No extra columns for the FMU plant."""
        return ()

    def stop(self) -> None:
        """Terminate the FMU instance and free it (keep it with ``reuse_instance``). Safe to call twice."""
        self._release(keep=self.reuse_instance)

    def _release(self, keep: bool) -> None:
        fmu, self._fmu = self._fmu, None
        # Back to the class's apply/advance, which refuse to run unstarted.
        self.__dict__.pop("apply", None)
        self.__dict__.pop("advance", None)
        self.__dict__.pop("apply_advance", None)
        if fmu is None:
            fmu, self._kept = self._kept, None
            if fmu is None or keep:
                self._kept = fmu
                return
        elif not self._errored:  # after an error FMI allows only freeInstance
            try:
                fmu.terminate()
            except Exception:
                keep = False  # freeing is what matters
            else:
                if keep:
                    self._kept = fmu
                    return
        try:
            fmu.freeInstance()
        except Exception:
            pass
        fmi2_logging.release(getattr(self, "_log_key", None))

    def close(self) -> None:
        """Free the instance and delete the extracted FMU folder."""
        self._release(keep=False)
        self._cleanup()

    def __enter__(self) -> "FmuPlant":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def describe(self) -> dict:
        """JSON-ready description: FMU path, FMI version, overrides, inputs, step."""
        return {"fmu": str(self.fmu_path), "fmi_version": self.fmi_version,
                "step_size": self.step_size, "overrides": dict(self.overrides),
                "parameters": dict(self.parameters), "inputs": dict(self.inputs),
                "tip_load_g": self.tip_load_g, "tip_load_direction": self.tip_load_direction}
