import numpy as np
import pytest

import softtouch

BREAKDOWN = {
    "mode", "hold", "fault", "tau_ext", "est_motor_angle", "est_motor_speed", "est_link_angle",
    "est_link_speed", "est_link_accel", "est_torsion", "est_shaft_torque", "est_load_torque",
    "w_int", "w_ffb", "w_pfb", "force_output", "brake", "speed_ref", "speed_p", "speed_i",
    "speed_state_feedback", "speed_feedforward", "saturated", "contact_stiffness", "contact_push",
}


def test_arm_controller_holds_at_rest():
    arm = softtouch.Arm.default()
    c = softtouch.Controller(arm)
    assert c.n_joints == 3 and c.dt == 1e-3 and c.modes == ["position"] * 3
    q = np.array([0.0, 0.0, 0.3])
    gear = np.array([d["gear_ratio"] for d in arm.drives])
    kt = np.array([d["torque_constant"] for d in arm.drives])
    theta_m = q * gear  # no torsion assumed
    c.reset(theta_m)
    hold = arm.gravity(q) / (gear * kt)
    cmd, info = c.step(theta_m, hold, q, np.zeros(3))
    assert cmd.shape == (3,) and cmd.dtype == np.float64 and np.all(np.isfinite(cmd))
    assert set(info) == BREAKDOWN
    assert info["mode"] == ["position"] * 3 and info["fault"] is None
    for k in BREAKDOWN - {"mode", "hold", "fault", "saturated"}:
        assert info[k].shape == (3,), k
    # The feed-forward carries gravity.
    np.testing.assert_allclose(info["speed_feedforward"][1:], arm.gravity(q)[1:], rtol=0.05)
    cmd2 = c.step_current(theta_m, hold, q)
    assert cmd2.shape == (3,)


def test_single_joint_switches_to_force_on_a_push():
    drive = softtouch.Controller.example_drive()
    c = softtouch.Controller.single_joint(drive, force_side="motor")
    assert c.n_joints == 1
    r = drive["gear_ratio"]
    kt = drive["torque_constant"]
    c.reset([0.0])
    # An external push growing to -30 N·m over 0.2 s (more than F_th = -15): the joint
    # winds up its spring; feeding the measured current it would need, the observer sees
    # the torque. (A step would look like a collision to the safety limits.)
    theta_l = 0.0
    modes = []
    for k in range(400):
        tau = -30.0 * min(k / 200.0, 1.0)
        theta_m = r * (theta_l + tau / drive["stiffness"])
        cmd, info = c.step([theta_m], [tau / (r * kt)], [theta_l], [0.0])
        modes.append(info["mode"][0])
        assert abs(cmd[0]) <= drive["current_limit"]
    assert "force" in modes
    assert info["tau_ext"][0] < -15.0


@pytest.mark.parametrize("estimator", ["reaction", "momentum"])
def test_single_joint_switches_with_either_estimator(estimator):
    # The growing push above, with eq. 5 (the default) or the momentum observer: both see
    # the torque and switch; the configuration reads back the estimator chosen.
    drive = softtouch.Controller.example_drive()
    c = softtouch.Controller.single_joint(drive, estimator=estimator, momentum_bandwidth=120.0)
    assert c.config()["estimator"] == estimator
    assert c.config()["momentum_bandwidth"] == 120.0
    r, kt = drive["gear_ratio"], drive["torque_constant"]
    c.reset([0.0])
    modes = []
    for k in range(400):
        tau = -30.0 * min(k / 200.0, 1.0)
        theta_m = r * tau / drive["stiffness"]
        cmd, info = c.step([theta_m], [tau / (r * kt)], [0.0], [0.0])
        modes.append(info["mode"][0])
        assert np.isfinite(cmd[0]) and abs(cmd[0]) <= drive["current_limit"]
    assert "force" in modes
    assert info["tau_ext"][0] < -15.0


def test_default_estimator_is_eq5():
    d = softtouch.Controller.default_config()
    assert d["estimator"] == "reaction" and d["momentum_bandwidth"] == 70.0


def test_single_joint_adaptive_law_pushes_with_its_stiffness_estimate():
    # The same growing push as above with the adaptive contact loop: it switches, reports
    # its stiffness estimate, and commands a push towards F_ref.
    drive = softtouch.Controller.example_drive()
    c = softtouch.Controller.single_joint(drive, force_law="adaptive")
    r, kt = drive["gear_ratio"], drive["torque_constant"]
    c.reset([0.0])
    theta_l = 0.0
    for k in range(400):
        tau = -30.0 * min(k / 200.0, 1.0)
        theta_m = r * (theta_l + tau / drive["stiffness"])
        cmd, info = c.step([theta_m], [tau / (r * kt)], [theta_l], [0.0])
        assert abs(cmd[0]) <= drive["current_limit"]
    assert info["mode"] == ["force"]
    assert 0.0 < info["contact_stiffness"][0] < drive["stiffness"]
    assert np.isfinite(info["contact_push"][0])


def test_nonfinite_measurement_faults_without_raising():
    c = softtouch.Controller.single_joint()
    c.reset([0.0])
    cmd, info = c.step([np.nan], [0.0], [0.0])
    assert cmd[0] == 0.0 and info["mode"] == ["fault"] and "non-finite" in info["fault"]
    assert c.fault is not None and c.modes == ["fault"]
    c.reset([0.0])
    assert c.fault is None


@pytest.mark.parametrize(
    "make, exc, message",
    [
        (lambda: softtouch.Controller(dt=-1.0), ValueError, "controller.dt: out of range (got -1.0)"),
        (lambda: softtouch.Controller(dt=float("nan")), ValueError, "controller.dt: not finite (got nan)"),
        (lambda: softtouch.Controller(force_gains={"k_fs2": -1.0}), ValueError, "controller.force.k_fs2: out of range (got -1.0)"),
        (lambda: softtouch.Controller(force_gains={"kfs2": 1.0}), ValueError, "controller.force.kfs2: unknown field `kfs2`, expected one of `k_fsp1`, `k_fsd1`, `k_fs2`, `k_fs3`"),
        (lambda: softtouch.Controller(force_side="left"), ValueError, "controller.force_side: unknown variant `left`, expected `motor` or `link`"),
        (lambda: softtouch.Controller(integrator_init="half"), ValueError, "integrator_init"),
        (lambda: softtouch.Controller(force_law="pid"), ValueError, "controller.force_law: unknown variant `pid`, expected `ipd` or `adaptive`"),
        (lambda: softtouch.Controller(force_law="adaptive", contact_bandwidth=0.0), ValueError, "contact.bandwidth"),
        (lambda: softtouch.Controller(estimator="kalman"), ValueError, "controller.estimator: unknown variant `kalman`, expected `reaction` or `momentum`"),
        (lambda: softtouch.Controller(estimator="momentum", momentum_bandwidth=0.0), ValueError, "controller.momentum_bandwidth: out of range (got 0.0)"),
        (lambda: softtouch.Controller(momentum_bandwidth=float("nan")), ValueError, "controller.momentum_bandwidth: not finite (got nan)"),
        (lambda: softtouch.Controller(force_joints=[True]), ValueError, "controller.force_joints: invalid length 1, expected an array of 3 elements (one per joint)"),
        (lambda: softtouch.Controller(switch_threshold=15.0), ValueError, "controller.switch_threshold: out of range (got [15.0, 15.0, 15.0])"),
        (lambda: softtouch.Controller(brake_duration=-0.1), ValueError, "controller.brake.duration: out of range (got -0.1)"),
        (lambda: softtouch.Controller(observer_bandwidth=0.0), ValueError, "controller.observer_bandwidth: out of range (got 0.0)"),
        (lambda: softtouch.Controller(speed_bandwidth=float("inf")), ValueError, "speed_bandwidth"),
        (lambda: softtouch.Controller.single_joint({"stiffness": -3.0}), ValueError, "drive.stiffness is out of range"),
        (lambda: softtouch.Controller.single_joint({"gear_ratio": float("nan")}), ValueError, "drive.gear_ratio is not finite"),
        (lambda: softtouch.Controller.single_joint({"stiffness": "stiff"}), ValueError, 'invalid type: string "stiff", expected f64 in `stiffness`'),
        (lambda: softtouch.Controller.single_joint(inertia=-1.0), ValueError, "decoupled.inertia"),
        (lambda: softtouch.Controller.single_joint(coulomb_speed=0.0), ValueError, "decoupled.coulomb_speed"),
        (lambda: softtouch.Controller(position_min=[0.0, 0.0]), ValueError, "controller.limits.position_min: invalid length 2, expected an array of 3 elements (one per joint)"),
        (lambda: softtouch.Controller(position_max=[1.0, 1.0, float("nan")]), ValueError, "controller.limits.position_max: out of range (got [1.0, 1.0, nan])"),
        (lambda: softtouch.Controller(position_min=[0.0, 0.0, 2.0], position_max=[1.0, 1.0, 1.0]), ValueError, "controller.limits.position_min: out of range (got [0.0, 0.0, 2.0]): must be below limits.position_max"),
        (lambda: softtouch.Controller.single_joint(position_min=1.0, position_max=-1.0), ValueError, "controller.limits.position_min: out of range (got [1.0]): must be below limits.position_max"),
        (lambda: softtouch.Controller(onset_fractoin=0.1), ValueError, "unknown field `onset_fractoin`"),
        (lambda: softtouch.Controller(limits={"contact_torqe": 1.0}), ValueError, "unknown field `contact_torqe`"),
        (lambda: softtouch.Controller(limits=3.0), ValueError, "controller.limits: expected a table of fields, got float"),
        (lambda: softtouch.Controller(config="/nonexistent/controller.toml"), ValueError, "cannot read /nonexistent/controller.toml"),
        (lambda: softtouch.Controller(config=3), ValueError, "config must be a dict or the path of a TOML file"),
        (lambda: softtouch.Controller(dt="fast"), ValueError, "dt must be a number, s (got string)"),
    ],
)
def test_construction_errors(make, exc, message):
    with pytest.raises(exc) as info:
        make()
    assert message in str(info.value)


def test_step_shape_errors():
    c = softtouch.Controller()
    c.reset(np.zeros(3))
    with pytest.raises(ValueError, match=r"motor_angle must have shape \(3,\), got \(2,\)"):
        c.step([0, 0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="ref_velocity must have shape"):
        c.step([0, 0, 0], [0, 0, 0], [0, 0, 0], [0])
    with pytest.raises(ValueError, match=r"motor_angle\[0\] must be finite"):
        c.reset([np.nan, 0, 0])
    with pytest.raises(TypeError):
        c.step("x", [0, 0, 0], [0, 0, 0])


def test_python_stepped_controller_reproduces_the_simulator():
    """Fed the measurements a simulation recorded, the controller stepped from Python gives
    the same current commands, sample by sample, through the touch and the switch."""
    r = softtouch.simulate("concrete", "proposed", duration=5.0)
    c = softtouch.Controller(softtouch.Arm.default())
    c.reset(r.measured_motor_angle[0])
    v = r.config["approach_speed"]
    modes = []
    for k in range(len(r)):
        t = k * r.config["control_dt"]
        ref_vel = np.array([0.0, 0.0, v * min(t / 0.2, 1.0)])
        cmd, info = c.step(r.measured_motor_angle[k], r.measured_current[k], r.reference[k], ref_vel)
        np.testing.assert_allclose(cmd, r.current_command[k], rtol=1e-9, atol=1e-12, err_msg=f"k={k}")
        modes.append(info["mode"][2])
    assert modes[-1] == "force" and modes[0] == "position"


def _at_rest(c, arm, q):
    """Resets `c` at link angles `q` (no torsion) and steps once; returns the breakdown."""
    gear = np.array([d["gear_ratio"] for d in arm.drives])
    kt = np.array([d["torque_constant"] for d in arm.drives])
    theta_m = np.asarray(q) * gear
    c.reset(theta_m)
    _, info = c.step(theta_m, arm.gravity(q) / (gear * kt), q, np.zeros(3))
    return info


@pytest.mark.parametrize("elbow", [2.0, 5.0, 9.9, -2.5])
def test_link_angle_outside_the_urdf_range_holds(elbow):
    """The default ranges are the URDF's joint limits (elbow -2.36..1.57 rad): an elbow
    angle outside goes to hold with reason "position"; widened ranges keep it moving."""
    arm = softtouch.Arm.default()
    q = np.array([0.0, 0.0, elbow])
    info = _at_rest(softtouch.Controller(arm), arm, q)
    assert info["mode"][2] == "hold" and info["hold"][2] == "position", info["mode"]
    assert info["mode"][:2] == ["position", "position"] and info["hold"][:2] == [None, None]
    wide = softtouch.Controller(arm, position_min=[-10.0] * 3, position_max=[10.0] * 3)
    info = _at_rest(wide, arm, q)
    assert info["mode"][2] == "position" and info["hold"][2] is None
    # Inside the URDF range: no hold.
    info = _at_rest(softtouch.Controller(arm), arm, np.array([0.0, 0.0, 0.3]))
    assert info["mode"] == ["position"] * 3


def test_single_joint_range():
    c = softtouch.Controller.single_joint(position_min=-0.5, position_max=0.5)
    r = softtouch.Controller.example_drive()["gear_ratio"]
    c.reset([0.8 * r])
    _, info = c.step([0.8 * r], [0.0], [0.8])
    assert info["mode"] == ["hold"] and info["hold"] == ["position"]
    free = softtouch.Controller.single_joint()
    free.reset([0.8 * r])
    _, info = free.step([0.8 * r], [0.0], [0.8])
    assert info["mode"] == ["position"]


def test_friction_compensation_and_online_bias_keywords():
    # Issue 12: the friction choice and the online bias are keywords like any field; the
    # defaults are the paper's (friction on the speed estimate, no bias); bad values are
    # refused naming the field.
    d = softtouch.Controller.single_joint().config()
    assert d["friction_compensation"] == "estimate" and d["online_bias"]["enabled"] is False
    c = softtouch.Controller.single_joint(
        friction_compensation="stiction_band",
        friction_band=0.03,
        online_bias={"enabled": True, "time_constant": 0.2},
    )
    cfg = c.config()
    assert cfg["friction_compensation"] == "stiction_band" and cfg["friction_band"] == 0.03
    assert cfg["online_bias"] == {
        "enabled": True,
        "time_constant": 0.2,
        "limit": 10.0,
        "pose_gradient": 10.0,
        "deviation": 1.0,
    }
    with pytest.raises(ValueError, match="friction_compensation"):
        softtouch.Controller.single_joint(friction_compensation="tanh")
    with pytest.raises(ValueError, match="controller.online_bias.time_constant"):
        softtouch.Controller.single_joint(online_bias={"enabled": True, "time_constant": 0.0})
    with pytest.raises(ValueError, match="controller.online_bias.pose_gradient"):
        softtouch.Controller.single_joint(online_bias={"pose_gradient": -1.0})
    with pytest.raises(ValueError, match="controller.online_bias.deviation"):
        softtouch.Controller.single_joint(online_bias={"deviation": 0.0})
    with pytest.raises(ValueError, match="controller.friction_band"):
        softtouch.Controller.single_joint(friction_band=-1.0)
