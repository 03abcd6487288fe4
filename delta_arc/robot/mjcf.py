"""The MJCF Delta robot: generated from `DeltaGeometry`, its names, and closed-chain configurations.

One body tree hangs under the fixed ``base`` (Pinocchio's MJCF parser reads only the first tree):

- ``upper_arm_i`` on the active hinge ``active_i`` (axis = arm-frame y, angle = delta_i);
- two rods ``rod_ia`` / ``rod_ib`` per arm, each on a universal joint at the elbow: the cross
  ``cross_ia`` turns on ``elbow_ia_pitch`` (axis parallel to the active hinge), the rod on
  ``elbow_ia_roll``; a universal joint leaves a rod no spin about its own axis, so every degree of
  freedom is physical;
- ``platform`` on a chain of three slide carriages and a ball joint (six degrees of freedom,
  nothing keeps it level but the parallelograms). One joint per body throughout: Pinocchio turns
  several joints in one body into a composite joint, for which its Coriolis matrix and Jacobian
  time variation are wrong (pin 4.1);
- each rod end is tied to its platform anchor by ``<equality><connect site1 site2>`` (``loop_ia``).

The XML's zero configuration (all joint values 0, identity quaternion) is a closed assembly: the
arms horizontal (delta = 0), the rods along the forearm direction and the platform at FK(0). So
``qpos0`` is consistent (MuJoCo computes constraint scaling there) and joint values need no
``ref`` offsets, which MuJoCo and Pinocchio treat differently.

Mass variants (explicit ``<inertial>`` on every body; Pinocchio ignores ``<geom mass>``):

- ``lumped``: the paper's Appendix-A distribution. Upper arms are thin uniform rods (ma) with half
  of the passive arm mass (mp / 2) at the elbow; the platform carries mo plus the other halves.
  Each rod keeps a small mass ``m_r`` whose inertia is that of two point masses m_r / 2 at its ends
  (I_perp = m_r lp^2 / 4 about its centre) and each cross a tiny mass at the elbow, all taken off
  the elbow and platform shares, so the distribution is exactly the paper's apart from tiny
  inertias (about 1e-7 of M; the carriages' 1e-7 kg each is bookkeeping mass). The rods carry
  all of the passive mass but the crosses (m_r = mp / 2 - 2 m_cross): two point masses at the
  ends are exactly the paper's split, and a light rod (it was 1 g) inflates MuJoCo's constraint
  regularisation, which follows the inverse inertia of the connect's bodies (`fidelity`).
- ``distributed``: uniform solid rods and arms with real inertia, a 5 g cross per universal joint
  with a matching bearing mass at the platform, and a disc platform: the same masses at the same
  centres of mass (so the same gravity load), but a kinetic energy the lumped nominal model does
  not know.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from delta_arc import _validate as v
from delta_arc.errors import ConfigError, UnknownNameError
from delta_arc.robot import loading
from delta_arc.robot.geometry import ARM_AZIMUTHS, ARM_ROTATIONS, GRAVITY, HOME_DELTA, DeltaGeometry

VARIANTS = ("distributed", "lumped")
ARMS = (1, 2, 3)
SIDES = ("a", "b")

#: Physics settings chosen by measurement (scripts/tune_plant.py; numbers in README). The loop
#: constraints' settings are the project's tuning rule, kept with the model loader
#: (`delta_arc.robot.loading`) that applies them to any robot.
DEFAULT_TIMESTEP = 0.000125
DEFAULT_SOLREF = loading.DEFAULT_SOLREF
DEFAULT_SOLIMP = loading.DEFAULT_SOLIMP
#: Factor on ``body_invweight0`` that the loader applies after loading (MJCF cannot set it).
DEFAULT_INVWEIGHT_SCALE = loading.DEFAULT_INVWEIGHT_SCALE
#: Name of the ``<custom><numeric>`` that carries the factor in the model file.
INVWEIGHT_SCALE_NUMERIC = loading.INVWEIGHT_SCALE_NUMERIC

#: Small masses/inertias that keep moving bodies positive definite in MuJoCo [kg], [kg m^2].
LUMPED_CROSS_MASS = 1e-4
CARRIAGE_MASS = 1e-7  # the platform's slide carriages: bookkeeping bodies, not hardware
TINY_INERTIA = 1e-9  # about axes a body never turns about in the ideal model
DISTRIBUTED_CROSS_MASS = 0.005  # the universal joint's spider in the distributed variant
CROSS_SIZE = 0.012  # [m]

#: Radii of the solid parts (distributed inertia and drawing) [m].
UPPER_ARM_RADIUS = 0.01
ROD_RADIUS = 0.004
PLATFORM_THICKNESS = 0.01


def active_joint(i: int) -> str:
    """Name of the active hinge of arm i (1-based)."""
    return f"active_{i}"


def motor(i: int) -> str:
    """Name of the torque motor of arm i (1-based)."""
    return f"motor_{i}"


def rod(i: int, side: str) -> str:
    """Name of rod ``side`` ('a' or 'b') of arm i."""
    return f"rod_{i}{side}"


def rod_joints(i: int, side: str) -> tuple[str, str]:
    """Names of the (pitch, roll) hinges of the universal joint at the top of a rod."""
    return f"elbow_{i}{side}_pitch", f"elbow_{i}{side}_roll"


def loop(i: int, side: str) -> str:
    """Name of the connect constraint closing rod ``side`` of arm i at the platform."""
    return f"loop_{i}{side}"


def cross_body(i: int, side: str) -> str:
    """Name of the universal joint's cross (spider) at the top of a rod."""
    return f"cross_{i}{side}"


PLATFORM_BODY = "platform"
PLATFORM_SLIDES = ("platform_x", "platform_y", "platform_z")
PLATFORM_CARRIAGES = ("carriage_x", "carriage_y", "carriage_z")
PLATFORM_BALL = "platform_ball"
PLATFORM_SITE = "platform_center"
HOME_KEY = "home"


def rod_end_site(i: int, side: str) -> str:
    """Name of the site at the lower end of a rod."""
    return f"rod_end_{i}{side}"


def anchor_site(i: int, side: str) -> str:
    """Name of the platform site a rod end is tied to."""
    return f"anchor_{i}{side}"


ACTIVE_JOINTS = tuple(active_joint(i) for i in ARMS)
MOTORS = tuple(motor(i) for i in ARMS)
LOOPS = tuple(loop(i, s) for i in ARMS for s in SIDES)


# --- closed-chain configurations -----------------------------------------------------------------


@dataclass(frozen=True)
class ClosedChainConfiguration:
    """Every joint value of the assembled mechanism, by role (engine-independent).

    Attributes:
        delta: (..., 3) active joint angles [rad].
        rod_pitch: (..., 3) universal-joint pitch of each arm's rods (both rods alike) [rad].
        rod_roll: (..., 3) universal-joint roll of each arm's rods [rad].
        platform_pos: (..., 3) platform centre in the base frame [m] (slide values + FK(0)).
        platform_slide: (..., 3) platform slide joint values [m].
    """

    delta: np.ndarray
    rod_pitch: np.ndarray
    rod_roll: np.ndarray
    platform_pos: np.ndarray
    platform_slide: np.ndarray

    def joint_values(self) -> dict[str, np.ndarray]:
        """Joint name -> value (hinges and slides) [rad or m]; the ball joint is identity."""
        values: dict[str, np.ndarray] = {}
        for k, i in enumerate(ARMS):
            values[active_joint(i)] = self.delta[..., k]
            for side in SIDES:
                pitch, roll = rod_joints(i, side)
                values[pitch] = self.rod_pitch[..., k]
                values[roll] = self.rod_roll[..., k]
        for k, name in enumerate(PLATFORM_SLIDES):
            values[name] = self.platform_slide[..., k]
        return values


def rod_zero_pitch(geometry: DeltaGeometry) -> float:
    """Angle about the arm y axis that turns a rod's -z axis onto its direction at delta = 0."""
    p0 = geometry.forward_kinematics(np.zeros(3))
    return math.atan2(geometry.rf + geometry.la - geometry.rm, -p0[2])


def closed_chain_configuration(
    geometry: DeltaGeometry, delta: np.ndarray
) -> ClosedChainConfiguration:
    """Completes the closed chain for given active angles with closed-form kinematics.

    Args:
        geometry: The robot.
        delta: (..., 3) active joint angles [rad].

    Returns:
        The joint values of the assembly below the base.

    Raises:
        UnassemblableConfiguration: If delta admits no assembly.
    """
    d = v.batch_of_vectors("delta", delta)
    p = geometry.forward_kinematics(d)
    p0 = geometry.forward_kinematics(np.zeros(3))
    # Forearm direction of each arm, in the base frame: (p - c_i) / lp.
    u = (p[..., None, :] - geometry.offset_elbows(d)) / geometry.lp
    # ... in the upper-arm frame: Ry(delta)^T Rz(alpha)^T u.
    u_arm = np.einsum("ikj,...ik->...ij", ARM_ROTATIONS, u)
    c, s = np.cos(d), np.sin(d)
    ux = c * u_arm[..., 0] - s * u_arm[..., 2]
    uy = u_arm[..., 1]
    uz = s * u_arm[..., 0] + c * u_arm[..., 2]
    # The rod's -z axis after Ry(a0 + pitch) Rx(roll) is (-cos r sin a, sin r, -cos r cos a).
    roll = np.arcsin(np.clip(uy, -1.0, 1.0))
    pitch = np.arctan2(-ux, -uz) - rod_zero_pitch(geometry)
    return ClosedChainConfiguration(
        delta=d, rod_pitch=pitch, rod_roll=roll, platform_pos=p, platform_slide=p - p0
    )


# --- mass distribution ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Inertial:
    """Mass properties of one body in its own frame.

    Attributes:
        mass: [kg].
        pos: (3,) centre of mass [m].
        diaginertia: (3,) principal moments about the centre of mass [kg m^2] (axes = body axes).
    """

    mass: float
    pos: tuple[float, float, float]
    diaginertia: tuple[float, float, float]


def mass_properties(geometry: DeltaGeometry, variant: str) -> dict[str, Inertial]:
    """Inertials of every kind of body for a mass variant.

    Both variants put the same masses at the same centres of mass (so the same gravity load): per
    rod, a quarter of mp at the elbow and a quarter at the platform in effect.

    Args:
        geometry: The robot.
        variant: ``"lumped"`` or ``"distributed"``.

    Returns:
        ``{"upper_arm", "cross", "rod", "carriage", "platform"}`` -> Inertial.
    """
    v.one_of("variant", variant, VARIANTS)
    g = geometry
    la, lp = g.la, g.lp
    carriage = Inertial(CARRIAGE_MASS, (0.0, 0.0, 0.0), (TINY_INERTIA,) * 3)
    if variant == "lumped":
        m_cross = LUMPED_CROSS_MASS
        # All of the passive mass but the crosses in the rods: a heavy rod keeps the connect's
        # regularisation (proportional to the rod's inverse inertia) small.
        m_rod = g.mp / 2 - 2 * m_cross
        cross = Inertial(m_cross, (0.0, 0.0, 0.0), (TINY_INERTIA,) * 3)
        # Each rod is two point masses m_rod / 2 at its ends (I_perp = m_rod lp^2 / 4); the
        # crosses sit at the elbow. Both are taken off the elbow and platform shares.
        elbow_mass = g.mp / 2 - 2 * m_cross - m_rod
        arm_mass = g.ma + elbow_mass
        xc = (g.ma * la / 2 + elbow_mass * la) / arm_mass
        i_bend = g.ma * la**2 / 12 + g.ma * (la / 2 - xc) ** 2 + elbow_mass * (la - xc) ** 2
        upper = Inertial(arm_mass, (xc, 0.0, 0.0), (TINY_INERTIA, i_bend, i_bend))
        i_rod = m_rod * lp**2 / 4
        rod_inertial = Inertial(m_rod, (0.0, 0.0, -lp / 2), (i_rod, i_rod, TINY_INERTIA))
        platform_mass = g.mo + 3 * (g.mp / 2 - m_rod) - 3 * CARRIAGE_MASS
    else:
        r = UPPER_ARM_RADIUS
        i_bend = g.ma * (la**2 / 12 + r**2 / 4)
        upper = Inertial(g.ma, (la / 2, 0.0, 0.0), (g.ma * r**2 / 2, i_bend, i_bend))
        m_cross = DISTRIBUTED_CROSS_MASS
        side = CROSS_SIZE
        cross = Inertial(m_cross, (0.0, 0.0, 0.0), (m_cross * side**2 / 6,) * 3)
        # Per rod: cross (elbow) + uniform rod + a bearing of the cross's mass at the platform,
        # which keeps the elbow/platform split of the lumped variant.
        m_rod = g.mp / 2 - 2 * m_cross
        r = ROD_RADIUS
        i_rod = m_rod * (lp**2 / 12 + r**2 / 4)
        rod_inertial = Inertial(m_rod, (0.0, 0.0, -lp / 2), (i_rod, i_rod, m_rod * r**2 / 2))
        platform_mass = g.mo + 6 * m_cross - 3 * CARRIAGE_MASS
    platform = Inertial(platform_mass, (0.0, 0.0, 0.0), platform_inertia(g, platform_mass))
    return {
        "upper_arm": upper,
        "cross": cross,
        "rod": rod_inertial,
        "carriage": carriage,
        "platform": platform,
    }


def platform_inertia(geometry: DeltaGeometry, mass: float) -> tuple[float, float, float]:
    """Principal inertia of the platform as a solid disc of radius rm [kg m^2]."""
    r, h = geometry.rm, PLATFORM_THICKNESS
    side = mass * (r**2 / 4 + h**2 / 12)
    return (side, side, mass * r**2 / 2)


# --- XML generation ------------------------------------------------------------------------------


def _fmt(x: float) -> str:
    text = f"{x:.12g}"
    return "0" if text == "-0" else text


def _vec(xs) -> str:
    return " ".join(_fmt(float(x)) for x in xs)


def _quat_z(angle: float) -> tuple[float, ...]:
    w, z = math.cos(angle / 2), math.sin(angle / 2)
    return (w, 0.0, 0.0, z) if w >= 0 else (-w, 0.0, 0.0, -z)


def _quat_y(angle: float) -> tuple[float, ...]:
    return (math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0)


def _sub(parent: ET.Element, tag: str, **attrs: str) -> ET.Element:
    return ET.SubElement(parent, tag, {k.rstrip("_"): val for k, val in attrs.items()})


@dataclass(frozen=True)
class PhysicsSettings:
    """MuJoCo solver settings written into the model.

    Attributes:
        timestep: Physics step [s].
        integrator: MuJoCo integrator name.
        solver: Constraint solver name.
        iterations: Maximum solver iterations.
        tolerance: Solver tolerance.
        solref: Equality constraint (timeconst [s], dampratio).
        solimp: Equality constraint impedance (dmin, dmax, width [m], midpoint, power).
        invweight_scale: Factor on MuJoCo's ``body_invweight0`` (the constraint
            regularisation's scale), stored as a custom numeric and applied by `DeltaPlant`.
    """

    timestep: float = DEFAULT_TIMESTEP
    integrator: str = "implicitfast"
    solver: str = "Newton"
    iterations: int = 50
    tolerance: float = 1e-10
    solref: tuple[float, float] = DEFAULT_SOLREF
    solimp: tuple[float, float, float, float, float] = DEFAULT_SOLIMP
    invweight_scale: float = DEFAULT_INVWEIGHT_SCALE

    def __post_init__(self) -> None:
        v.positive("physics.timestep", self.timestep)
        v.one_of(
            "physics.integrator", self.integrator, ("Euler", "implicit", "implicitfast", "RK4")
        )
        v.one_of("physics.solver", self.solver, ("PGS", "CG", "Newton"))
        v.positive("physics.iterations", self.iterations)
        v.positive("physics.tolerance", self.tolerance)
        v.positive("physics.solref[0]", self.solref[0])
        v.positive("physics.solref[1]", self.solref[1])
        v.in_range("physics.invweight_scale", self.invweight_scale, 1e-6, 1.0)


def robot_xml(
    geometry: DeltaGeometry | None = None,
    variant: str = "distributed",
    physics: PhysicsSettings | None = None,
) -> str:
    """The robot MJCF (``models/delta.xml`` for the distributed variant) as a string.

    Args:
        geometry: Dimensions and masses; the paper's when omitted.
        variant: ``"distributed"`` (true plant) or ``"lumped"`` (paper's Appendix A).
        physics: Solver settings; the measured defaults when omitted.

    Returns:
        The XML text, including the ``home`` keyframe.
    """
    geometry = geometry or DeltaGeometry()
    physics = physics or PhysicsSettings()
    root = _robot_tree(geometry, variant, physics, home_qpos=None)
    home = _home_qpos(ET.tostring(root, encoding="unicode"), geometry)
    root = _robot_tree(geometry, variant, physics, home_qpos=home)
    return _to_text(root)


def _to_text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def _robot_tree(
    g: DeltaGeometry, variant: str, physics: PhysicsSettings, home_qpos: np.ndarray | None
) -> ET.Element:
    masses = mass_properties(g, variant)
    root = ET.Element("mujoco", model=f"delta_{variant}")
    root.append(
        ET.Comment(
            " Generated by delta_arc.robot.mjcf from DeltaGeometry; regenerate with "
            "`python scripts/generate_models.py`, do not edit by hand. "
        )
    )
    _sub(root, "compiler", angle="radian", autolimits="true", inertiafromgeom="false")
    _sub(
        root,
        "option",
        timestep=_fmt(physics.timestep),
        integrator=physics.integrator,
        solver=physics.solver,
        iterations=str(physics.iterations),
        tolerance=_fmt(physics.tolerance),
        gravity=_vec((0, 0, -GRAVITY)),
    )
    custom = _sub(root, "custom")
    _sub(custom, "numeric", name=INVWEIGHT_SCALE_NUMERIC, data=_fmt(physics.invweight_scale))
    default = _sub(root, "default")
    cls = _sub(default, "default", class_="delta")
    _sub(cls, "joint", type="hinge", damping="0", armature="0", limited="false")
    _sub(cls, "geom", contype="0", conaffinity="0", group="2", density="0")
    _sub(cls, "site", group="4", size="0.004")
    _sub(cls, "equality", solref=_vec(physics.solref), solimp=_vec(physics.solimp))
    for name, rgba, size in (
        ("base", "0.35 0.37 0.4 1", None),
        ("upper_arm", "0.85 0.45 0.1 1", UPPER_ARM_RADIUS),
        ("rod", "0.75 0.78 0.8 1", ROD_RADIUS),
        ("platform", "0.2 0.45 0.8 1", None),
    ):
        sub = _sub(cls, "default", class_=name)
        attrs = {"rgba": rgba}
        if size is not None:
            attrs.update(type="capsule", size=_fmt(size))
        _sub(sub, "geom", **attrs)
    active = _sub(cls, "default", class_="active")
    _sub(active, "joint", axis="0 1 0")
    worldbody = _sub(root, "worldbody")
    base = _sub(worldbody, "body", name="base", childclass="delta")
    _sub(base, "inertial", pos="0 0 0", mass="1", diaginertia="0.01 0.01 0.01")
    _sub(
        base,
        "geom",
        class_="base",
        type="cylinder",
        size=_vec((g.rf + 0.03, 0.01)),
        pos="0 0 0.02",
    )
    a0 = rod_zero_pitch(g)
    w2 = g.parallelogram_width / 2
    for k, i in enumerate(ARMS):
        alpha = float(ARM_AZIMUTHS[k])
        hinge = ARM_ROTATIONS[k] @ np.array([g.rf, 0.0, 0.0])
        _sub(
            base,
            "geom",
            class_="base",
            type="box",
            size="0.025 0.03 0.025",
            pos=_vec(hinge + [0, 0, 0.015]),
            quat=_vec(_quat_z(alpha)),
        )
        arm = _sub(base, "body", name=f"upper_arm_{i}", pos=_vec(hinge), quat=_vec(_quat_z(alpha)))
        _inertial(arm, masses["upper_arm"])
        _sub(arm, "joint", name=active_joint(i), class_="active")
        _sub(arm, "geom", class_="upper_arm", fromto=_vec((0, 0, 0, g.la, 0, 0)))
        _sub(arm, "geom", class_="upper_arm", fromto=_vec((g.la, -w2, 0, g.la, w2, 0)))
        _sub(arm, "site", name=f"elbow_{i}", pos=_vec((g.la, 0, 0)))
        for side, sign in zip(SIDES, (1.0, -1.0), strict=True):
            pitch, roll = rod_joints(i, side)
            # One joint per body: Pinocchio's composite joints (several joints in one body) get
            # the Coriolis matrix and Jacobian time variation wrong (checked with pin 4.1).
            cross = _sub(
                arm,
                "body",
                name=cross_body(i, side),
                pos=_vec((g.la, sign * w2, 0)),
                quat=_vec(_quat_y(a0)),
            )
            _inertial(cross, masses["cross"])
            _sub(cross, "joint", name=pitch, axis="0 1 0")
            _sub(cross, "geom", class_="rod", type="sphere", size=_fmt(1.5 * ROD_RADIUS))
            body = _sub(cross, "body", name=rod(i, side))
            _inertial(body, masses["rod"])
            _sub(body, "joint", name=roll, axis="1 0 0")
            _sub(body, "geom", class_="rod", fromto=_vec((0, 0, 0, 0, 0, -g.lp)))
            _sub(body, "site", name=rod_end_site(i, side), pos=_vec((0, 0, -g.lp)))
    p0 = g.forward_kinematics(np.zeros(3))
    parent, pos = base, tuple(p0)
    for name, axis, carriage_name in zip(
        PLATFORM_SLIDES, ("1 0 0", "0 1 0", "0 0 1"), PLATFORM_CARRIAGES, strict=True
    ):
        parent = _sub(parent, "body", name=carriage_name, pos=_vec(pos))
        _inertial(parent, masses["carriage"])
        _sub(parent, "joint", name=name, type="slide", axis=axis)
        pos = (0.0, 0.0, 0.0)
    platform = _sub(parent, "body", name=PLATFORM_BODY)
    _inertial(platform, masses["platform"])
    _sub(platform, "joint", name=PLATFORM_BALL, type="ball")
    _sub(
        platform,
        "geom",
        class_="platform",
        type="cylinder",
        size=_vec((g.rm + 0.01, PLATFORM_THICKNESS / 2)),
    )
    _sub(platform, "geom", class_="platform", type="sphere", size="0.012", pos="0 0 -0.015")
    _sub(platform, "site", name=PLATFORM_SITE, pos="0 0 0")
    for k, i in enumerate(ARMS):
        for side, sign in zip(SIDES, (1.0, -1.0), strict=True):
            anchor = ARM_ROTATIONS[k] @ np.array([g.rm, sign * w2, 0.0])
            _sub(platform, "site", name=anchor_site(i, side), pos=_vec(anchor))
    equality = _sub(root, "equality")
    for i in ARMS:
        for side in SIDES:
            _sub(
                equality,
                "connect",
                name=loop(i, side),
                class_="delta",
                site1=rod_end_site(i, side),
                site2=anchor_site(i, side),
            )
    actuator = _sub(root, "actuator")
    for i in ARMS:
        _sub(actuator, "motor", name=motor(i), joint=active_joint(i), gear="1")
    if home_qpos is not None:
        keyframe = _sub(root, "keyframe")
        _sub(keyframe, "key", name=HOME_KEY, qpos=_vec(home_qpos), ctrl="0 0 0")
    return root


def _inertial(body: ET.Element, inertial: Inertial) -> None:
    _sub(
        body,
        "inertial",
        pos=_vec(inertial.pos),
        mass=_fmt(inertial.mass),
        diaginertia=_vec(inertial.diaginertia),
    )


def _home_qpos(xml_text: str, geometry: DeltaGeometry) -> np.ndarray:
    import mujoco

    try:
        model = mujoco.MjModel.from_xml_string(xml_text)
    except ValueError as exc:  # MuJoCo's compiler refuses the bodies this geometry gives
        raise ConfigError(*_compile_refusal(geometry, str(exc))) from None
    return qpos_from_configuration(
        model, closed_chain_configuration(geometry, np.full(3, HOME_DELTA))
    )


#: The geometry fields that size each generated body (by the body name's prefix).
_BODY_FIELDS = {
    "upper_arm": ("ma", "la"),
    "cross": ("mp",),
    "rod": ("mp", "lp"),
    "platform": ("rm",),
}
#: The fields that size the geoms drawn between two points (``fromto``).
_GEOM_FIELDS = ("la", "lp", "parallelogram_width")


def _compile_refusal(geometry: DeltaGeometry, mujoco_message: str) -> tuple[str, Any, str, str]:
    """MuJoCo's refusal of a generated model as a `ConfigError`'s field, value, expected, hint.

    One line naming the scenario keys that size the refused body or geom.
    """
    lines = [line.strip() for line in mujoco_message.splitlines() if line.strip()]
    reason = lines[0].removeprefix("Error: ") if lines else "it does not compile"
    reason = reason.partition("; use ")[0]  # a compiler option the generator does not expose
    element = ""
    for line in lines[1:]:
        if line.startswith("Element name '"):
            element = line.removeprefix("Element name '").partition("'")[0]
    fields = next((f for name, f in _BODY_FIELDS.items() if element.startswith(name)), None)
    if fields is None:
        fields = _GEOM_FIELDS if "geom" in reason else _BODY_FIELDS["upper_arm"] + ("mp", "lp")
    where = f", in body {element!r}" if element else ""
    paper = DeltaGeometry()
    return (
        ", ".join(f"geometry.{f}" for f in fields),
        {f: getattr(geometry, f) for f in fields},
        f"lengths and masses MuJoCo can compile the robot with ({reason}{where})",
        "raise them towards the paper's ("
        + ", ".join(f"{f} = {getattr(paper, f):g}" for f in fields)
        + ", lengths in m, masses in kg)",
    )


@functools.lru_cache(maxsize=64)
def check_generates(geometry: DeltaGeometry) -> None:
    """Refuses, before anything runs, a robot whose generated models MuJoCo cannot compile.

    Generates and compiles both variants (as `generated_files` does for a run), once per
    geometry.

    Raises:
        ConfigError: For a passive arm too light for the generated model's universal joints,
            or any body or geom MuJoCo refuses (names the ``geometry.*`` keys that size it).
    """
    floor = 4 * max(LUMPED_CROSS_MASS, DISTRIBUTED_CROSS_MASS)
    if geometry.mp <= floor:
        raise ConfigError(
            "geometry.mp",
            geometry.mp,
            f"> {floor:g} kg",
            f"the generated model spends 4 x {DISTRIBUTED_CROSS_MASS:g} kg of it on the crosses "
            "and bearings of the universal joints and gives the two rods the rest",
        )
    for variant in VARIANTS:
        robot_xml(geometry, variant)


def qpos_from_configuration(model, config: ClosedChainConfiguration) -> np.ndarray:
    """MuJoCo qpos of a closed-chain configuration (one or a batch), joints found by name.

    Args:
        model: ``mujoco.MjModel`` of the robot (or a scene including it).
        config: One configuration, or a batch of T (from (T, 3) active angles).

    Returns:
        (nq,) qpos, or (T, nq) for a batch; the other joints keep ``qpos0``, the ball joint gets
        the identity quaternion (MuJoCo order w, x, y, z).

    Raises:
        UnknownNameError: If the model lacks one of the chain's joints.
    """
    import mujoco

    values = config.joint_values()
    batch = np.shape(next(iter(values.values())))
    qpos = np.tile(model.qpos0, (*batch, 1))
    for name, value in values.items():
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise UnknownNameError("joint", name, _joint_names(model))
        qpos[..., model.jnt_qposadr[jid]] = value
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, PLATFORM_BALL)
    adr = model.jnt_qposadr[jid]
    qpos[..., adr : adr + 4] = (1.0, 0.0, 0.0, 0.0)
    return qpos


def _joint_names(model) -> list[str]:
    import mujoco

    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]


#: The gantry holding the base: a portal of two posts on feet, its beam resting on the base plate
#: (along x, between the arms at 30 and 150 deg; arms reach 0.35 m from the axis).
GANTRY_HALF_WIDTH = 0.42  # [m] posts' distance from the robot axis
GANTRY_BEAM = 0.015  # [m] half the square section of posts and beam
GANTRY_FOOT = 0.2  # [m] half length of each foot (along y)
GANTRY_TOP_Z = 0.045  # [m] beam axis: on the base plate (its top at z = 0.03)
GANTRY_RGBA = "0.45 0.47 0.5 1"
FLOOR_Z = -0.65
CAMERA_TARGET = (0.0, 0.0, -0.22)
CAMERA_FOVY = 40.0  # [deg]
#: name -> position [m]; each looks at CAMERA_TARGET, base plate to lowest platform in view.
SCENE_CAMERAS = {
    "overview": (0.47, -0.814, 0.122),  # 20 deg above, 60 deg round from the side
    "side": (0.0, -1.0, -0.22),
}


def _look_at(pos, target) -> tuple[float, ...]:
    """MuJoCo ``xyaxes`` of a camera at ``pos`` looking at ``target``, z up in the picture."""
    forward = np.asarray(target, dtype=float) - np.asarray(pos, dtype=float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return (*np.round(right, 6), *np.round(up, 6))


def _gantry(world: ET.Element) -> None:
    """Scene geometry only (world geoms, no collisions): the frame the robot's base hangs from."""
    w, b, top = GANTRY_HALF_WIDTH, GANTRY_BEAM, GANTRY_TOP_Z
    common = {"type": "box", "rgba": GANTRY_RGBA, "contype": "0", "conaffinity": "0"}
    post_half = (top + b - FLOOR_Z) / 2
    for k, sx in enumerate((1, -1)):
        _sub(
            world,
            "geom",
            name=f"gantry_post_{k + 1}",
            size=_vec((b, b, post_half)),
            pos=_vec((sx * w, 0.0, FLOOR_Z + post_half)),
            **common,
        )
        _sub(
            world,
            "geom",
            name=f"gantry_foot_{k + 1}",
            size=_vec((2 * b, GANTRY_FOOT, b)),
            pos=_vec((sx * w, 0.0, FLOOR_Z + b)),
            **common,
        )
    _sub(
        world,
        "geom",
        name="gantry_beam",
        size=_vec((w + b, b, b)),
        pos=_vec((0.0, 0.0, top)),
        **common,
    )


def scene_xml(robot_file: str = "delta.xml") -> str:
    """The scene MJCF that includes the robot file and adds floor, gantry, lights and cameras."""
    root = ET.Element("mujoco", model="delta_scene")
    root.append(ET.Comment(" Generated by delta_arc.robot.mjcf; do not edit by hand. "))
    _sub(root, "include", file=robot_file)
    _sub(root, "statistic", center="0 0 -0.3", extent="0.8")
    visual = _sub(root, "visual")
    _sub(visual, "global", offwidth="1920", offheight="1080", azimuth="120", elevation="-20")
    _sub(visual, "headlight", diffuse="0.6 0.6 0.6", ambient="0.3 0.3 0.3", specular="0 0 0")
    _sub(visual, "rgba", haze="0.15 0.25 0.35 1")
    asset = _sub(root, "asset")
    _sub(
        asset,
        "texture",
        type="skybox",
        builtin="gradient",
        rgb1="0.3 0.5 0.7",
        rgb2="0 0 0",
        width="512",
        height="3072",
    )
    _sub(
        asset,
        "texture",
        type="2d",
        name="groundplane",
        builtin="checker",
        mark="edge",
        rgb1="0.2 0.3 0.4",
        rgb2="0.1 0.2 0.3",
        markrgb="0.8 0.8 0.8",
        width="300",
        height="300",
    )
    _sub(
        asset,
        "material",
        name="groundplane",
        texture="groundplane",
        texuniform="true",
        texrepeat="5 5",
        reflectance="0.2",
    )
    world = _sub(root, "worldbody")
    _sub(world, "light", pos="0 0 1.5", dir="0 0 -1", directional="true")
    _sub(
        world,
        "geom",
        name="floor",
        type="plane",
        size="0 0 0.05",
        pos=_vec((0.0, 0.0, FLOOR_Z)),
        material="groundplane",
        contype="0",
        conaffinity="0",
    )
    _gantry(world)
    # Cameras framed on the robot: base plate (z = 0.03 m) down to the platform's lowest
    # (about -0.55 m) fill the picture; the gantry's feet and most of the floor are cut off.
    for name, pos in SCENE_CAMERAS.items():
        xyaxes = _vec(_look_at(pos, CAMERA_TARGET))
        _sub(world, "camera", name=name, pos=_vec(pos), xyaxes=xyaxes, fovy=_fmt(CAMERA_FOVY))
    # From below: a camera above the base sees only the base plate.
    _sub(world, "camera", name="bottom", pos="0 -0.42 -0.62", xyaxes="-1 0 0 0 0.568 -0.823")
    return _to_text(root)


# --- model files ---------------------------------------------------------------------------------

#: Committed model files, relative to the models directory: file name -> (kind, variant).
MODEL_FILES = {
    "delta.xml": ("robot", "distributed"),
    "delta_lumped.xml": ("robot", "lumped"),
    "scene.xml": ("scene", "delta.xml"),
    "scene_lumped.xml": ("scene", "delta_lumped.xml"),
}


def generated_files(geometry: DeltaGeometry | None = None) -> dict[str, str]:
    """File name -> XML text of every committed model file, freshly generated."""
    out = {}
    for name, (kind, arg) in MODEL_FILES.items():
        out[name] = robot_xml(geometry, arg) if kind == "robot" else scene_xml(arg)
    return out


def models_dir() -> Path:
    """The directory holding the model files: the repository's ``models/``.

    Falls back to a per-user cache written from the generator when the package is installed
    without the repository (e.g. from a wheel).
    """
    repo = Path(__file__).resolve().parents[2] / "models"
    if (repo / "scene.xml").is_file():
        return repo
    return generated_models_dir(DeltaGeometry())


def _cache_root() -> Path:
    """The per-user model cache (`delta_arc._cache`: mode 0700, no shared fallback)."""
    from delta_arc._cache import user_cache_dir

    return user_cache_dir("models")


def generated_models_dir(geometry: DeltaGeometry) -> Path:
    """A directory with every model file of ``geometry``, generated once and cached by content.

    The directory name is a digest of the generated XML, so another geometry (or another
    version of the generator) gets its own; it is written atomically (a temporary directory
    renamed into place), so concurrent runs never see a half-written model.
    """
    files = generated_files(geometry)
    digest = hashlib.sha256("".join(f"{k}\n{t}" for k, t in sorted(files.items())).encode())
    target = _cache_root() / digest.hexdigest()[:20]
    if all((target / name).is_file() for name in files):
        if _cached_files_match(target, files):
            return target
        stale = target.with_name(f".stale-{target.name}-{os.getpid()}")  # edited: regenerate
        try:
            target.rename(stale)
            shutil.rmtree(stale, ignore_errors=True)
        except OSError:
            pass
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=target.parent))
    for name, text in files.items():
        (tmp / name).write_text(text)
    try:
        tmp.rename(target)
    except OSError:  # another process won the race: its files are the same
        shutil.rmtree(tmp, ignore_errors=True)
    return target


def _cached_files_match(target: Path, files: dict[str, str]) -> bool:
    """Whether each cached file still has the digest of the text the generator gives."""
    for name, text in files.items():
        try:
            data = (target / name).read_bytes()
        except OSError:
            return False
        if hashlib.sha256(data).digest() != hashlib.sha256(text.encode()).digest():
            return False
    return True


def write_models(directory: Path, geometry: DeltaGeometry | None = None) -> list[Path]:
    """Writes every model file into ``directory``; returns the paths written."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in generated_files(geometry).items():
        path = directory / name
        path.write_text(text)
        paths.append(path)
    return paths


def model_path(
    variant: str = "distributed", scene: bool = True, geometry: DeltaGeometry | None = None
) -> Path:
    """Path of a model file: the committed one for the paper's robot, else generated.

    Args:
        variant: ``"distributed"`` or ``"lumped"``.
        scene: The scene (floor, lights, cameras) rather than the bare robot.
        geometry: The robot; another than the paper's is generated on the fly and cached by
            content (`generated_models_dir`).
    """
    v.one_of("variant", variant, VARIANTS)
    suffix = "" if variant == "distributed" else "_lumped"
    name = ("scene" if scene else "delta") + suffix + ".xml"
    if geometry is None or geometry == DeltaGeometry():
        return models_dir() / name
    return generated_models_dir(geometry) / name


def plant_variant(plant: str) -> str:
    """The model variant a ``run.plant`` simulates: distributed for ``mujoco``, else lumped."""
    return "distributed" if plant == "mujoco" else "lumped"


def run_geometry(meta: dict) -> DeltaGeometry | None:
    """The robot of a run from its metadata's scenario ``[geometry]``; None for the paper's."""
    section = (meta.get("scenario") or {}).get("geometry")
    if not section:
        return None
    mass = (meta.get("scenario") or {}).get("uncertainty", {}).get("platform_mass", 0.3)
    return DeltaGeometry(**section, mo=mass)


def run_scene(meta: dict) -> Path:
    """The scene a run was simulated on, from its log's metadata.

    The plant's own file when the run names one that exists (for a robot's MJCF, the scene
    beside it that includes it, ``NAME_scene.xml``, where there is one: its floor, lights and
    cameras), else the scene of the run's variant and ``[geometry]`` (generated for a Delta
    other than the paper's).
    """
    named = meta.get("model_path")
    if named and Path(named).is_file():
        path = Path(named)
        scene = path.with_name(f"{path.stem}_scene.xml")
        return scene if scene.is_file() else path
    return model_path(meta.get("variant", "distributed"), geometry=run_geometry(meta))


def run_constraint_settings(meta: dict) -> str:
    """The loop settings a run's plant loaded its model with (`loading.CONSTRAINT_SETTINGS`).

    A robot from an MJCF: its ``[robot] constraint_settings`` (default ``"tuned"``); the Delta:
    ``"as-written"`` (its files carry the project's settings).
    """
    robot = (meta.get("scenario") or {}).get("robot") or {}
    if not robot.get("mjcf"):
        return "as-written"
    return str(robot.get("constraint_settings") or "tuned")


def run_model(meta: dict, path: str | Path | None = None):
    """``(model, path)``: the compiled scene of a run, through the project's one loader.

    Args:
        meta: The run's metadata (`RunLog.meta`, or ``scenario`` and ``variant`` before it runs).
        path: A scene to use instead of the run's (`run_scene`).

    Raises:
        ModelError: If MuJoCo cannot load it.
    """
    path = Path(path) if path is not None else run_scene(meta)
    return loading.load_model(path, run_constraint_settings(meta)), path
