"""Strange input everywhere: only ValueError/TypeError/OSError, never a Rust panic
(pyo3's PanicException is a BaseException, so `except Exception` would not catch it)."""

import itertools

import numpy as np
import pytest

import softtouch

WEIRD = [None, "x", [], [1.0], [np.nan] * 3, [1e308] * 3, [-1e308] * 3, np.zeros((3, 3)), {}, 1e300, -0.0, [True, False, True]]


def _call(f):
    try:
        f()
    except (ValueError, TypeError, OSError):
        pass
    except Exception as e:  # pragma: no cover
        pytest.fail(f"unexpected {type(e).__name__}: {e}")
    except BaseException as e:  # a panic
        pytest.fail(f"panic reached Python: {type(e).__name__}: {e}")


def test_arm_weird_inputs():
    arm = softtouch.Arm.default()
    for a, b in itertools.product(WEIRD, repeat=2):
        _call(lambda: arm.bias(a, b))
        _call(lambda: arm.inverse_dynamics(a, b, a))
    for a in WEIRD:
        _call(lambda: arm.mass_matrix(a))
        _call(lambda: arm.gravity(a))


def test_controller_weird_inputs():
    c = softtouch.Controller()
    c.reset([0.0, 0.0, 30.0])
    for a, b in itertools.product(WEIRD, repeat=2):
        _call(lambda: c.step(a, b, a, b))
        _call(lambda: c.step([0, 0, 30], [0, 0, 0], a, b))


def test_config_weird_values():
    for key in ["duration", "control_dt", "physics_dt", "approach_speed", "seed", "controller", "env", "custom", "sensor"]:
        for v in [None, "x", -1, 0, 1e300, float("nan"), float("-inf"), [1], {"a": 1}, True, 2**70]:
            _call(lambda: softtouch.load_config({key: v}))
    for k in [-1.0, 0.0, float("nan"), float("inf"), 1e300, 1e-300]:
        _call(lambda: softtouch.analyze_force_loop(k))
        _call(lambda: softtouch.design_force_gains(k, k, k))
        _call(lambda: softtouch.Controller.single_joint({"stiffness": k}, inertia=k, dt=k))


def test_extreme_but_valid_scenario_runs():
    # A very stiff custom surface needs a fine physics step: refused with a clear message at
    # the default step, runs with finite output at a fine one.
    stiff = {"env": "custom", "custom": {"contact_stiffness": 1e7}, "duration": 0.05}
    with pytest.raises(ValueError, match="physics_dt"):
        softtouch.simulate(config=stiff)
    r = softtouch.simulate(config={**stiff, "physics_dt": 1e-4})
    assert np.all(np.isfinite(r.current_command))
