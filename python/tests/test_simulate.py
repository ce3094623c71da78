import pickle

import numpy as np
import pytest

import softtouch
from softtouch import JOINT_SERIES, METRIC_KEYS, RECORD_FIELDS, SCALAR_SERIES


def test_result_arrays_and_metrics(concrete_proposed):
    r = concrete_proposed
    n = len(r)
    assert n == 10000
    assert r.time.dtype == np.float64 and r.time.shape == (n,)
    assert np.isclose(r.time[-1], 10.0)
    # One array per schema field, with the schema's shape and dtype.
    assert list(r.series()) == [f["name"] for f in RECORD_FIELDS]
    assert set(JOINT_SERIES) | set(SCALAR_SERIES) | {"time"} == set(r.series())
    for f in RECORD_FIELDS:
        a = getattr(r, f["name"])
        shape = (n, 3) if f["per_joint"] else (n,)
        assert a.dtype == np.dtype(f["dtype"]) and a.shape == shape, f["name"]
        assert np.all(np.isfinite(a)), f["name"]
    assert {f["name"]: f["dtype"] for f in RECORD_FIELDS if f["codes"]} == {
        "mode": "uint8", "hold": "uint8", "fault": "uint8"
    }
    assert set(METRIC_KEYS) <= set(r.metrics)
    assert isinstance(r.metrics["separations"], int)
    assert r.metrics["separations_after_switch"] == 0
    assert r.metrics["switch_s"] > r.metrics["first_contact_s"]
    assert r.joint_names == ["joint1", "joint2", "joint3"]
    assert r.touch_joint == 2
    # The touching joint switches to force control and pushes (negative torque).
    j = r.touch_joint
    assert set(r.mode_names[:, j]) <= set(softtouch.MODES)
    assert r.mode_names[-1, j] == "force" and r.touch_mode_names[-1] == "force"
    assert softtouch.MODES == ("position", "force", "hold", "fault")
    # No hold, no fault in this run: no names.
    assert set(r.hold_names.ravel()) == {None} and set(r.fault_names.ravel()) == {None}
    assert r.contact_torque[-1, j] < -10.0
    assert r.config["env"] == "concrete" and r.config["method"] == "proposed"
    assert "duration = 10.0" in r.config_toml


def test_proposed_beats_hybrid_on_concrete(concrete_proposed):
    hybrid = softtouch.simulate("concrete", "hybrid")
    assert concrete_proposed.metrics["zero_force_s"] <= hybrid.metrics["zero_force_s"]


def test_free_space_metrics_are_none():
    r = softtouch.simulate("none", "position", duration=1.0)
    assert r.metrics["peak_ratio"] is None and r.metrics["floor_ratio"] is None
    assert len(r) == 1000


def test_to_pandas(concrete_proposed):
    pd = pytest.importorskip("pandas")
    df = concrete_proposed.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert df.index.name == "time" and len(df) == len(concrete_proposed)
    col = df["contact_torque.joint3"].to_numpy()
    np.testing.assert_array_equal(col, concrete_proposed.contact_torque[:, 2])
    assert "mode.joint3" in df.columns and "fault.joint1" in df.columns
    assert "contact_force" in df.columns


def test_config_dict_toml_path_and_overrides(tmp_path):
    cfg = softtouch.default_config("styrofoam", "hybrid")
    assert cfg["env"] == "styrofoam" and cfg["controller"]["force"]["k_fs2"] == 0.08
    cfg["duration"] = 0.5
    a = softtouch.simulate(config=cfg)
    toml_text = a.config_toml
    b = softtouch.simulate(config=toml_text)
    p = tmp_path / "s.toml"
    p.write_text(toml_text)
    c = softtouch.simulate(config=p)
    d = softtouch.simulate(config=str(p))
    for r in (b, c, d):
        np.testing.assert_array_equal(a.link_angle, r.link_angle)
        assert r.config == a.config
    # Explicit arguments override the config.
    e = softtouch.simulate(config=p, duration=0.25, method="proposed")
    assert len(e) == 250 and e.config["method"] == "proposed" and e.config["env"] == "styrofoam"
    # A partial nested table keeps the other defaults.
    f = softtouch.simulate(
        config={"env": "custom", "custom": {"contact_stiffness": 2e4}, "duration": 0.2}
    )
    assert f.config["custom"]["contact_stiffness"] == 2e4
    assert f.config["custom"]["plate_mass"] == 0.5


def test_method_argument_with_a_partial_config_uses_that_methods_controller():
    """`method=` with a config that does not name the controller gets that method's
    controller (it used to get the controller the config's own default method resolved
    to: the adaptive one)."""
    ref = softtouch.simulate("styrofoam", "proposed", duration=0.3)
    for cfg in ({"duration": 0.3}, "duration = 0.3"):
        r = softtouch.simulate("styrofoam", "proposed", config=cfg)
        assert r.config["method"] == "proposed"
        assert r.config["controller"] == ref.config["controller"]
        np.testing.assert_array_equal(r.current_command, ref.current_command)
    assert ref.config["controller"] != softtouch.simulate("styrofoam", duration=0.3).config["controller"]


def test_seed_changes_noise_only():
    a = softtouch.simulate(duration=0.3, seed=1)
    b = softtouch.simulate(duration=0.3, seed=1)
    c = softtouch.simulate(duration=0.3, seed=2)
    np.testing.assert_array_equal(a.measured_current, b.measured_current)
    assert not np.array_equal(a.measured_current, c.measured_current)


def test_result_pickles(concrete_proposed):
    r2 = pickle.loads(pickle.dumps(concrete_proposed))
    np.testing.assert_array_equal(r2.est_external_torque, concrete_proposed.est_external_torque)
    assert r2.metrics == concrete_proposed.metrics and r2.config == concrete_proposed.config


@pytest.mark.parametrize(
    "kwargs, exc, message",
    [
        ({"env": "marble"}, ValueError, 'unknown environment "marble"'),
        ({"method": "magic"}, ValueError, 'unknown method "magic"'),
        ({"duration": float("nan")}, ValueError, "duration: must be in (0, 3600] s (got NaN)"),
        ({"duration": -1.0}, ValueError, "duration: must be in (0, 3600] s (got -1)"),
        ({"seed": -1}, ValueError, "expected u64"),
        ({"config": {"foo": 1}}, ValueError, "unknown field `foo`"),
        ({"config": {"controller": {"force": {"k_fs2": -1}}}}, ValueError, "controller.force.k_fs2: out of range (got -1.0)"),
        ({"config": {"controller": {"force": {"k_fs3": float("inf")}}}}, ValueError, "controller.force.k_fs3"),
        ({"config": {"controller": {"limits": {"contact_torq": 1.0}}}}, ValueError, "controller.limits.contact_torq: unknown field"),
        ({"config": {"env": "custom", "custom": {"contact_stiffness": -5}}}, ValueError, "contact_stiffness: must be finite and > 0"),
        ({"config": {"sensor": {"delay_samples": 1000}}}, ValueError, "sensor.delay_samples: must be <= 100"),
        ({"config": {"approach_speed": 0.3}}, ValueError, "approach_speed"),
        ({"config": "env = 3"}, ValueError, "cannot parse scenario file config: line 1"),
        ({"config": "missing.toml"}, FileNotFoundError, "missing.toml"),
        ({"config": 42}, TypeError, "config must be a dict"),
        ({"config": {"duration": object()}}, TypeError, "config: duration: unsupported value"),
        ({"config": {1: 2}}, TypeError, "keys must be strings"),
        # Used to abort the interpreter (a 126 GB allocation) or run for hours.
        ({"config": {"control_dt": 1e-5, "physics_dt": 1e-5, "duration": 3600.0}}, ValueError, "control_dt: must be in [1e-4, 0.1] s"),
        ({"config": {"physics_dt": 1e-12}}, ValueError, "at most 10000"),
        # Accepted by the scenario, but the result would be 11.8 GiB of arrays.
        ({"config": {"control_dt": 1e-4, "physics_dt": 1e-4, "duration": 3600.0}}, ValueError, f"the result would take {36e6 * softtouch.RESULT_BYTES_PER_STEP / 2**30:.1f} GiB (36000000 control periods x {softtouch.RESULT_BYTES_PER_STEP} bytes), more than the 2 GiB limit"),
    ],
)
def test_errors(kwargs, exc, message):
    with pytest.raises(exc) as info:
        softtouch.simulate(**kwargs)
    assert message in str(info.value)


def test_load_config_normalises():
    t = softtouch.load_config({"env": "cardboard"})
    assert 'env = "cardboard"' in t and "[controller.force]" in t
    assert softtouch.load_config(t) == t


def test_urdf_path_files_match_the_extension():
    p = softtouch.urdf_path()
    assert p.name == "arm3.urdf" and p.is_file()
    assert p.read_text() == softtouch._softtouch.BUNDLED_URDF
    assert softtouch.drive_path().parent == p.parent


def test_default_method_is_adaptive():
    r = softtouch.simulate("styrofoam", duration=4.0)
    assert r.config["method"] == "adaptive"
    assert softtouch.default_config()["method"] == "adaptive"
    # the adaptive contact loop reaches the force within half a second of the touch
    assert r.metrics["settle_s"] is not None and r.metrics["settle_s"] < 0.5


def test_true_external_torque_is_a_deprecated_alias(concrete_proposed):
    r = concrete_proposed
    with pytest.warns(DeprecationWarning, match="contact_torque"):
        a = r.true_external_torque
    assert a is r.contact_torque
    with pytest.raises(AttributeError):
        r.no_such_series


def test_fault_is_recorded_by_name():
    cfg = softtouch.default_config("concrete", "proposed")
    cfg["duration"] = 3.0
    cfg["faults"] = [{"kind": "nan", "at": 2.0, "joint": 2}]
    r = softtouch.simulate(config=cfg)
    assert r.mode_names[-1].tolist() == ["fault"] * 3
    assert r.fault_names[-1].tolist() == [None, None, "non_finite_input"]
    assert r.fault_names[0].tolist() == [None] * 3
    assert softtouch.FAULTS[int(r.fault[-1, 2])] == "non_finite_input"
