"""Stepping one instance of any FMI 2.0 co-simulation FMU with minimal per-step overhead.

:meth:`FmuPlant.step` implements one communication step of the FMI 2.0 co-simulation protocol:
set the inputs ``u`` (held constant by the FMU over the step), ``fmi2DoStep(t, h)``, read the outputs
``y(t + h)``. For the built-in WMR of eq. (29) the outputs are the state ``[px, py, v, phi]``.

The FMU is loaded and initialised through fmpy's ``FMU2Slave``; the three per-step calls go straight
to the library's ``fmi2SetReal`` / ``fmi2DoStep`` / ``fmi2GetReal`` through ctypes with preallocated
buffers, which halves the cost compared with the fmpy wrapper methods.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import math
import struct
import threading
from collections import deque
from collections.abc import Mapping, Sequence
from ctypes import c_double
from pathlib import Path
from types import TracebackType

from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.model_description import ModelVariable

from plant_fmu.check import INPUT, OUTPUT, PARAMETER, Role, variable_problem
from plant_fmu.errors import PlantError
from plant_fmu.unpack import unpack

__all__ = ["FmuPlant", "PlantError"]

_log = logging.getLogger(__name__)
_load_lock = threading.Lock()
_STATUS = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
# errors are raised as PlantError with the FMU's messages, so they are only logged at debug level
_LEVEL = (logging.DEBUG, logging.WARNING, logging.WARNING, logging.DEBUG, logging.DEBUG, logging.INFO)
_FMI2_WARNING = 1
_c_double_p = ctypes.POINTER(ctypes.c_double)
_c_uint_p = ctypes.POINTER(ctypes.c_uint)

try:  # fmpy's native proxy formats the printf-style arguments of the FMU's log messages
    from fmpy.logging import addLoggerProxy
except Exception:  # pragma: no cover - platform without the proxy library
    addLoggerProxy = None  # noqa: N816


def _status_name(status: int) -> str:
    return _STATUS[status] if 0 <= status < len(_STATUS) else f"status {status}"


class FmuPlant:
    """One instance of an FMI 2.0 co-simulation FMU, with named inputs and outputs.

    ``inputs``/``outputs`` are variable names fixing the order of the values passed to and returned by
    :meth:`step`; ``parameters`` are start values set before initialisation (Real, Integer or Boolean).
    """

    def __init__(
        self,
        fmu: str | Path,
        instance_name: str,
        inputs: Sequence[str],
        outputs: Sequence[str],
        parameters: Mapping[str, float],
        start_time: float = 0.0,
    ) -> None:
        self.fmu_path = Path(fmu)
        self.instance_name = instance_name
        self.input_names = tuple(inputs)
        self.output_names = tuple(outputs)
        self._messages: deque[str] = deque(maxlen=8)
        self._slave: FMU2Slave | None = None
        self._component: int | None = None
        unzipdir, md = unpack(self.fmu_path)
        self.fmu_path = self.fmu_path.resolve()
        if md.fmiVersion != "2.0" or md.coSimulation is None:
            raise PlantError(f"{self._where()}: not an FMI 2.0 co-simulation FMU (fmiVersion {md.fmiVersion})")
        by_name = {v.name: v for v in md.modelVariables}
        in_vars = [self._lookup(by_name, n, INPUT) for n in self.input_names]
        out_vars = [self._lookup(by_name, n, OUTPUT) for n in self.output_names]
        par_vars = {n: self._lookup(by_name, n, PARAMETER) for n in parameters}

        n_in, n_out = len(in_vars), len(out_vars)
        self._vr_in = (ctypes.c_uint * n_in)(*(v.valueReference for v in in_vars))
        self._vr_out = (ctypes.c_uint * n_out)(*(v.valueReference for v in out_vars))
        self._buf_in = (ctypes.c_double * n_in)()
        self._buf_out = (ctypes.c_double * n_out)()
        self._n_in = n_in
        self._n_out = n_out

        self._callbacks = self._make_callbacks()
        try:
            with _load_lock:  # fmpy chdir()s while loading a library: one load at a time
                slave = FMU2Slave(
                    guid=md.guid,
                    unzipDirectory=str(unzipdir),
                    modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=instance_name,
                )
        except Exception as exc:
            raise PlantError(f"{self._where()}: cannot load the FMU's shared library: {exc}") from exc
        self._slave = slave
        try:
            slave.instantiate(callbacks=self._callbacks)
        except Exception as exc:
            self._slave = None
            slave.freeLibrary()
            raise PlantError(f"{self._where()}: fmi2Instantiate failed{self._log_tail()}") from exc
        self._component = slave.component
        try:
            slave.setupExperiment(startTime=start_time)
            for name, value in parameters.items():
                var = par_vars[name]
                self._set_start(slave, var, value)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
        except PlantError:
            self.close()
            raise
        except Exception as exc:
            self.close()
            raise PlantError(f"{self._where()}: initialisation failed: {exc}{self._log_tail()}") from exc

        # Per-step calls go straight to the library. No argtypes: every argument is passed as a
        # preallocated ctypes object (or a fresh c_double), which is the cheapest ctypes call path.
        dll = slave.dll
        self._set_real = dll["fmi2SetReal"]
        self._get_real = dll["fmi2GetReal"]
        self._do_step = dll["fmi2DoStep"]
        self._c_component = ctypes.c_void_p(self._component)
        self._c_n_in = ctypes.c_size_t(n_in)
        self._c_n_out = ctypes.c_size_t(n_out)
        self._c_true = ctypes.c_int(1)
        self._pack_in = struct.Struct(f"@{n_in}d").pack_into
        self._unpack_out = struct.Struct(f"@{n_out}d").unpack_from

    # ------------------------------------------------------------------ setup helpers

    def _where(self) -> str:
        return f"FMU {self.fmu_path} instance {self.instance_name!r}"

    def _lookup(self, by_name: Mapping[str, ModelVariable], name: str, role: Role) -> ModelVariable:
        problem = variable_problem(by_name, name, role)
        if problem:
            raise PlantError(f"{self._where()}: {problem}")
        return by_name[name]

    def _set_start(self, slave: FMU2Slave, var: ModelVariable, value: float) -> None:
        vr = [var.valueReference]
        if var.type == "Real":
            if not math.isfinite(float(value)):
                raise PlantError(f"{self._where()}: parameter {var.name!r} = {value!r} is not finite")
            slave.setReal(vr, [float(value)])
        elif var.type == "Integer":
            slave.setInteger(vr, [int(value)])
        else:
            slave.setBoolean(vr, [bool(value)])

    def _make_callbacks(self) -> fmi2CallbackFunctions:
        messages = self._messages
        logger = logging.getLogger(f"{__name__}.{self.instance_name}")

        def log(_env: object, _name: bytes, status: int, category: bytes, message: bytes) -> None:
            text = message.decode("utf-8", "replace") if message else ""
            messages.append(f"[{_status_name(status)}] {text}")
            level = _LEVEL[status] if 0 <= status < len(_LEVEL) else logging.DEBUG
            logger.log(level, "%s: %s", category.decode("utf-8", "replace") if category else "", text)

        from fmpy import calloc, free

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        if addLoggerProxy is not None:
            addLoggerProxy(ctypes.byref(callbacks))
        return callbacks

    def _log_tail(self) -> str:
        """The FMU's log messages since the last error, formatted for an error message (then cleared)."""
        tail = (": " + " | ".join(self._messages)) if self._messages else ""
        self._messages.clear()
        return tail

    def _fail(self, what: str) -> PlantError:
        if self._component is None:
            return PlantError(f"{self._where()}: {what} on a closed plant")
        return PlantError(f"{self._where()}: {what} failed{self._log_tail()}")

    def _named(self, inputs: Sequence[float]) -> str:
        return ", ".join(f"{n}={v!r}" for n, v in zip(self.input_names, inputs, strict=False))

    def _bad_inputs(self, inputs: Sequence[float]) -> PlantError:
        return PlantError(f"{self._where()}: expected {self._n_in} numeric inputs {self.input_names}, got {inputs!r}")

    def _check_outputs(self, out: tuple[float, ...], t: float) -> None:
        for name, value in zip(self.output_names, out, strict=True):
            if not math.isfinite(value):
                raise PlantError(f"{self._where()}: output {name!r} is {value} at t = {t!r}")

    # ------------------------------------------------------------------ per step

    def step(self, t: float, h: float, inputs: Sequence[float]) -> tuple[float, ...]:
        """Set ``inputs`` (held over the step), ``fmi2DoStep(t, h)``, return the outputs at ``t + h``."""
        buf = self._buf_in
        try:
            self._pack_in(buf, 0, *inputs)
        except (struct.error, TypeError) as exc:
            raise self._bad_inputs(inputs) from exc
        comp = self._c_component
        if self._set_real(comp, self._vr_in, self._c_n_in, buf) > _FMI2_WARNING:
            raise self._fail(f"fmi2SetReal({self._named(inputs)})")
        if self._do_step(comp, c_double(t), c_double(h), self._c_true) > _FMI2_WARNING:
            raise self._fail(f"fmi2DoStep(t={t!r}, h={h!r})")
        if self._get_real(comp, self._vr_out, self._c_n_out, self._buf_out) > _FMI2_WARNING:
            raise self._fail("fmi2GetReal")
        out: tuple[float, ...] = self._unpack_out(self._buf_out)
        s = sum(out)
        if s - s != 0.0:  # NaN or +-inf somewhere (or an overflow of the sum: checked one by one)
            self._check_outputs(out, t + h)
        return out

    def outputs(self) -> tuple[float, ...]:
        """The current outputs (right after construction: their initial values)."""
        if self._component is None:
            raise PlantError(f"{self._where()}: outputs() on a closed plant")
        if self._get_real(self._c_component, self._vr_out, self._c_n_out, self._buf_out) > _FMI2_WARNING:
            raise self._fail("fmi2GetReal")
        return self._unpack_out(self._buf_out)

    # ------------------------------------------------------------------ life cycle

    def close(self) -> None:
        """Terminate and free the instance (idempotent; errors while terminating are only logged)."""
        slave, self._slave = self._slave, None
        component, self._component = self._component, None
        if slave is None:
            return
        # the library is unloaded below: make any further per-step call fail cleanly instead of crashing
        self._set_real = self._get_real = self._do_step = self._closed
        if component is not None:
            try:
                status = slave.dll.fmi2Terminate(ctypes.c_void_p(component))
                if status > _FMI2_WARNING:
                    _log.debug("%s: fmi2Terminate returned %s", self._where(), _status_name(status))
            finally:
                slave.dll.fmi2FreeInstance(ctypes.c_void_p(component))
        slave.freeLibrary()

    def _closed(self, *_args: object) -> int:
        raise PlantError(f"{self._where()}: the plant is closed")

    def __enter__(self) -> FmuPlant:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()

    def __repr__(self) -> str:
        state = "closed" if self._component is None else "open"
        return f"FmuPlant({self.fmu_path.name!r}, {self.instance_name!r}, {state})"
