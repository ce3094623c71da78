"""Benchmark (not a test): softtouch's Arm dynamics against Pinocchio, from Python.

    pip install "softtouch[bench]"      # brings Pinocchio (the `pin` package)
    python python/bench/bench_dynamics.py [--rounds 21] [--calls 2000] [--batch 1000]

Both libraries load the same URDF (`softtouch.urdf_path()`). First it checks that they
compute the same thing: Pinocchio's model from the URDF has the link chain only (no rotor
inertia or drive file), and so has `softtouch.Arm`'s RNEA/CRBA, so gravity, bias (Coriolis
and centrifugal), inverse dynamics and the mass matrix are compared on random states, and
the largest difference is printed against a tolerance of 1e-9 N·m / kg·m².

Then it times, interleaved in the same process (rounds alternate which library goes first),
each call with one state (numpy float64 arrays in, a new array out; and softtouch with
`out=`), and 1,000 states: softtouch's batched call against a Python loop of single calls
(softtouch's and Pinocchio's, which has no batched call). It reports medians over rounds
and the ratio softtouch / peer (below 1: softtouch faster). It measures; it asserts nothing.
Without Pinocchio it says so and times softtouch alone.
"""

import argparse
import os
import platform
import statistics
import time

import numpy as np

import softtouch

TOL = 1e-9


def block(f, calls):
    """Seconds per call of `f()` over a block of `calls`."""
    t = time.perf_counter()
    for _ in range(calls):
        f()
    return (time.perf_counter() - t) / calls


def interleaved(fs, calls, rounds):
    """Median seconds per call of each of `fs`, timed in alternating order per round."""
    times = [[] for _ in fs]
    for f in fs:  # warm up
        block(f, max(calls // 10, 1))
    for r in range(rounds):
        order = range(len(fs)) if r % 2 == 0 else reversed(range(len(fs)))
        for i in order:
            times[i].append(block(fs[i], calls))
    return [statistics.median(t) for t in times]


def check_agreement(arm, pin, model, data, n=1000, seed=1):
    rng = np.random.default_rng(seed)
    q, qd, qdd = rng.uniform(-np.pi, np.pi, (3, n, 3))
    diffs = {"gravity": 0.0, "bias": 0.0, "inverse_dynamics": 0.0, "mass_matrix": 0.0}
    for i in range(n):
        g = pin.computeGeneralizedGravity(model, data, q[i]).copy()
        diffs["gravity"] = max(diffs["gravity"], np.abs(arm.gravity(q[i]) - g).max())
        b = pin.nonLinearEffects(model, data, q[i], qd[i]).copy() - g
        diffs["bias"] = max(diffs["bias"], np.abs(arm.bias(q[i], qd[i]) - b).max())
        tau = pin.rnea(model, data, q[i], qd[i], qdd[i]).copy()
        diffs["inverse_dynamics"] = max(diffs["inverse_dynamics"], np.abs(arm.inverse_dynamics(q[i], qd[i], qdd[i]) - tau).max())
        m = pin.crba(model, data, q[i]).copy()
        m = np.triu(m) + np.triu(m, 1).T  # crba fills the upper triangle
        diffs["mass_matrix"] = max(diffs["mass_matrix"], np.abs(arm.mass_matrix(q[i]) - m).max())
    print(f"agreement on {n} random states (|q|, |qd|, |qdd| <= pi), tolerance {TOL:g}:")
    for name, d in diffs.items():
        print(f"  {name:18s} max |softtouch - pinocchio| = {d:.2e}  {'ok' if d <= TOL else 'DIFFERENT'}")
    return all(d <= TOL for d in diffs.values())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=21)
    ap.add_argument("--calls", type=int, default=2000, help="calls per timed block (single state)")
    ap.add_argument("--batch", type=int, default=1000, help="states per batch")
    args = ap.parse_args()
    try:
        import pinocchio as pin
    except ImportError:
        pin = None

    arm = softtouch.Arm.default()
    urdf = str(softtouch.urdf_path())
    print(f"softtouch {softtouch.__version__}, numpy {np.__version__}, Python {platform.python_version()}, {os.cpu_count()} CPUs")
    if pin is None:
        print("pinocchio is not installed (pip install 'softtouch[bench]'): skipping the comparison, timing softtouch alone")
    else:
        model = pin.buildModelFromUrdf(urdf)
        data = model.createData()
        print(f"pinocchio {pin.__version__}, model {model.name!r} from {urdf} (nq = {model.nq})")
        check_agreement(arm, pin, model, data)

    rng = np.random.default_rng(0)
    q, qd, qdd = rng.uniform(-1, 1, (3, 3))
    o3, o33 = np.empty(3), np.empty((3, 3))
    rows = [
        ("inverse_dynamics", lambda: arm.inverse_dynamics(q, qd, qdd), lambda: arm.inverse_dynamics(q, qd, qdd, out=o3), "rnea", pin and (lambda: pin.rnea(model, data, q, qd, qdd))),
        ("mass_matrix", lambda: arm.mass_matrix(q), lambda: arm.mass_matrix(q, out=o33), "crba", pin and (lambda: pin.crba(model, data, q))),
        ("gravity", lambda: arm.gravity(q), lambda: arm.gravity(q, out=o3), "computeGeneralizedGravity", pin and (lambda: pin.computeGeneralizedGravity(model, data, q))),
        ("bias", lambda: arm.bias(q, qd), lambda: arm.bias(q, qd, out=o3), "nonLinearEffects", pin and (lambda: pin.nonLinearEffects(model, data, q, qd))),
    ]
    print()
    print(f"one state per call (float64 arrays), median of {args.rounds} rounds of {args.calls} calls, us per call:")
    print(f"  {'softtouch call':18s} {'new':>7s} {'out=':>7s}   {'pinocchio call':26s} {'peer':>7s}   {'new/peer':>8s} {'out=/peer':>9s}")
    for name, new, out, peer_name, peer in rows:
        fs = [new, out] + ([peer] if peer else [])
        t = [x * 1e6 for x in interleaved(fs, args.calls, args.rounds)]
        if peer:
            print(f"  {name:18s} {t[0]:7.3f} {t[1]:7.3f}   {peer_name:26s} {t[2]:7.3f}   {t[0] / t[2]:8.2f} {t[1] / t[2]:9.2f}")
        else:
            print(f"  {name:18s} {t[0]:7.3f} {t[1]:7.3f}   {peer_name:26s} {'-':>7s}")

    n = args.batch
    Q, QD, QDD = rng.uniform(-1, 1, (3, n, 3))
    out_v, out_m = np.empty((n, 3)), np.empty((n, 3, 3))
    batched = [
        ("inverse_dynamics", lambda: arm.inverse_dynamics(Q, QD, QDD, out=out_v), lambda i: arm.inverse_dynamics(Q[i], QD[i], QDD[i]), pin and (lambda i: pin.rnea(model, data, Q[i], QD[i], QDD[i]))),
        ("mass_matrix", lambda: arm.mass_matrix(Q, out=out_m), lambda i: arm.mass_matrix(Q[i]), pin and (lambda i: pin.crba(model, data, Q[i]))),
        ("gravity", lambda: arm.gravity(Q, out=out_v), lambda i: arm.gravity(Q[i]), pin and (lambda i: pin.computeGeneralizedGravity(model, data, Q[i]))),
        ("bias", lambda: arm.bias(Q, QD, out=out_v), lambda i: arm.bias(Q[i], QD[i]), pin and (lambda i: pin.nonLinearEffects(model, data, Q[i], QD[i]))),
    ]
    print()
    print(f"{n} states, median of {args.rounds} rounds, us per state (loops index rows of (N, 3) arrays):")
    print(f"  {'call':18s} {'batched':>8s} {'batch new':>9s} {'st loop':>8s} {'pin loop':>8s}   {'loop/batched':>12s} {'batched/pin loop':>16s}")
    for name, b, one, peer in batched:
        b_new = (lambda b=b, name=name: getattr(arm, name)(*{"inverse_dynamics": (Q, QD, QDD), "bias": (Q, QD)}.get(name, (Q,))))
        loop = lambda one=one: [one(i) for i in range(n)]
        fs = [b, b_new, loop] + ([lambda peer=peer: [peer(i) for i in range(n)]] if peer else [])
        t = [x * 1e6 / n for x in interleaved(fs, 1, args.rounds)]
        peer_txt = f"{t[3]:8.3f}" if peer else f"{'-':>8s}"
        ratio_txt = f"{t[0] / t[3]:16.3f}" if peer else f"{'-':>16s}"
        print(f"  {name:18s} {t[0]:8.4f} {t[1]:9.4f} {t[2]:8.3f} {peer_txt}   {t[2] / t[0]:11.1f}x {ratio_txt}")

    print()
    m = softtouch.Arm.PARALLEL_MIN_ROWS
    cpus = os.cpu_count() or 1
    print(f"threads (batched, into out=, us per state; from {m} states shared with {cpus - 1} helper thread(s)):")
    print(f"  {'N':>6s} {'threads':>7s} {'inverse_dynamics':>16s} {'mass_matrix':>11s}")
    for n in (m // 2, m - 1, m, 1000, 4 * m, 16 * m, 128 * m):
        Q, QD, QDD = rng.uniform(-1, 1, (3, n, 3))
        o, o9 = np.empty((n, 3)), np.empty((n, 3, 3))
        t = interleaved([lambda: arm.inverse_dynamics(Q, QD, QDD, out=o), lambda: arm.mass_matrix(Q, out=o9)], max(1, 20000 // n), args.rounds)
        print(f"  {n:6d} {cpus if n >= m else 1:7d} {t[0] * 1e6 / n:16.4f} {t[1] * 1e6 / n:11.4f}")

if __name__ == "__main__":
    main()
