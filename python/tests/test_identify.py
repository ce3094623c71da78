"""softtouch.identify: the calibration on the simulated arm, and simulate(model=...)."""

import pytest

import softtouch


@pytest.fixture(scope="module")
def payload_model(tmp_path_factory):
    out = tmp_path_factory.mktemp("identify") / "arm.toml"
    m = softtouch.identify(mode="payload", model_error={"payload": 2.0}, out=out)
    return m, out


def test_identify_recovers_the_payload_and_writes_the_file(payload_model):
    m, out = payload_model
    assert m["format"] == "softtouch-identified-model-1"
    assert m["mode"] == "payload"
    assert abs(m["payload"]["mass"] - 2.0) < 0.06
    assert abs(m["payload"]["com"][0] - 0.52) < 0.01
    assert len(m["links"]) == 3 and len(m["residuals"]["rms"]) == 3
    assert out.read_text(encoding="utf-8") == m["toml"]


def test_simulate_with_the_identified_model_removes_the_payload_error(payload_model):
    m, out = payload_model
    cfg = {"model_error": {"payload_mass": 2.0}, "duration": 6.0}
    before = softtouch.simulate("styrofoam", "proposed", config=cfg)
    after = softtouch.simulate("styrofoam", "proposed", config=cfg, model=m)
    from_file = softtouch.simulate("styrofoam", "proposed", config=cfg, model=str(out))
    assert before.metrics["est_rms_steady_ratio"] > 0.3
    assert after.metrics["est_rms_steady_ratio"] < 0.1
    assert from_file.metrics == after.metrics


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(mode="joints"), 'unknown mode "joints"'),
        (dict(model_error={"weight": 1.0}), 'unknown key "weight"'),
        (dict(model_error={"mass": -1.0}), "mass_scale"),
        (dict(amplitude=[0.5, 0.6]), "expected 3 values"),
        (dict(amplitude=[0.5, 0.6, 0.0]), "joint3 friction: not identifiable"),
        (dict(amplitude=[0.5, 2.0, 0.8]), "excitation (joint2)"),
        (dict(duration=-1.0), "excitation.duration"),
    ],
)
def test_identify_bad_input_is_a_value_error(kwargs, needle):
    with pytest.raises(ValueError, match=None) as e:
        softtouch.identify(**kwargs)
    assert needle in str(e.value)


def test_simulate_bad_model_is_a_value_error():
    with pytest.raises(ValueError, match="model"):
        softtouch.simulate("concrete", "proposed", duration=0.1, model='format = "other"\n'
                           'robot = "arm3"\njoints = ["joint1", "joint2", "joint3"]\n')
    with pytest.raises(ValueError, match="toml"):
        softtouch.simulate("concrete", "proposed", duration=0.1, model={"links": []})
