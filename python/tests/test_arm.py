import pickle
import shutil

import numpy as np
import pytest

import softtouch


@pytest.fixture(scope="module")
def arm():
    return softtouch.Arm.default()


def test_dynamics_consistent(arm):
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-1, 1, (3, 3))
        h = arm.mass_matrix(q)
        assert h.shape == (3, 3) and h.dtype == np.float64
        np.testing.assert_allclose(h, h.T, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(h) > 0)
        tau = arm.inverse_dynamics(q, qd, qdd)
        np.testing.assert_allclose(tau, h @ qdd + arm.bias(q, qd) + arm.gravity(q), atol=1e-9)
        np.testing.assert_allclose(arm.bias(q, np.zeros(3)), 0.0, atol=1e-12)
        # b is quadratic in qd.
        np.testing.assert_allclose(arm.bias(q, 2 * qd), 4 * arm.bias(q, qd), rtol=1e-9, atol=1e-12)


def test_gravity_matches_pose(arm):
    # Base yaw carries no gravity; with the upper arm vertical the shoulder and elbow
    # carry the forearm's moment alone.
    g = arm.gravity([0.0, 0.0, 0.0])
    assert g[0] == pytest.approx(0.0, abs=1e-9)
    assert g[1] == pytest.approx(g[2]) and g[2] > 0


def test_accepts_lists_ints_and_float32(arm):
    a = arm.gravity([0, 0, -0.5])
    b = arm.gravity(np.array([0, 0, -0.5], dtype=np.float32))
    np.testing.assert_allclose(a, b, rtol=1e-6)


def test_properties_and_pickle(arm):
    assert arm.n_joints == 3 and arm.joint_names == ["joint1", "joint2", "joint3"]
    assert arm.drives[2]["gear_ratio"] == 100.0
    arm2 = pickle.loads(pickle.dumps(arm))
    np.testing.assert_array_equal(arm2.mass_matrix([0.1, 0.2, 0.3]), arm.mass_matrix([0.1, 0.2, 0.3]))


def test_from_urdf(tmp_path):
    arm = softtouch.Arm.from_urdf(softtouch.urdf_path())
    ref = softtouch.Arm.default()
    np.testing.assert_array_equal(arm.mass_matrix([0, 0.3, -0.4]), ref.mass_matrix([0, 0.3, -0.4]))
    # Explicit drive file under another name.
    shutil.copy(softtouch.urdf_path(), tmp_path / "robot.urdf")
    shutil.copy(softtouch.drive_path(), tmp_path / "drives.toml")
    arm3 = softtouch.Arm.from_urdf(tmp_path / "robot.urdf", tmp_path / "drives.toml")
    assert arm3.joint_names == ref.joint_names
    with pytest.raises(OSError, match="robot.drive.toml"):
        softtouch.Arm.from_urdf(tmp_path / "robot.urdf")


def test_from_urdf_errors(tmp_path):
    with pytest.raises(OSError, match="cannot read"):
        softtouch.Arm.from_urdf(tmp_path / "nope.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/></robot")
    shutil.copy(softtouch.drive_path(), tmp_path / "bad.drive.toml")
    with pytest.raises(ValueError, match="cannot parse URDF"):
        softtouch.Arm.from_urdf(bad)
    text = softtouch.urdf_path().read_text().replace('mass value="7', 'mass value="-7')
    neg = tmp_path / "neg.urdf"
    neg.write_text(text)
    shutil.copy(softtouch.drive_path(), tmp_path / "neg.drive.toml")
    with pytest.raises(ValueError, match="mass"):
        softtouch.Arm.from_urdf(neg)


@pytest.mark.parametrize(
    "call, exc, message",
    [
        (lambda a: a.gravity([1.0, 2.0]), ValueError, "q must have shape (3,), got (2,)"),
        (lambda a: a.mass_matrix(np.zeros((1, 4))), ValueError, "q must have shape (N, 3) for a batch of N states, got (1, 4)"),
        (lambda a: a.mass_matrix(np.zeros((2, 2, 3))), ValueError, "q must have shape (3,), got (2, 2, 3)"),
        (lambda a: a.mass_matrix(0.5), ValueError, "got ()"),
        (lambda a: a.bias([0, 0, 0], [0, 0]), ValueError, "qd must have shape (3,)"),
        (lambda a: a.inverse_dynamics([0, 0, 0], [0, 0, 0], [0, np.nan, 0]), ValueError, "qdd[1] must be finite (got NaN)"),
        (lambda a: a.gravity([0, np.inf, 0]), ValueError, "q[1] must be finite (got inf)"),
        (lambda a: a.gravity("abc"), TypeError, "q must be an array-like"),
        (lambda a: a.gravity(None), ValueError, "q must have shape (3,), got ()"),
    ],
)
def test_errors(arm, call, exc, message):
    with pytest.raises(exc) as info:
        call(arm)
    assert message in str(info.value)
