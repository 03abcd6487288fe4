"""The one loader of robot models: MuJoCo's compiled model with the loop constraints' settings.

MuJoCo's ``<equality><connect>`` loops are soft. With MuJoCo's defaults (``solref="0.02 1"``,
``solimp="0.9 0.95 0.001"``) a closed chain's active-joint accelerations are several percent off
the rigid chain; this project's tuning rule (measured on the Delta, scripts/tune_plant.py, and
checked on every shipped robot with ``delta-arc check-model``) brings them within 1e-3:

- every connect gets ``solref = DEFAULT_SOLREF`` and ``solimp = DEFAULT_SOLIMP`` (impedance at
  MuJoCo's cap; MuJoCo raises the time constant to two timesteps where the model's is larger);
- ``body_invweight0`` is multiplied by ``DEFAULT_INVWEIGHT_SCALE``: MuJoCo's regularisation of a
  constraint is ``R = (1 - d) / d * invweight0`` of its bodies, and MJCF cannot set the weights,
  so the factor travels in the file as the custom numeric ``INVWEIGHT_SCALE_NUMERIC``.

`load_model` is what every plant, viewer and renderer calls, so none of them sees the untuned
physics by accident: ``"tuned"`` applies the rule, ``"as-written"`` keeps the file's own connect
settings (and applies the file's factor where it carries one: the project's Delta files and the
files written by `write_tuned` are tuned as written).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from delta_arc.errors import ConfigError, ModelError

#: Connect settings of the tuning rule (the Delta's, scripts/tune_plant.py).
DEFAULT_SOLREF = (0.001, 1.0)
#: The loops run at |violation| << width, where the impedance is dmin: both at MuJoCo's cap
#: (mjMAXIMP = 0.9999; larger values are clamped to it).
DEFAULT_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Factor on ``body_invweight0`` applied after loading (MJCF cannot set it). With d capped at
#: 0.9999 the loops still yield by ~5e-3 of the rigid accelerations without it; R is linear in it.
DEFAULT_INVWEIGHT_SCALE = 0.1
#: Name of the ``<custom><numeric>`` that carries the factor in a model file.
INVWEIGHT_SCALE_NUMERIC = "delta_arc_invweight0_scale"
#: What ``constraint_settings`` may be.
CONSTRAINT_SETTINGS = ("tuned", "as-written")


def check_settings(constraint_settings: str) -> str:
    """``constraint_settings`` if it is one of `CONSTRAINT_SETTINGS`.

    Raises:
        ConfigError: Otherwise.
    """
    if constraint_settings not in CONSTRAINT_SETTINGS:
        raise ConfigError(
            "constraint_settings", constraint_settings, " or ".join(map(repr, CONSTRAINT_SETTINGS))
        )
    return constraint_settings


def file_invweight_scale(model) -> float | None:
    """The factor the model file carries (`INVWEIGHT_SCALE_NUMERIC`), or None."""
    import mujoco

    idx = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, INVWEIGHT_SCALE_NUMERIC)
    if idx < 0:
        return None
    return float(model.numeric_data[model.numeric_adr[idx]])


def connect_ids(model) -> np.ndarray:
    """Ids of the model's ``<connect>`` equality constraints."""
    import mujoco

    return np.flatnonzero(model.eq_type == int(mujoco.mjtEq.mjEQ_CONNECT))


def apply_constraint_settings(model, constraint_settings: str = "tuned") -> float:
    """Applies the settings to a freshly compiled model in place; returns the invweight factor.

    Call it once per compiled model: the factor multiplies ``body_invweight0``.
    """
    check_settings(constraint_settings)
    if constraint_settings == "tuned":
        return set_connect_settings(model, DEFAULT_SOLREF, DEFAULT_SOLIMP, DEFAULT_INVWEIGHT_SCALE)
    scale = file_invweight_scale(model)
    if scale is None:
        return 1.0
    model.body_invweight0[:] *= scale
    return scale


def set_connect_settings(model, solref, solimp, invweight_scale: float) -> float:
    """Gives every connect ``solref`` / ``solimp`` and scales ``body_invweight0``, in place.

    Args:
        model: A freshly compiled ``MjModel`` (its invweight0 not yet scaled).
        solref: (timeconst [s], dampratio).
        solimp: (dmin, dmax, width [m], midpoint, power).
        invweight_scale: The factor on ``body_invweight0``.

    Returns:
        ``invweight_scale``.
    """
    ids = connect_ids(model)
    model.eq_solref[ids] = solref
    model.eq_solimp[ids] = solimp
    model.body_invweight0[:] *= invweight_scale
    return float(invweight_scale)


def compile_model(path: str | Path):
    """``mujoco.MjModel`` of a file, or a `ModelError` with MuJoCo's message."""
    import mujoco

    path = Path(path)
    if not path.is_file():
        raise ModelError(path, "no such file")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except (ValueError, OSError) as exc:
        message = " ".join(str(exc).split())
        raise ModelError(path, f"MuJoCo cannot load it: {message}") from None


def load_model(path: str | Path, constraint_settings: str = "tuned"):
    """The compiled model of an MJCF file with its loop constraints' settings applied.

    Args:
        path: The MJCF file (a robot or a scene that includes it).
        constraint_settings: ``"tuned"`` (the project's rule) or ``"as-written"``.

    Returns:
        The ``mujoco.MjModel``.

    Raises:
        ModelError: If MuJoCo cannot load the file (its message, on one line).
        ConfigError: For unknown ``constraint_settings``.
    """
    check_settings(constraint_settings)
    model = compile_model(path)
    apply_constraint_settings(model, constraint_settings)
    return model


def write_tuned(source: str | Path, target: str | Path) -> Path:
    """Writes ``source`` with the tuned settings into ``target`` (which must not exist).

    Every ``<connect>`` gets the rule's ``solref`` / ``solimp`` attributes, and the file carries
    the invweight0 factor as the custom numeric the project's loader applies, with a comment
    saying so. Everything else is kept as written.

    Raises:
        ModelError: If ``source`` cannot be parsed or has no connect.
        OutputError: If ``target`` exists.
    """
    from delta_arc.errors import OutputError

    source, target = Path(source), Path(target)
    if target.exists():
        raise OutputError(target, "exists", "choose a new file name or remove it first")
    try:
        tree = ET.parse(source, ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    except (ET.ParseError, OSError) as exc:
        raise ModelError(source, f"cannot read it as XML: {exc}") from None
    root = tree.getroot()
    connects = root.findall("./equality/connect")
    if not connects:
        raise ModelError(source, "no <equality><connect> to tune")
    solref = " ".join(f"{x:g}" for x in DEFAULT_SOLREF)
    solimp = " ".join(f"{x:g}" for x in DEFAULT_SOLIMP)
    for element in connects:
        element.set("solref", solref)
        element.set("solimp", solimp)
    custom = root.find("custom")
    if custom is None:
        custom = ET.Element("custom")
        root.insert(0, custom)
    for numeric in custom.findall("numeric"):
        if numeric.get("name") == INVWEIGHT_SCALE_NUMERIC:
            custom.remove(numeric)
    custom.append(
        ET.Comment(
            f" {INVWEIGHT_SCALE_NUMERIC}: factor on MuJoCo's body_invweight0 that delta_arc's"
            " model loader applies after compiling (MJCF cannot set it); it scales the"
            " regularisation of the <connect> loops. Plain MuJoCo ignores it. "
        )
    )
    ET.SubElement(
        custom, "numeric", name=INVWEIGHT_SCALE_NUMERIC, data=f"{DEFAULT_INVWEIGHT_SCALE:g}"
    )
    ET.indent(tree)
    target.parent.mkdir(parents=True, exist_ok=True)
    tree.write(target, encoding="unicode")
    return target
