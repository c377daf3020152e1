"""Cost of one plant step: FmuPlant.step vs fmpy's FMU2Slave setReal/doStep/getReal.

One step = set the 6 inputs of the WMR (eq. (29)), doStep(t, h) with h = 1e-3 and max_step = 1e-4
(10 RK4 sub-steps inside the FMU), read the 4 outputs. Both variants drive the same built-in FMU in
the same process; the figure is the median over repetitions of the mean time per step.

    python benchmarks/fmu_step.py [--steps N] [--repeats R]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fmpy.fmi2 import FMU2Slave  # noqa: E402

from plant_fmu import FmuPlant, resolve_fmu  # noqa: E402
from plant_fmu.unpack import unpack  # noqa: E402

H = 1e-3
MAX_STEP = 1e-4
INPUTS = ["ua", "uw", "d1", "d2", "d3", "d4"]
OUTPUTS = ["px", "py", "v", "phi"]
U = [0.3, 0.2, 0.01, -0.01, 0.0, 0.001]


def time_per_step(run: Callable[[int], None], steps: int) -> float:
    """Mean wall time per step (µs) of ``run(steps)``."""
    start = time.perf_counter()
    run(steps)
    return (time.perf_counter() - start) / steps * 1e6


def fmu_plant_runner(fmu: Path) -> tuple[Callable[[int], None], FmuPlant]:
    """``run(n)``: n further steps of an FmuPlant (the simulation time continues across calls)."""
    plant = FmuPlant(fmu, "bench", INPUTS, OUTPUTS, {"max_step": MAX_STEP})
    clock = [0.0]

    def run(n: int) -> None:
        step, t = plant.step, clock[0]
        for _ in range(n):
            step(t, H, U)
            t += H
        clock[0] = t

    return run, plant


def fmpy_runner(fmu: Path) -> tuple[Callable[[int], None], FMU2Slave]:
    """``run(n)``: n further steps through fmpy's FMU2Slave wrapper methods (the baseline)."""
    unzipdir, md = unpack(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=str(unzipdir),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="baseline",
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.setReal([vr["max_step"]], [MAX_STEP])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    vr_in = [vr[n] for n in INPUTS]
    vr_out = [vr[n] for n in OUTPUTS]

    clock = [0.0]

    def run(n: int) -> None:
        t = clock[0]
        for _ in range(n):
            slave.setReal(vr_in, U)
            slave.doStep(t, H)
            out = slave.getReal(vr_out)
            t += H
        clock[0] = t
        assert all(math.isfinite(v) for v in out)

    return run, slave


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20000, help="steps per repetition (default 20000)")
    parser.add_argument("--repeats", type=int, default=7, help="repetitions (default 7)")
    parser.add_argument("--fmu", default="builtin:wmr", help="FMU reference (default builtin:wmr)")
    args = parser.parse_args()

    fmu = resolve_fmu(args.fmu)
    ours, plant = fmu_plant_runner(fmu)
    base, slave = fmpy_runner(fmu)
    ours(1000)  # warm up both
    base(1000)
    # interleave the repetitions so that machine noise hits both variants alike
    fast, slow = [], []
    for _ in range(args.repeats):
        fast.append(time_per_step(ours, args.steps))
        slow.append(time_per_step(base, args.steps))
    plant.close()
    slave.terminate()
    slave.freeInstance()
    f, s = statistics.median(fast), statistics.median(slow)
    print(
        f"FMU {fmu.name}: h = {H:g}, max_step = {MAX_STEP:g} ({round(H / MAX_STEP)} RK4 sub-steps), "
        f"{len(INPUTS)} inputs, {len(OUTPUTS)} outputs, median of {args.repeats} x {args.steps} steps"
    )
    print(f"{'variant':<44} {'us/step':>8}")
    print(f"{'FmuPlant.step (direct ctypes)':<44} {f:8.2f}")
    print(f"{'fmpy FMU2Slave setReal/doStep/getReal':<44} {s:8.2f}")
    print(f"speed-up: {s / f:.2f}x")


if __name__ == "__main__":
    main()
