import math

import pytest

import softtouch

PAPER = {"k_fsp1": 0.5, "k_fsd1": 0.005, "k_fs2": 0.08, "k_fs3": 0.05}


@pytest.mark.parametrize("k_en", [1e3, 2e4, 5e5])
@pytest.mark.parametrize("side", ["motor", "link"])
def test_analysis_matches_eq_7_and_8(k_en, side):
    a = softtouch.analyze_force_loop(k_en, side=side, gear_ratio=100.0, speed_bandwidth=100.0)
    k = k_en / 100.0 if side == "motor" else k_en
    g = PAPER
    wn = math.sqrt(k * g["k_fs2"] / (1 + g["k_fsd1"]))
    zeta = (g["k_fs3"] * k + g["k_fsp1"]) / (2 * wn * (1 + g["k_fsd1"]))
    assert a["effective_stiffness"] == pytest.approx(k)
    assert a["natural_frequency"] == pytest.approx(wn)
    assert a["damping"] == pytest.approx(zeta)
    assert len(a["poles"]) == 2 and all(isinstance(p, complex) for p in a["poles"])
    assert a["dominant_pole"] == pytest.approx(max(p.real for p in a["poles"]))
    assert a["feedback_crossover"] == pytest.approx(g["k_fs3"] * k)
    assert isinstance(a["stable_with_speed_loop"], bool)


def test_stiff_surface_tends_to_robust_pole():
    a = softtouch.analyze_force_loop(1e9, side="link")
    assert a["dominant_pole"] == pytest.approx(-PAPER["k_fs2"] / PAPER["k_fs3"], abs=0.01)


def test_design_round_trip():
    g = softtouch.design_force_gains(2e4, 0.8, 0.9, gear_ratio=100.0, speed_bandwidth=60.0)
    assert set(g) == set(PAPER)
    a = softtouch.analyze_force_loop(2e4, gains=g, gear_ratio=100.0, speed_bandwidth=60.0)
    assert a["settling_time"] == pytest.approx(0.8, abs=0.01)
    assert a["damping"] == pytest.approx(0.9)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: softtouch.analyze_force_loop(-1.0), "design.k_en is out of range"),
        (lambda: softtouch.analyze_force_loop(float("nan")), "design.k_en is not finite"),
        (lambda: softtouch.analyze_force_loop(1e4, gear_ratio=0.0), "design.gear_ratio"),
        (lambda: softtouch.analyze_force_loop(1e4, gains={"k_fs3": -1.0}), "force.k_fs3"),
        (lambda: softtouch.analyze_force_loop(1e4, side="up"), 'unknown side "up"'),
        (lambda: softtouch.design_force_gains(2e4, 0.01, 0.9, speed_bandwidth=60.0), "design.speed_bandwidth: no stable design"),
        (lambda: softtouch.design_force_gains(2e4, 0.8, 5.0), "design.damping is out of range"),
        (lambda: softtouch.design_force_gains(2e4, -0.8, 0.9), "design.settling_time"),
    ],
)
def test_errors(call, message):
    with pytest.raises(ValueError) as info:
        call()
    assert message in str(info.value)
