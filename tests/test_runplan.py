"""Plans of the C run loop (crashfmu.fmu.runplan): a compiled plan owns the arrays C reads.

``CompiledPlan`` keeps the arrays its C structure points into in two named parts: the
structure's (made once) and the values' (made anew per case by ``with_values``). A plan
made by ``with_values`` from another must outlive it and run what a plan made afresh with
those values runs, to the bit (the same FMU calls with the same values).
"""

from __future__ import annotations

import gc
from pathlib import Path

import numpy as np

from crashfmu.fmu.runloop import NativeUnit, RunPlan, run_plan
from crashfmu.fmu.runplan import CompiledPlan


def test_a_twin_owns_its_values_and_shares_the_structure(native_crashpulse: Path) -> None:
    with NativeUnit(native_crashpulse, "vehicle") as unit:
        columns = [(0, "x"), (0, "a"), (0, "phase")]
        first = CompiledPlan(RunPlan([unit], values=[(0, "mass", 1400.0)], columns=columns))
        twin = first.with_values([(0, "mass", 1700.0), (0, "speed", 12.0)])
        grandchild = twin.with_values([(0, "speed", 9.0)])
        # C reads the values where the twin's own arrays are, the rest where the first's are
        assert twin._structure is first._structure
        assert twin.struct.value == twin._values.value.ctypes.data
        assert twin.struct.value_unit == twin._values.unit.ctypes.data
        assert twin.struct.n_values == 2
        assert grandchild.struct.n_values == 1
        assert twin.struct.order == first.struct.order
        del first, twin
        gc.collect()  # the first plan and the twin gone: the grandchild must not need them
        got = run_plan(grandchild, 400, 1e-4)
        fresh = run_plan(RunPlan([unit], values=[(0, "speed", 9.0)], columns=columns),
                         400, 1e-4)
    np.testing.assert_array_equal(got, fresh)  # tolerance zero: the same calls and values
    assert got[1, 1] > 0  # and the vehicle moved at 9 m/s
