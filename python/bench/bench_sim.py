"""Benchmark (not a test): the softtouch simulator against MuJoCo on the same arm, side by side.

    pip install "softtouch[bench]"        # pin, mujoco
    python python/bench/bench_sim.py [--repeats 7] [--xml arm3.xml]

The MuJoCo model is built here from the same files as softtouch's sim: ``urdf/arm3.urdf``
(links, inertials, joint origins and axes, ``<dynamics damping friction>``, the tool sphere)
plus ``urdf/arm3.drive.toml`` (rotors, torsion springs, current loops), and the concrete
plate of softtouch's paper placement. What it contains (softtouch's sim in brackets):

- the three links as bodies with URDF inertials; fixed joints weld the tool (lumped);
- per joint a rotor: a body on the parent link turning about the same axis with a hinge in
  link-side units (``θ_M / R_g``), armature ``J_M R_g²`` and damping ``D_M R_g²``
  [rotor angle, ``J_M``, ``D_M`` on the motor side: the same dynamics, scaled by ``R_g``];
  the rotor body itself has a negligible mass (1e-6 kg), as in softtouch where the rotor is
  a 1-DOF inertia without gyroscopic coupling;
- the torsion spring: a fixed tendon ``θ_M/R_g − θ_L`` with stiffness ``K_S`` and damping
  ``D_S`` [the same law];
- the current loop: a ``filterexact`` actuator on the rotor, time constant ``1/ω_c``, gear
  ``R_g K_T``, control range ``±current_limit`` [the same exact first-order lag];
- link damping ``D_L`` as joint damping (implicit in MuJoCo's Euler) [explicit]; Coulomb
  friction ``F_c`` as ``frictionloss`` (a constraint MuJoCo's solver handles) [a smooth
  ``F_c tanh(ω/ω_s)`` torque];
- the plate: a body of mass ``m_p`` on a slide joint along the plate normal with stiffness
  ``K_m`` and damping ``D_m``, gravity compensated [the same, softtouch's plate has no
  gravity]; the tool sphere (radius from the URDF) against the plate's face: one
  frictionless contact (``condim=1``), the only geom pair that collides;
- the contact law differs: MuJoCo's is its soft constraint (``solref``/``solimp``), set
  here to the preset's contact frequency and damping ratio (``ω = sqrt(K_c A)``,
  ``ζ = D_c A / (2ω)``, ``A`` the inverse effective mass of tip and plate along the normal
  at the touch pose) [an explicit penalty ``K_c δ + D_c δ̇``];
- same time step (5e-4 s), gravity, start pose at static equilibrium (rotors wound up by
  ``c(q)/K_S``, currents at the holding value).

Not in the MuJoCo model: softtouch's sensors (encoder quantisation, current noise, delay),
its controller and the holding brakes. For the 10 s touch MuJoCo replays softtouch's
current commands of the same scenario (``mujoco.rollout``: the loop in C, no Python per
step), so the elbow moves into the plate and stays in contact; softtouch's time is its whole
scenario run (``softtouch.run_config``: physics, sensors, the controller at 1 kHz, metrics
and the records as numpy arrays), so the comparison favours MuJoCo. softtouch is timed with
each of its link integrators: ``links = "rapier"`` (the default, the reference) and
``links = "reduced"`` (the core's CRBA/RNEA in joint coordinates, crates/sim/src/reduced.rs).

Before timing it checks that the two arms have the same free dynamics: the mass matrix of
the link joints and the gravity torques at three poses (softtouch's ``Arm`` is the core's
CRBA/RNEA on the same URDF, which tests/physics.rs checks against the rapier multibody).

Timings are medians of ``--repeats`` interleaved rounds (softtouch, MuJoCo, softtouch, ...)
in this one process; the ratio is softtouch / MuJoCo (below 1: softtouch faster).
"""

import argparse
import math
import statistics
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

import softtouch

try:
    import tomllib
except ImportError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

try:
    import mujoco
    from mujoco import rollout
except ImportError:
    sys.exit('bench_sim.py needs MuJoCo: pip install "softtouch[bench]" (or pip install mujoco)')

DT = 5e-4
CONTROL_DT = 1e-3
START_POSE = np.array([0.0, 0.0, 0.3])
TOUCH_POSE = np.array([0.0, 0.0, 0.3 - 0.25 * 3.3])
TOUCH_JOINT = 2
# The concrete preset (crates/sim/src/environment.rs).
CONCRETE = dict(contact_stiffness=5e5, contact_damping=300.0, plate_mass=5.0,
                mount_stiffness=3e5, mount_damping=800.0)
ROTOR_MASS = 1e-6


def _vec(s, n=3):
    v = [float(x) for x in s.split()]
    assert len(v) == n, s
    return v


def _f(x):
    return " ".join(f"{v:.17g}" for v in np.ravel(x))


def _rpy_quat(rpy):
    # URDF rpy: R = Rz(y) Ry(p) Rx(r); MuJoCo quat w x y z.
    r, p, y = rpy
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def _rpy_matrix(rpy):
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def mjcf(urdf: Path, drive: Path, plate=None) -> str:
    """The MJCF of the arm (and the plate: ``(point, normal, solref)`` or None)."""
    robot = ET.parse(urdf).getroot()
    drives = tomllib.loads(drive.read_text())
    links = {l.get("name"): l for l in robot.findall("link")}
    joints = robot.findall("joint")
    children = {}
    for j in joints:
        children.setdefault(j.find("parent").get("link"), []).append(j)
    root = next(n for n in links if all(j.find("child").get("link") != n for j in joints))
    actuators, tendons = [], []

    def inertial(link):
        i = link.find("inertial")
        if i is None:
            return ""
        o = i.find("origin")
        xyz = _vec(o.get("xyz", "0 0 0")) if o is not None else [0, 0, 0]
        rpy = _vec(o.get("rpy", "0 0 0")) if o is not None else [0, 0, 0]
        m = float(i.find("mass").get("value"))
        t = i.find("inertia")
        g = lambda k: float(t.get(k, "0"))
        ii = np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")],
                       [g("ixz"), g("iyz"), g("izz")]])
        r = _rpy_matrix(rpy)
        ib = r @ ii @ r.T  # in the link frame, as softtouch's loader turns it
        full = [ib[0, 0], ib[1, 1], ib[2, 2], ib[0, 1], ib[0, 2], ib[1, 2]]
        return f'<inertial pos="{_f(xyz)}" mass="{m!r}" fullinertia="{_f(full)}"/>'

    def geoms(link):
        out = []
        for c in link.findall("collision"):
            s = c.find("geometry/sphere")
            if s is None:
                continue
            o = c.find("origin")
            xyz = _vec(o.get("xyz", "0 0 0")) if o is not None else [0, 0, 0]
            out.append(f'<geom name="tip" type="sphere" size="{s.get("radius")}" pos="{_f(xyz)}" '
                       'contype="1" conaffinity="0" condim="1" mass="0"/>')
        return "".join(out)

    def body(link_name, depth):
        xml = [inertial(links[link_name]), geoms(links[link_name])]
        for j in children.get(link_name, []):
            child = j.find("child").get("link")
            o = j.find("origin")
            xyz = _vec(o.get("xyz", "0 0 0")) if o is not None else [0, 0, 0]
            rpy = _vec(o.get("rpy", "0 0 0")) if o is not None else [0, 0, 0]
            frame = f'pos="{_f(xyz)}" quat="{_f(_rpy_quat(rpy))}"'
            if j.get("type") == "fixed":
                xml.append(f'<body name="{child}" {frame}>{body(child, depth + 1)}</body>')
                continue
            name = j.get("name")
            axis = _vec(j.find("axis").get("xyz"))
            dyn = j.find("dynamics")
            damping = float(dyn.get("damping", "0")) if dyn is not None else 0.0
            friction = float(dyn.get("friction", "0")) if dyn is not None else 0.0
            d = drives["joints"][name]
            r = d["gear_ratio"]
            # The rotor: on the parent link, about the joint axis, link-side units.
            xml.append(
                f'<body name="{name}_rotor" {frame}>'
                f'<inertial pos="0 0 0" mass="{ROTOR_MASS}" diaginertia="{ROTOR_MASS} {ROTOR_MASS} {ROTOR_MASS}"/>'
                f'<joint name="{name}_rotor" type="hinge" axis="{_f(axis)}" '
                f'armature="{d["rotor_inertia"] * r * r!r}" damping="{d["motor_damping"] * r * r!r}"/>'
                "</body>")
            # Tendons and actuators in joint order (before the recursion into the child).
            tendons.append(
                f'<fixed name="{name}_spring" stiffness="{d["stiffness"]!r}" '
                f'damping="{d["torsion_damping"]!r}" springlength="0">'
                f'<joint joint="{name}_rotor" coef="1"/><joint joint="{name}" coef="-1"/></fixed>')
            tau = 1.0 / (2 * math.pi * d.get("current_bandwidth_hz", 500.0))
            lim = d["current_limit"]
            actuators.append(
                f'<general name="{name}_current" joint="{name}_rotor" dyntype="filterexact" '
                f'dynprm="{tau!r}" gear="{r * d["torque_constant"]!r}" ctrlrange="{-lim!r} {lim!r}" '
                'ctrllimited="true"/>')
            xml.append(
                f'<body name="{child}" {frame}>'
                f'<joint name="{name}" type="hinge" axis="{_f(axis)}" damping="{damping!r}" '
                f'frictionloss="{friction!r}"/>'
                f"{body(child, depth + 1)}</body>")
        return "".join(xml)

    plate_xml = ""
    if plate is not None:
        point, normal, solref, p = plate
        # A frame whose z axis is the outward normal; the box's face at the surface point.
        z = normal / np.linalg.norm(normal)
        x = np.cross([0.0, 1.0, 0.0], z)
        if np.linalg.norm(x) < 1e-6:
            x = np.cross([1.0, 0.0, 0.0], z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        half = 0.01
        plate_xml = (
            f'<body name="plate" pos="{_f(point)}" xyaxes="{_f(np.r_[x, y])}" gravcomp="1">'
            f'<joint name="plate" type="slide" axis="0 0 1" stiffness="{p["mount_stiffness"]!r}" '
            f'damping="{p["mount_damping"]!r}"/>'
            f'<geom name="plate" type="box" size="0.1 0.1 {half}" pos="0 0 {-half}" '
            f'mass="{p["plate_mass"]!r}" contype="0" conaffinity="1" condim="1" '
            f'solref="{_f(solref)}" solimp="0.95 0.95 0.001"/>'
            "</body>")
    return (
        '<mujoco model="arm3">'
        '<compiler angle="radian" autolimits="true"/>'
        f'<option timestep="{DT}" gravity="0 0 -9.81" integrator="Euler"/>'
        f'<worldbody><body name="{root}">{body(root, 0)}</body>{plate_xml}</worldbody>'
        f'<tendon>{"".join(tendons)}</tendon><actuator>{"".join(actuators)}</actuator>'
        "</mujoco>")


class MjArm:
    """The MuJoCo model with the indices of the link and rotor joints."""

    def __init__(self, xml: str):
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        jid = lambda n: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n)
        names = [f"joint{i + 1}" for i in range(3)]
        self.link_dof = [self.model.jnt_dofadr[jid(n)] for n in names]
        self.link_qpos = [self.model.jnt_qposadr[jid(n)] for n in names]
        self.rotor_qpos = [self.model.jnt_qposadr[jid(n + "_rotor")] for n in names]
        self.tip = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "tip")

    def set_links(self, q):
        self.data.qpos[:] = 0
        self.data.qvel[:] = 0
        self.data.qpos[self.link_qpos] = q
        self.data.qpos[self.rotor_qpos] = q
        mujoco.mj_forward(self.model, self.data)

    def mass_matrix(self, q):
        self.set_links(q)
        m = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, m)
        return m[np.ix_(self.link_dof, self.link_dof)]

    def gravity(self, q):
        # qfrc_bias at rest is the gravity force the joints must hold (springs at rest).
        self.set_links(q)
        return self.data.qfrc_bias[self.link_dof].copy()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--xml", help="also write the MuJoCo model there")
    args = ap.parse_args()
    urdf, drive = softtouch.urdf_path(), softtouch.drive_path()
    arm = softtouch.Arm.from_urdf(urdf, drive)

    # 1. The free arms agree (no plate).
    free = MjArm(mjcf(urdf, drive))
    worst_m = worst_g = 0.0
    for q in (START_POSE, TOUCH_POSE, np.array([0.4, -0.3, 0.9])):
        m_st, m_mj = arm.mass_matrix(q), free.mass_matrix(q)
        g_st, g_mj = arm.gravity(q), free.gravity(q)
        worst_m = max(worst_m, np.abs(m_st - m_mj).max() / np.abs(m_st).max())
        worst_g = max(worst_g, np.abs(g_st - g_mj).max() / max(np.abs(g_st).max(), 1.0))
    print(f"free dynamics, softtouch vs MuJoCo at 3 poses: mass matrix {worst_m:.1e} "
          f"(relative), gravity torque {worst_g:.1e} (relative)")
    if worst_m > 1e-4 or worst_g > 1e-4:
        sys.exit("the two models differ: not timing them")

    # 2. The plate where softtouch puts it (the paper's placement) and its contact.
    free.set_links(TOUCH_POSE)
    d = free.data
    c = d.geom_xpos[free.tip].copy()
    j3 = mujoco.mj_name2id(free.model, mujoco.mjtObj.mjOBJ_JOINT, "joint3")
    a, o = d.xaxis[j3].copy(), d.xanchor[j3].copy()
    n = np.cross(a, c - o)
    n /= np.linalg.norm(n)
    radius = free.model.geom_size[free.tip][0]
    point = c - radius * n
    jac = np.zeros((3, free.model.nv))
    mujoco.mj_jac(free.model, d, jac, None, c, free.model.geom_bodyid[free.tip])
    jn = n @ jac
    minv_jn = np.zeros(free.model.nv)
    mujoco.mj_solveM(free.model, d, minv_jn.reshape(1, -1), jn.reshape(1, -1))
    inv_mass = jn @ minv_jn + 1.0 / CONCRETE["plate_mass"]
    w = math.sqrt(CONCRETE["contact_stiffness"] * inv_mass)
    zeta = CONCRETE["contact_damping"] * inv_mass / (2 * w)
    solref = [1.0 / (zeta * w), zeta]
    xml = mjcf(urdf, drive, (point, n, solref, CONCRETE))
    if args.xml:
        Path(args.xml).write_text(xml)
    mj = MjArm(xml)
    print(f"plate: contact frequency {w:.0f} rad/s, damping ratio {zeta:.2f} "
          f"(solref {solref[0] * 1e3:.2f} ms, {zeta:.2f})")

    # Start at rest in static equilibrium, as softtouch's sim.
    drives = tomllib.loads(drive.read_text())["joints"]
    ks = np.array([drives[f"joint{i + 1}"]["stiffness"] for i in range(3)])
    rk = np.array([drives[f"joint{i + 1}"]["gear_ratio"] * drives[f"joint{i + 1}"]["torque_constant"]
                   for i in range(3)])
    hold = mj.gravity(START_POSE)
    mj.data.qpos[mj.rotor_qpos] = START_POSE + hold / ks
    mj.data.act[:] = hold / rk
    mujoco.mj_forward(mj.model, mj.data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(mj.model, spec))
    mujoco.mj_getState(mj.model, mj.data, state0, spec)

    # 3. softtouch's 10 s touch (concrete, proposed) and its current commands.
    cfg = softtouch.default_config("concrete", "proposed")
    res = softtouch.run_config(cfg)
    steps = int(round(cfg["duration"] / DT))
    ctrl = np.repeat(res.current_command, int(round(CONTROL_DT / DT)), axis=0)[:steps]
    ctrl = ctrl[np.newaxis].copy()

    # MuJoCo replays them.
    rd = mujoco.MjData(mj.model)
    out_state, _ = rollout.rollout(mj.model, rd, state0[np.newaxis], ctrl)
    qpos_adr = 1 + np.array(mj.link_qpos)  # the state starts with time
    q_end_mj = out_state[0, -1, qpos_adr]
    q_end_st = res.link_angle[-1]
    print(f"replay: final link angles softtouch {np.round(q_end_st, 4)} rad, MuJoCo "
          f"{np.round(q_end_mj, 4)} rad; elbow within 1 mrad of the touch angle or past it "
          f"for {np.mean(out_state[0, :, qpos_adr[TOUCH_JOINT]] <= TOUCH_POSE[TOUCH_JOINT] + 1e-3):.0%} "
          "of the MuJoCo run")

    # 4. Timings, interleaved: softtouch with each link integrator, then MuJoCo.
    variants = [("rapier", cfg)]
    try:
        softtouch.load_config(dict(cfg, links="reduced"))
        variants.append(("reduced", dict(cfg, links="reduced")))
    except ValueError:
        print("(this softtouch build has no `links` option: rapier only)")

    # One physics step at rest: softtouch holding still in free space (approach speed
    # -1e-6 rad/s, the smallest sign the config takes: still for the sim), per physics step
    # from the difference of a 10 s and a 1 s run (the fixed set-up cancels; the 1 kHz
    # controller and the records stay in); MuJoCo rolling out the holding currents from
    # the static equilibrium.
    fr = MjArm(mjcf(urdf, drive))
    hold_f = fr.gravity(START_POSE)
    fr.data.qpos[fr.rotor_qpos] = START_POSE + hold_f / ks
    fr.data.act[:] = hold_f / rk
    mujoco.mj_forward(fr.model, fr.data)
    s_rest = np.zeros(mujoco.mj_stateSize(fr.model, spec))
    mujoco.mj_getState(fr.model, fr.data, s_rest, spec)
    n_rest = 20000
    c_rest = np.tile(hold_f / rk, (1, n_rest, 1))
    fd = mujoco.MjData(fr.model)

    def st_rest(c):
        rest = dict(c, env="none", approach_speed=-1e-6)
        t = time.perf_counter()
        softtouch.run_config(dict(rest, duration=1.0))
        t1 = time.perf_counter() - t
        t = time.perf_counter()
        softtouch.run_config(dict(rest, duration=10.0))
        return (time.perf_counter() - t - t1) / (9.0 / DT)

    def mj_rest():
        t = time.perf_counter()
        rollout.rollout(fr.model, fd, s_rest[np.newaxis], c_rest)
        return (time.perf_counter() - t) / n_rest

    def timed(f):
        t = time.perf_counter()
        f()
        return time.perf_counter() - t

    touch = {name: [] for name, _ in variants}
    rest = {name: [] for name, _ in variants}
    touch_mj, rest_mj = [], []
    for _ in range(args.repeats):
        for name, c in variants:
            touch[name].append(timed(lambda: softtouch.run_config(c)))
        touch_mj.append(timed(lambda: rollout.rollout(mj.model, rd, state0[np.newaxis], ctrl)))
        for name, c in variants:
            rest[name].append(st_rest(c))
        rest_mj.append(mj_rest())
    med = statistics.median
    print(f"softtouch {softtouch.__version__}, MuJoCo {mujoco.__version__}, "
          f"numpy {np.__version__}, Python {sys.version.split()[0]}; medians of {args.repeats} "
          "interleaved rounds")
    print(f"{'':36s} {'links':>8s} {'softtouch':>10s} {'MuJoCo':>10s} {'ratio':>7s}")
    for name, _ in variants:
        a, b = med(rest[name]), med(rest_mj)
        print(f"{'one physics step at rest (us)':36s} {name:>8s} {a * 1e6:10.2f} {b * 1e6:10.2f} "
              f"{a / b:7.2f}")
    for name, _ in variants:
        a, b = med(touch[name]), med(touch_mj)
        print(f"{'10 s touch, concrete (ms)':36s} {name:>8s} {a * 1e3:10.1f} {b * 1e3:10.1f} "
              f"{a / b:7.2f}")

if __name__ == "__main__":
    main()
