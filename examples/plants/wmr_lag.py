"""A wheeled mobile robot with first-order actuator lag, as a Python class that ``pythonfmu`` packs
into an FMI 2.0 co-simulation FMU (an FMU this project's own C exporter did not make).

The body is the WMR of eq. (29) of the paper (``swarm/wmr.py``), driven through actuators that
follow the commanded inputs with a time constant ``tau``::

    px' = v cos(phi) + d1        a' = (ua - a) / tau      (linear acceleration the wheels deliver)
    py' = v sin(phi) + d2        w' = (uw - w) / tau      (turn rate the wheels deliver)
    v'  = a + d3
    phi' = w + d4

Inputs ``ua, uw`` (commands) and ``d1..d4`` (disturbances) are held over a communication step;
outputs are ``px, py, v, phi``; parameters ``px0, py0, v0, phi0`` (initial state; the actuators
start at rest, ``a = w = 0``), ``tau`` [s] and ``max_step`` [s]. ``fmi2DoStep(t, h)`` integrates
with classical RK4 in ``n = ceil(h / max_step - 1e-9)`` equal sub-steps (as the built-in WMR
FMU does). Keep ``max_step`` below ``2.7 tau``: RK4 on the lag is unstable beyond that.

Build it with ``pythonfmu build -f examples/plants/wmr_lag.py -d OUT`` (gives ``OUT/WmrLag.fmu``).
"""

from __future__ import annotations

import math
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

_INPUTS = ("ua", "uw", "d1", "d2", "d3", "d4")
_OUTPUTS = ("px", "py", "v", "phi")
_PARAMETERS = {"px0": 0.0, "py0": 0.0, "v0": 0.0, "phi0": 0.0, "tau": 0.02, "max_step": 1e-4}

State = tuple[float, float, float, float, float, float]  # px, py, v, phi, a, w


class WmrLag(Fmi2Slave):
    """The WMR of eq. (29) behind a first-order actuator lag of time constant ``tau``."""

    description = "Wheeled mobile robot of eq. (29) with first-order actuator lag (RK4 sub-steps)"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        for name in _INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name, value in _PARAMETERS.items():
            setattr(self, name, value)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        for name in _OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        self.a = 0.0
        self.w = 0.0

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """pythonfmu's model description plus what FMI 2.0 asks of it and pythonfmu 0.7 leaves out
        (NTNU-IHB/PythonFMU#193): ``ModelStructure/InitialUnknowns``, each output depending on its
        initial-state parameter, and no direct feed-through (the outputs are states)."""
        root = super().to_xml(model_options or {})
        index = {v.name: n + 1 for n, v in enumerate(self.vars.values())}  # 1-based, FMI 2.0
        structure = root.find("ModelStructure")
        assert structure is not None
        for unknown in structure.iterfind("Outputs/Unknown"):
            unknown.set("dependencies", "")
        initial = SubElement(structure, "InitialUnknowns")
        for name in _OUTPUTS:
            SubElement(initial, "Unknown", index=str(index[name]), dependencies=str(index[name + "0"]))
        return root

    def exit_initialization_mode(self) -> None:
        if not (self.tau > 0.0 and self.max_step > 0.0):
            raise ValueError(f"tau and max_step must be > 0, got tau={self.tau}, max_step={self.max_step}")
        self.px, self.py, self.v, self.phi = self.px0, self.py0, self.v0, self.phi0
        self.a = self.w = 0.0

    def _derivatives(self, x: State) -> State:
        _, _, v, phi, a, w = x
        k = 1.0 / self.tau
        return (
            v * math.cos(phi) + self.d1,
            v * math.sin(phi) + self.d2,
            a + self.d3,
            w + self.d4,
            (self.ua - a) * k,
            (self.uw - w) * k,
        )

    def do_step(self, current_time: float, step_size: float) -> bool:
        n = max(1, math.ceil(step_size / self.max_step - 1e-9))
        dt = step_size / n
        x: State = (self.px, self.py, self.v, self.phi, self.a, self.w)
        f = self._derivatives
        for _ in range(n):
            k1 = f(x)
            k2 = f(_axpy(x, 0.5 * dt, k1))
            k3 = f(_axpy(x, 0.5 * dt, k2))
            k4 = f(_axpy(x, dt, k3))
            x = tuple(
                xi + dt / 6.0 * (p + 2.0 * q + 2.0 * r + s)  # type: ignore[assignment]
                for xi, p, q, r, s in zip(x, k1, k2, k3, k4, strict=True)
            )
        self.px, self.py, self.v, self.phi, self.a, self.w = x
        return True


def _axpy(x: State, h: float, k: State) -> State:
    return (x[0] + h * k[0], x[1] + h * k[1], x[2] + h * k[2], x[3] + h * k[3], x[4] + h * k[4], x[5] + h * k[5])
