"""Status codes of compiled kernels: one reserved range per component.

A compiled kernel cannot raise, so it returns an integer status; 0 is success. Each component
owns a range, so the runner can tell whose failure stopped a block without asking the code's
meaning of the wrong component:

==============  ===========  =====================================================================
range           component    meaning of the codes
==============  ===========  =====================================================================
1 .. 49         kinematics   the Delta's closed forms (`delta_arc.robot.kinematics`)
50 .. 99        nominal      the built-in nominal models (e.g. a singular loop-closure Jacobian)
100 .. 199      plant        a plant's divergence check (`delta_arc.dynamics.plants.base`)
200 .. 299      loop         the compiled loop itself (a torque past ``run.max_torque``)
1000 .. 1999    user model   a user's nominal model: its own codes, reported as its own
==============  ===========  =====================================================================

A user's nominal model returns a code from ``USER_MODEL`` (``USER_MODEL.start + k``); any code
it returns is reported with the model's name, never as a kinematics failure.
"""

from __future__ import annotations

OK = 0
KINEMATICS = range(1, 50)
NOMINAL = range(50, 100)
PLANT = range(100, 200)
LOOP = range(200, 300)
USER_MODEL = range(1000, 2000)

#: component name -> its range
RANGES = {
    "kinematics": KINEMATICS,
    "nominal": NOMINAL,
    "plant": PLANT,
    "loop": LOOP,
    "user model": USER_MODEL,
}


def component(status: int) -> str:
    """The component whose range holds ``status`` (``"unknown"`` for none, ``"ok"`` for 0)."""
    if status == OK:
        return "ok"
    for name, codes in RANGES.items():
        if status in codes:
            return name
    return "unknown"


__all__ = ["KINEMATICS", "LOOP", "NOMINAL", "OK", "PLANT", "RANGES", "USER_MODEL", "component"]
