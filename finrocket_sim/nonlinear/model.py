"""Build the MuJoCo rig from a preset: models/rocket_gimbal.xml (the checkout's, or its copy
in the package: `finrocket_sim.core.shipped`) edited through MjSpec.

Two configurations (see models/README.md):

- ``ideal``: the conditions under which the paper's linear model should hold exactly to
  first order. MuJoCo refuses massless moving bodies, so the three gimbal hinges sit in
  the rocket body itself (the rings stay as static visuals), the CM is on the pivot, the
  fins have no bodies: their deflection enters the aerodynamics as the commanded angle
  (dummy actuators with zero gear carry the command in ``ctrl``). No friction, limits,
  armature or damping; linear lift; no fin drag, no cross-flow part of the axial drag,
  no viscous cross-flow; perfect IMU.
- ``rig``: ring bodies with inertia, bearing friction (static via ``frictionloss``, the
  Stribeck drop and viscous damping), pitch/yaw travel limits, fins on hinges driven by
  position servos, stall table, fin drag, drag along the local flow, IMU saturation;
  the body's viscous cross-flow only where ``body.crossflow_cdc`` > 0 (0 in the paper
  preset: the paper's body slope already holds it, docs/fidelity.md). The servo's frame
  hold and deadband and the IMU's bias and delay act in the rig (`RigBatch`), not the model
  (finrocket_sim.nonlinear.imperfections).

Every number comes from the preset; the XML only gives the structure and names.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import glob
import os
from pathlib import Path

import mujoco
import numpy as np

from finrocket_sim.core.names import CONFIGS, FIN_NAMES, GIMBAL_JOINTS
from finrocket_sim.core.shipped import shipped
from finrocket_sim.nonlinear.engine_log import keep_engine_log_out_of_the_work_folder
from finrocket_sim.nonlinear.plugins import AERO_PLUGIN, STRIBECK_PLUGIN, load_plugins
from finrocket_sim.params.mass import FIN_SPAN_AXES, combine_parts, rocket_parts
from finrocket_sim.params.schema import Params

MODELS_DIR = shipped("models")  # models/ of the checkout, or its copy in the package
_AXIS_JOINT = {"x": "roll", "y": "pitch", "z": "yaw"}
_AXIS_VEC = {"x": [1.0, 0, 0], "y": [0, 1.0, 0], "z": [0, 0, 1.0]}
FIN_THICKNESS = 0.003  # m, visual only: assumed (3 mm plate)

keep_engine_log_out_of_the_work_folder()


def model_path(scene: bool = False) -> Path:
    """Path of the rig MJCF (or of the scene that includes it)."""
    path = MODELS_DIR / ("scene.xml" if scene else "rocket_gimbal.xml")
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: the models are the checkout's models/ folder, copied into "
            "the package by a build; reinstall finrocket-sim (`pip install .` or "
            "`pip install -e .` from a checkout)")
    return path


def _fmt(x: float) -> str:
    return repr(float(x))


def _fmt_list(xs) -> str:
    return " ".join(_fmt(x) for x in xs)


def aero_config(p: Params, config: str) -> dict[str, str]:
    """Config attributes of the aerodynamics plugin for a configuration."""
    f, b = p.fins, p.body
    ideal = config == "ideal"
    cfg = {
        "rho": _fmt(p.air.density),
        "wind_speed": _fmt(p.air.speed),
        "fin_area": _fmt(f.area),
        "fin_cla": _fmt(f.lift_slope),
        "fin_cd0": _fmt(0.0 if ideal else f.drag_cd0),
        "fin_k": _fmt(0.0 if ideal else f.induced_drag_k),
        "fin_x": _fmt(f.x_cp),
        "fin_r": _fmt(f.r_cp),
        "deflection": "ctrl" if ideal else "joint",
        "body_x_nose": _fmt(b.x_nose),
        "body_length": _fmt(b.length),
        "body_width": _fmt(b.width),
        "body_nstrips": str(b.n_strips),
        "body_cla": _fmt(b.lift_slope),
        "body_cdc": _fmt(0.0 if ideal else b.crossflow_cdc),
        "body_cd0": _fmt(b.axial_cd0),
        "body_axial_area": _fmt(b.axial_area),
        "drag_mode": "axial" if ideal else "flow",
    }
    if not ideal and f.stall_alpha:
        cfg["fin_alpha"] = _fmt_list(f.stall_alpha)
        cfg["fin_cl"] = _fmt_list(f.stall_cl)
    return cfg


def build_spec(p: Params, config: str = "ideal", *, aero: bool = True,
               scene: bool = False, free_cm: bool = False,
               dry_friction: bool = True) -> mujoco.MjSpec:
    """The rig as an MjSpec with every number taken from `p`.

    config: ``ideal`` or ``rig``; aero: False builds the same model without the
    aerodynamics plugin (for the bare-engine benchmark and energy checks); scene: include
    the tunnel, lights and cameras (for rendering); free_cm: three slide joints (x, y, z
    of the body axes) let the rocket's CM move and gravity is switched off, so that
    the linearization can measure rdd = F_aero/m as the paper's rdd rows define it;
    dry_friction: False leaves out the bearings' static and Stribeck friction in ``rig``
    (viscous damping stays).
    """
    if config not in CONFIGS:
        raise ValueError(f"config must be one of {CONFIGS}, got {config!r}")
    load_plugins()
    path = model_path(scene)
    spec = _parsed(str(path), path.stat().st_mtime_ns).copy()
    spec.option.timestep = p.simulation.timestep
    # Nothing can touch (every geom has contype and conaffinity 0) and the few constraints
    # (bearing friction, joint limits) meet in one chain of bodies: collision detection
    # and constraint islands are skipped, 19 % of a step, the same bits (tests/nonlinear).
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(
        mujoco.mjtDisableBit.mjDSBL_ISLAND)
    spec.option.integrator = {
        "RK4": mujoco.mjtIntegrator.mjINT_RK4,
        "Euler": mujoco.mjtIntegrator.mjINT_EULER,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }[p.simulation.integrator]
    _set_geometry(spec, p)
    _set_hinge_order(spec, p.gimbal.euler_order)
    if config == "ideal":
        _make_ideal(spec, p)
    else:
        _make_rig(spec, p, dry_friction=dry_friction)
    if free_cm:
        _free_cm(spec)
    if aero:
        spec.activate_plugin(AERO_PLUGIN)
        plugin = spec.add_plugin(name="aero", plugin_name=AERO_PLUGIN, active=True)
        plugin.config = aero_config(p, config)
        spec.body("rocket").plugin = plugin
    njnt = (3 if config == "ideal" else 7) + (3 if free_cm else 0)
    spec.add_key(name="trim", qpos=[0.0] * njnt, ctrl=[0.0] * 4)
    return spec


@functools.lru_cache(maxsize=4)
def _parsed(path: str, mtime_ns: int) -> mujoco.MjSpec:
    """The model file parsed, without its keyframes (sized for the rig; `build_spec` adds
    the one of its configuration), once per file version: a copy costs a tenth of parsing
    the file again (0.05 against 0.5 ms), which a sweep paid once per run."""
    del mtime_ns  # the cache's key: a file edited since is parsed again
    spec = mujoco.MjSpec.from_file(path)
    for key in list(spec.keys):
        spec.delete(key)
    return spec


def build_model(p: Params, config: str = "ideal", *, aero: bool = True,
                scene: bool = False, free_cm: bool = False,
                dry_friction: bool = True) -> mujoco.MjModel:
    """Compile `build_spec` (with its ``trim`` keyframe: zero angles, fins neutral)."""
    return build_spec(p, config, aero=aero, scene=scene, free_cm=free_cm,
                      dry_friction=dry_friction).compile()


def model_xml(p: Params, config: str = "ideal", *, scene: bool = False) -> str:
    """Complete MJCF of `build_model` (plugins declared, every number filled in).

    Numbers are written with 17 significant digits, so that the text loads (after
    `load_plugins`) into the same model: the same inputs simulate bit for bit. MuJoCo's XML
    writer on its own keeps 6 digits, which moves a 1 s rig run by about 1e-6 rad.
    """
    spec = build_spec(p, config, scene=scene)
    spec.compile()  # refuse a model that does not compile before writing it
    with _full_xml_precision():
        return spec.to_xml()


_DOUBLE_DIGITS = 17  # significant digits that identify every double


@contextlib.contextmanager
def _full_xml_precision():
    """MuJoCo's XML writer at `_DOUBLE_DIGITS` digits within the block (this thread only).

    MuJoCo 4 keeps the writer's precision in a thread-local setting that only its private
    ``_mjPRIVATE__set_xml_precision`` changes (its own tests use it to write full precision);
    the Python bindings do not expose it, so it is called through ctypes on the libmujoco
    that the bindings loaded. Without that library or symbol the writer keeps its default
    (`tests/nonlinear/test_model_xml.py` then fails on the bit-for-bit comparison).
    """
    lib = _libmujoco()
    setter = getattr(lib, "_mjPRIVATE__set_xml_precision", None) if lib else None
    getter = getattr(lib, "_mjPRIVATE__get_xml_precision", None) if lib else None
    if setter is None or getter is None:
        yield
        return
    previous = getter()
    setter(_DOUBLE_DIGITS)
    try:
        yield
    finally:
        setter(previous)


def _libmujoco() -> ctypes.CDLL | None:
    """The libmujoco of the imported mujoco package (already loaded: the same instance)."""
    here = os.path.dirname(os.path.abspath(mujoco.__file__))
    exact = os.path.join(here, f"libmujoco.so.{mujoco.__version__}")
    found = [exact] if os.path.isfile(exact) else sorted(glob.glob(os.path.join(here,
                                                                                "libmujoco*")))
    return ctypes.CDLL(found[0]) if found else None


def _no_profiler_clock() -> None:
    """Clear the engine's `mjcb_time`. `import mujoco` points it at the bindings' clock for
    the profiler timers (`MjData.timer`), which nothing here reads, and the engine calls it
    at every stage of every step: 15-23 % of a rig step (docs/model.md, section 7). The
    bindings' `set_mjcb_time(None)` leaves their clock in place, so the C global is cleared
    on the loaded libmujoco; without that library the clock stays (only slower)."""
    lib = _libmujoco()
    if lib is not None:
        ctypes.c_void_p.in_dll(lib, "mjcb_time").value = None


# every path to the engine imports this module: the clock is off in every process that
# steps it (sweep workers included)
_no_profiler_clock()


TRANSLATION_JOINTS = ("tx", "ty", "tz")


def _free_cm(spec: mujoco.MjSpec) -> None:
    """Slide joints along the rocket's body axes, after its hinges.

    Body axes, because the paper's forces (Eqs. 11-12, 36-37) are body-axis forces: a
    tunnel-frame measurement would pick up the axial drag tilted by the attitude, a
    first-order term (about 1 % of the normal-force slope here) that the paper's rdd rows
    do not contain.
    """
    rocket = spec.body("rocket")
    for name, axis in zip(TRANSLATION_JOINTS, ([1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]),
                          strict=True):
        rocket.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis,
                         limited=mujoco.mjtLimited.mjLIMITED_FALSE)
    spec.option.gravity = [0.0, 0.0, 0.0]


# ---------------------------------------------------------------------------------------
def _set_geometry(spec: mujoco.MjSpec, p: Params) -> None:
    """Tube, nose, race, fins and rings sized from the preset (visual geometry)."""
    b, f = p.body, p.fins
    r = b.width / 2
    tail = b.x_nose - b.length
    tube = spec.geom("tube")
    tube.fromto = [b.x_nose, 0, 0, tail, 0, 0]
    tube.size = [r, 0, 0]
    nose = spec.geom("nose")
    nose.pos = [b.x_nose, 0, 0]
    nose.size = [2.5 * r, r, r]
    race = spec.geom("roll_race")
    race.size = [p.parts.race_radius, 0, 0]
    for i, name in enumerate(FIN_NAMES):
        body = spec.body(f"{name}_body")
        body.pos = list(f.x_cp * np.array([1.0, 0, 0]) + f.r_cp * FIN_SPAN_AXES[i])
        g = spec.geom(name)
        g.size = [f.chord / 2, f.span / 2, FIN_THICKNESS / 2]
        g.pos = [-f.chord / 4, 0, 0]  # CP at quarter chord: the plate's centre is c/4 behind
    for ring, radius in (("outer_ring", p.gimbal.yaw_ring_radius),
                         ("inner_ring", p.gimbal.pitch_ring_radius)):
        pts = [(0, radius, 0), (0, 0, radius), (0, -radius, 0), (0, 0, -radius)]
        for k in range(4):
            spec.geom(f"{ring}_{k}").fromto = [*pts[k], *pts[(k + 1) % 4]]


def _set_hinge_order(spec: mujoco.MjSpec, order: str) -> None:
    """Outer ring, inner ring, rocket hinge axes from the Euler order (zyx = 3-2-1)."""
    joints = [spec.body("outer_ring").first_joint(), spec.body("inner_ring").first_joint(),
              spec.body("rocket").first_joint()]
    for k, j in enumerate(joints):
        j.name = f"_hinge{k}"
    for j, axis in zip(joints, order, strict=True):
        j.name = _AXIS_JOINT[axis]
        j.axis = _AXIS_VEC[axis]


def _rocket_inertial(body, parts) -> None:
    """Write mass, CM and full inertia of a set of parts into a body's inertial."""
    mass, cm, inertia = combine_parts(parts)
    body.explicitinertial = True
    body.mass = mass
    body.ipos = list(np.where(np.abs(cm) < 1e-14, 0.0, cm))
    if np.count_nonzero(inertia - np.diag(np.diag(inertia))) == 0:
        body.inertia = list(np.diag(inertia))  # the symmetric rocket: principal axes = body
        body.iquat = [1.0, 0, 0, 0]
    else:  # principal axes and moments
        moments, axes = np.linalg.eigh(inertia)
        if np.linalg.det(axes) < 0:
            axes[:, 0] *= -1
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, axes.flatten())
        body.inertia = list(moments)
        body.iquat = list(quat)


def _make_ideal(spec: mujoco.MjSpec, p: Params) -> None:
    rocket = spec.body("rocket")
    order = p.gimbal.euler_order
    for body in ("outer_ring", "inner_ring", "rocket"):
        spec.delete(spec.body(body).first_joint())
    for axis in order:  # three hinges in one body compose as R(order[0]) R(order[1]) ...
        rocket.add_joint(name=_AXIS_JOINT[axis], type=mujoco.mjtJoint.mjJNT_HINGE,
                         axis=_AXIS_VEC[axis], armature=0.0, frictionloss=0.0,
                         limited=mujoco.mjtLimited.mjLIMITED_FALSE)
    _rocket_inertial(rocket, rocket_parts(p))
    for name in FIN_NAMES:
        # keep a massless visual fin on the rocket, drop the moving fin body
        fin_body = spec.body(f"{name}_body")
        pos = np.array(fin_body.pos)
        quat = np.array(fin_body.quat)
        g = spec.geom(name)
        size, gpos, rgba = list(g.size), np.array(g.pos), list(g.rgba)
        spec.delete(spec.actuator(name))
        spec.delete(fin_body)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, quat)
        rocket.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=size,
                        pos=list(pos + rot.reshape(3, 3) @ gpos), quat=list(quat), rgba=rgba,
                        contype=0, conaffinity=0, group=1)
    for name in FIN_NAMES:
        act = spec.add_actuator(name=name, target="roll",
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gear = [0, 0, 0, 0, 0, 0]  # carries the command only; the plugin reads ctrl
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _make_rig(spec: mujoco.MjSpec, p: Params, *, dry_friction: bool = True) -> None:
    g, s, f = p.gimbal, p.servo, p.fins
    for body, mass, radius in (("outer_ring", g.yaw_ring_mass, g.yaw_ring_radius),
                               ("inner_ring", g.pitch_ring_mass, g.pitch_ring_radius)):
        b = spec.body(body)
        b.explicitinertial = True
        b.mass = mass
        b.ipos = [0, 0, 0]
        # thin ring around the roll axis: m R^2 about x, m R^2 / 2 about y and z
        b.inertia = [mass * radius**2, mass * radius**2 / 2, mass * radius**2 / 2]
    parts = rocket_parts(p)
    _rocket_inertial(spec.body("rocket"), [pt for pt in parts if not pt[0].startswith("fin")])
    for name in FIN_NAMES:
        fb = spec.body(f"{name}_body")
        fb.explicitinertial = True
        fb.mass = f.mass
        fb.ipos = [0, 0, 0]  # the fin's mass sits on its hinge, at the CP (as in the parts)
        fb.inertia = [f.mass * f.span**2 / 12, f.mass * f.chord**2 / 12,
                      f.mass * (f.chord**2 + f.span**2) / 12]
        j = spec.joint(name)
        j.range = [-s.deflection_range, s.deflection_range]
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.armature = s.armature
        act = spec.actuator(name)
        act.set_to_position(kp=s.kp, kv=s.kv)
        act.ctrlrange = [-s.deflection_range, s.deflection_range]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    for axis in GIMBAL_JOINTS:
        j = spec.joint(axis)
        br = getattr(g, axis)
        j.frictionloss = br.static if dry_friction else 0.0
        # a stiff, hard friction constraint: with the defaults a held joint creeps at about
        # half the Stribeck velocity, which the Stribeck drop then feeds (measured)
        j.solref_friction = [2 * p.simulation.timestep, 1.0]
        j.solimp_friction = [0.9999, 0.9999, 0.001, 0.5, 2.0]
        j.damping = [br.damping, 0.0, 0.0]  # linear term only (MuJoCo 4: polynomial)
        if axis == "roll":
            j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        else:
            lim = g.pitch_limit if axis == "pitch" else g.yaw_limit
            j.range = [-lim, lim]
            j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    spec.sensor("imu_gyro").cutoff = p.imu.gyro_range
    if not dry_friction:
        return
    # the Stribeck instance needs no body (the rocket body holds the aero instance)
    spec.activate_plugin(STRIBECK_PLUGIN)
    stribeck = spec.add_plugin(name="stribeck", plugin_name=STRIBECK_PLUGIN, active=True)
    stribeck.config = {
        "joints": " ".join(GIMBAL_JOINTS),
        "static": _fmt_list(getattr(g, a).static for a in GIMBAL_JOINTS),
        "coulomb": _fmt_list(getattr(g, a).coulomb for a in GIMBAL_JOINTS),
        "stribeck_velocity": _fmt_list(getattr(g, a).stribeck_velocity for a in GIMBAL_JOINTS),
    }
