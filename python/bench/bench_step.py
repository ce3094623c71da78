"""Benchmark (not a test) of the Python-side cost of softtouch calls.

    python python/bench/bench_step.py

Prints the median cost of one controller step from Python (with the full breakdown dict,
and the current-only fast path; 3-joint arm and single joint), of the dynamics calls, and of
one 10 s simulation (10 000 control periods, 20 000 physics steps) including the conversion
of its records to numpy arrays.
"""

import statistics
import time

import numpy as np

import softtouch


def per_call(f, n, repeats=5):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            f()
        times.append((time.perf_counter() - t) / n)
    return statistics.median(times)


def main():
    arm = softtouch.Arm.default()
    c = softtouch.Controller(arm)
    theta = np.array([0.0, 0.0, 30.0])
    cur = np.zeros(3)
    ref = np.array([0.0, 0.0, 0.3])
    vel = np.zeros(3)
    c.reset(theta)
    j = softtouch.Controller.single_joint()
    j.reset([0.0])
    one, zero = np.array([0.0]), np.array([0.0])
    rows = [
        ("Controller.step (3 joints, breakdown dict)", per_call(lambda: c.step(theta, cur, ref, vel), 20000)),
        ("Controller.step_current (3 joints)", per_call(lambda: c.step_current(theta, cur, ref, vel), 20000)),
        ("Controller.step_current (3 joints, lists)", per_call(lambda: c.step_current([0.0, 0.0, 30.0], [0.0] * 3, [0.0, 0.0, 0.3]), 20000)),
        ("Controller.step (1 joint, breakdown dict)", per_call(lambda: j.step(one, zero, zero, zero), 20000)),
        ("Controller.step_current (1 joint)", per_call(lambda: j.step_current(one, zero, zero, zero), 20000)),
        ("Arm.mass_matrix", per_call(lambda: arm.mass_matrix(ref), 20000)),
        ("Arm.inverse_dynamics", per_call(lambda: arm.inverse_dynamics(ref, vel, vel), 20000)),
    ]
    sim = per_call(lambda: softtouch.simulate("concrete", "proposed", duration=10.0), 1, repeats=5)
    print(f"softtouch {softtouch.__version__}")
    for name, t in rows:
        print(f"{name:48s} {t * 1e6:8.2f} us")
    print(f"{'simulate(concrete, proposed, 10 s)':48s} {sim * 1e3:8.1f} ms  ({sim / 10000 * 1e6:.1f} us per 1 ms control period)")
    configs = [softtouch.default_config(e, m) for e in ("concrete", "styrofoam", "cardboard") for m in ("hybrid", "proposed")]
    t = time.perf_counter()
    softtouch.sweep(configs, progress=False)
    sw = time.perf_counter() - t
    print(f"{'sweep of 6 x 10 s runs (Rust threads)':48s} {sw * 1e3:8.1f} ms")


if __name__ == "__main__":
    main()
