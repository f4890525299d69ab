"""Hostile FMI call sequences for any CrashPulse build (not a test module: a helper).

Values a careless or adversarial host may send (NaN, infinities, denormals, huge and
negative numbers), in random sequences of steps, sets, state saves and restores, and junk
state bytes. ``drive_hostile`` plays one sequence and checks that the host survives, that
every refusal explains itself at ERROR, and that the outputs stay finite and physical.
"""

from __future__ import annotations

import math

from fmpy.fmi1 import FMICallException
from hypothesis import event
from hypothesis import strategies as st

from crashfmu.fmu.host import FmuInstance

OUT = ("x", "v", "a", "crush", "F", "phase")

HOSTILE_VALUES = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324,
                     -1.0, 1e-12]),
    st.floats(allow_nan=True, allow_infinity=True))
HOSTILE_START = st.dictionaries(st.sampled_from(["mass", "speed", "x_max", "e", "g"]),
                                HOSTILE_VALUES, max_size=2)
HOSTILE_CALLS = st.lists(st.one_of(
    st.tuples(st.just("step"), st.one_of(HOSTILE_VALUES, st.sampled_from([1e-4, 1e-3, 0.05])),
              st.none()),
    st.tuples(st.just("set"), st.sampled_from(["F_ext", "mass", "e", "x_max", "speed"]),
              HOSTILE_VALUES),
    st.tuples(st.just("save"), st.none(), st.none()),
    st.tuples(st.just("restore"), st.none(), st.none()),
    st.tuples(st.just("junk-state"), st.binary(max_size=40), st.none()),
), max_size=25)


def drive_hostile(inst: FmuInstance, calls: list[tuple[str, object, object]]) -> None:
    """Play ``calls`` on an initialised instance; assert it survives and explains."""
    saved = None
    for kind, a, b in calls:
        heard = len(inst.messages)
        try:
            if kind == "step":
                inst.step(float(a))  # type: ignore[arg-type]
            elif kind == "set":
                inst.set(**{str(a): float(b)})  # type: ignore[arg-type]
            elif kind == "save":
                saved = inst.get_state()
            elif kind == "restore" and saved is not None:
                inst.set_state(saved)
            elif kind == "junk-state":
                inst.set_state(inst.deserialize((bytes(a), 0.0)))  # type: ignore[call-overload]
        except FMICallException:
            # Every refusal carries a message that says why, at ERROR.
            event(f"refused: {kind}")
            new = inst.messages[heard:]
            assert new, f"{kind} {a!r} {b!r} was refused without a message"
            assert new[-1].status == "ERROR"
            assert new[-1].text
        outputs = inst.get(*OUT)
        if inst.messages and "refused its parameters" in inst.messages[0].text:
            continue  # a refused instance keeps its start values
        assert all(math.isfinite(v) for v in outputs.values()), outputs
        assert outputs["F"] >= 0.0
