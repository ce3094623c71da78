"""Figures of a touch, as the CLI draws them (``softtouch demo``, ``softtouch run --plot``).

:func:`touch` draws a run's touching joint: the contact torque and its sensorless estimate over
the whole run, and a zoom on the first 100 ms after first contact at the physics rate
(``Result.impact``: the 1 kHz records miss the impact peak, which lasts a few physics steps),
with the peak annotated (value and time), the reference and the impact floor. Legends sit
above the axes, never over the data.

Needs matplotlib (``pip install softtouch[plot]``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, List, Optional, Tuple

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from . import Result

__all__ = ["impact_peak", "touch"]

_TRUE = "#141414"
_EST = "#d62728"
_REF = "#1f77b4"
_SWITCH = "#2ca02c"
_FLOOR = "#9467bd"
_PEAK = "#ff7f0e"


def impact_peak(result: "Result") -> Optional[Tuple[float, float]]:
    """The largest ``|contact torque|`` of ``result.impact`` (the physics-rate trace around
    first contact): its signed value (N·m) and time (s); None without contact."""
    imp = result.impact
    f = np.asarray(imp.get("contact_torque", ()), dtype=np.float64)
    if imp.get("first_contact_s") is None or f.size == 0:
        return None
    k = int(np.argmax(np.abs(f)))
    return float(f[k]), float(np.asarray(imp["time"])[k])


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise ImportError(
            "softtouch.plot needs matplotlib: pip install softtouch[plot] (or pip install matplotlib)"
        ) from e
    return plt


def _limits(values: List[Any], band: float = 0.0, below: bool = True) -> Tuple[float, float]:
    v = np.concatenate([np.asarray(x, dtype=np.float64).ravel() for x in values if np.size(x)])
    v = v[np.isfinite(v)]
    if v.size == 0:
        return -1.0, 1.0
    lo, hi = float(v.min()), float(v.max())
    span = max(hi - lo, 1e-6)
    lo, hi = lo - 0.08 * span, hi + 0.08 * span
    if below:
        lo -= band * (hi - lo)
    else:
        hi += band * (hi - lo)
    return lo, hi


def _legend_above(ax: Any, ncol: int = 3, title: Optional[str] = None) -> None:
    ax.legend(
        loc="lower left",
        bbox_to_anchor=(0.0, 1.01),
        ncol=ncol,
        frameon=False,
        fontsize="small",
        borderaxespad=0.0,
        title=title,
        title_fontproperties={"weight": "bold", "size": "medium"},
        alignment="left",
    )


def touch(result: "Result", title: Optional[str] = None) -> Any:
    """A figure of ``result``'s touch (see the module docs): ``fig.axes[0]`` the whole run
    (time in s), ``fig.axes[1]`` the zoom (labelled ``"zoom"``; time in ms after first
    contact, from ``-result.impact["lead_s"]`` to ``result.impact["window_s"]``). The
    annotated peak (gid ``"peak"``) is :func:`impact_peak`. Returns the
    ``matplotlib.figure.Figure`` (not shown; ``fig.savefig(...)`` to write it)."""
    plt = _pyplot()
    j = result.touch_joint
    t = result.time
    true = result.contact_torque[:, j]
    est = result.est_external_torque[:, j]
    f_ref = float(result.config["force_ref"])
    switch = result.metrics.get("switch_s")
    floor_ratio = result.metrics.get("floor_ratio")
    floor = None if floor_ratio is None else float(floor_ratio) * abs(f_ref) * np.sign(f_ref)
    imp = result.impact
    t0 = imp.get("first_contact_s")
    peak = impact_peak(result)

    fig, (whole, zoom) = plt.subplots(
        2, 1, figsize=(9.0, 7.5), layout="constrained", height_ratios=(1.0, 1.15)
    )
    if title is None:
        c = result.config
        title = f"softtouch: {c.get('method')} on {c.get('env')}"
    fig.suptitle(title)

    if switch is not None:
        whole.axvline(switch, color=_SWITCH, lw=1.5, label=f"switch to force control, t = {switch:.3f} s")
    whole.plot(t, true, color=_TRUE, lw=1.5, label="reaction torque τext (true, control rate)")
    whole.plot(t, est, color=_EST, lw=1.0, label="sensorless estimate (eq. 5)")
    if switch is not None and len(t):
        whole.plot([switch, t[-1]], [f_ref, f_ref], "--", color=_REF, lw=1.5, label=f"reference Fref = {f_ref:g} N·m")
    if peak is not None:
        whole.plot([peak[1]], [peak[0]], "o", color=_PEAK, label=f"impact peak {peak[0]:.1f} N·m (physics rate, zoom below)")
    whole.set_xlim(0.0, float(t[-1]) if len(t) else 1.0)
    whole.set_ylim(*_limits([true, est, [f_ref], [peak[0]] if peak else []]))
    whole.set_xlabel("time [s]")
    whole.set_ylabel("torque [N·m]")
    whole.grid(True, color="#eeeeee")
    _legend_above(whole, ncol=2)

    zoom.set_label("zoom")
    lead, window = float(imp.get("lead_s", 0.005)), float(imp.get("window_s", 0.1))
    x0, x1 = -lead * 1e3, window * 1e3
    zoom.set_xlim(x0, x1)
    zoom.set_xlabel("time after first contact [ms]")
    zoom.set_ylabel("torque [N·m]")
    zoom.grid(True, color="#eeeeee")
    if t0 is None:
        zoom.set_title("the touch: no contact", fontsize="medium")
        zoom.text(0.5, 0.5, "no contact in this run", transform=zoom.transAxes, ha="center")
        return fig
    zoom_title = f"the touch: first {window * 1e3:.0f} ms after first contact (t = {t0:.4f} s)"
    ms = lambda x: (np.asarray(x, dtype=np.float64) - t0) * 1e3  # noqa: E731
    rate = 1.0 / float(imp["physics_dt"])
    rate_text = f"{rate / 1e3:g} kHz" if rate >= 1e3 else f"{rate:.0f} Hz"
    if switch is not None and x0 <= (switch - t0) * 1e3 <= x1:
        zoom.axvline((switch - t0) * 1e3, color=_SWITCH, lw=1.5, label=f"switch at {(switch - t0) * 1e3:+.1f} ms")
    zoom.plot(ms(imp["time"]), imp["contact_torque"], color=_TRUE, lw=1.5,
              label=f"true τext, every physics step ({rate_text})")
    zoom.plot(ms(imp["control_time"]), imp["estimate"], color=_EST, lw=1.2, label="sensorless estimate (control rate)")
    zoom.axhline(f_ref, ls="--", color=_REF, lw=1.5, label=f"Fref = {f_ref:g} N·m")
    levels = [imp["contact_torque"], imp["estimate"], [f_ref]]
    if floor is not None:
        zoom.axhline(floor, ls="--", color=_FLOOR, lw=1.5, label=f"impact floor {floor:.1f} N·m (lower bound)")
        levels.append([floor])
    assert peak is not None  # a contact has a trace
    p, tp = peak
    lo_hi = _limits(levels)
    below = p < 0.5 * (lo_hi[0] + lo_hi[1])
    y0, y1 = _limits(levels, band=0.2, below=below)
    zoom.set_ylim(y0, y1)
    text = f"peak {p:.1f} N·m at {(tp - t0) * 1e3:+.1f} ms ({tp:.4f} s)"
    run_peak = result.metrics.get("peak_ratio")
    if run_peak is not None and float(run_peak) * abs(f_ref) > abs(p) * (1 + 1e-9):
        text += f"; whole run: {float(run_peak) * abs(f_ref):.1f} N·m, later"
    xp = (tp - t0) * 1e3
    zoom.plot([xp], [p], "o", color=_PEAK, ms=7)
    zoom.annotate(
        text,
        xy=(xp, p),
        xytext=(xp, lo_hi[0] if below else lo_hi[1]),
        ha="left" if xp < 0.5 * (x0 + x1) else "right",
        va="top" if below else "bottom",
        color=_PEAK,
        fontweight="bold",
        arrowprops={"arrowstyle": "-", "color": _PEAK, "lw": 1.0},
        gid="peak",
    )
    _legend_above(zoom, ncol=3, title=zoom_title)
    return fig
