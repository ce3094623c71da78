"""softtouch.plot.touch: the zoom on the touch at the physics rate, the annotated impact peak
(the metric's), legends outside the axes; matplotlib is an optional extra."""

import subprocess
import sys

import numpy as np
import pytest

import softtouch

matplotlib = pytest.importorskip("matplotlib", reason="matplotlib is not installed")
matplotlib.use("Agg")


def zoom_axes(fig):
    (ax,) = [a for a in fig.axes if a.get_label() == "zoom"]
    return ax


def test_impact_trace_is_at_the_physics_rate_around_first_contact(concrete_proposed):
    r = concrete_proposed
    imp = r.impact
    t0, dt = imp["first_contact_s"], imp["physics_dt"]
    assert t0 == r.metrics["first_contact_s"]
    assert dt < r.config["control_dt"]  # finer than the records
    t = imp["time"]
    assert len(t) == round((imp["lead_s"] + imp["window_s"]) / dt) + 1
    np.testing.assert_allclose(np.diff(t), dt, rtol=1e-6)
    assert t[0] == pytest.approx(t0 - imp["lead_s"]) and t[-1] == pytest.approx(t0 + imp["window_s"])
    # The records miss the impact peak; the trace holds it.
    j = r.touch_joint
    peak = r.metrics["peak_ratio"] * abs(r.config["force_ref"])
    assert np.abs(imp["contact_torque"]).max() == pytest.approx(peak, rel=1e-12)
    assert np.abs(r.contact_torque[:, j]).max() < peak
    ct = imp["control_time"]
    sel = (r.time >= ct[0] - 1e-12) & (r.time <= ct[-1] + 1e-12)
    np.testing.assert_array_equal(imp["estimate"], r.est_external_torque[sel, j])


def test_touch_figure_zooms_on_the_impact_and_annotates_the_metric_peak(concrete_proposed, tmp_path):
    r = concrete_proposed
    fig = softtouch.plot.touch(r)
    zoom = zoom_axes(fig)
    imp = r.impact
    assert zoom.get_xlim() == pytest.approx((-imp["lead_s"] * 1e3, imp["window_s"] * 1e3))
    assert zoom.get_xlim() == pytest.approx((-5.0, 100.0))
    (ann,) = [t for t in zoom.texts if t.get_gid() == "peak"]
    peak = r.metrics["peak_ratio"] * abs(r.config["force_ref"])
    value, t_peak = softtouch.plot.impact_peak(r)
    assert abs(ann.xy[1]) == pytest.approx(peak, rel=1e-12) and ann.xy[1] == value
    assert ann.xy[0] == pytest.approx((t_peak - imp["first_contact_s"]) * 1e3)
    assert f"{value:.1f} N·m" in ann.get_text() and f"{t_peak:.4f} s" in ann.get_text()
    # The peak, the reference and the annotation's text are inside the zoom's limits.
    y0, y1 = zoom.get_ylim()
    assert y0 < ann.xyann[1] < value < r.config["force_ref"] < y1
    # Legends above the axes, not over the data.
    fig.canvas.draw()
    for ax in fig.axes:
        leg = ax.get_legend()
        assert leg is not None
        assert leg.get_window_extent().y0 >= ax.get_window_extent().y1 - 1.0, ax.get_label()
    assert zoom.get_legend().get_title().get_text().startswith("the touch: first 100 ms after first contact")
    fig.savefig(tmp_path / "touch.png")
    assert (tmp_path / "touch.png").stat().st_size > 0


def test_touch_figure_without_contact():
    r = softtouch.simulate("none", "proposed", duration=0.2)
    assert r.impact["first_contact_s"] is None and len(r.impact["time"]) == 0
    assert softtouch.plot.impact_peak(r) is None
    fig = softtouch.plot.touch(r)
    assert "no contact" in zoom_axes(fig).get_title()
    fig.canvas.draw()


def test_touch_without_matplotlib_names_the_extra():
    code = (
        "import sys; sys.modules['matplotlib'] = None; sys.modules['matplotlib.pyplot'] = None\n"
        "import softtouch\n"
        "r = softtouch.simulate('none', 'proposed', duration=0.01)\n"
        "try:\n"
        "    softtouch.plot.touch(r)\n"
        "except ImportError as e:\n"
        "    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "pip install softtouch[plot]" in out.stdout, out.stdout + out.stderr
