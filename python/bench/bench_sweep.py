"""Benchmark (not a test): a sweep of 10 s touch runs with ``softtouch.sweep``.

    python python/bench/bench_sweep.py [--runs 200] [--workers 2] [--rounds 1] [--links rapier,reduced]

The runs cycle through the paper's three surfaces x six methods x noise seeds (each a
complete 10 s scenario: physics at 5e-4 s, sensors, the controller at 1 kHz, metrics, the
records as numpy arrays), on ``--workers`` Rust threads. Each round times the same sweep
once per link integrator (``links = "rapier"``, the default and the reference, then
``"reduced"``), so the two are measured under the same machine load; it prints the wall
time, the time per 1,000 runs and the ratio, and the CPU time of the process (all threads):
on a machine shared with other work the wall time grows with the load, the CPU time much
less; CPU time / workers is what the sweep would take on that many idle cores.
"""

import argparse
import statistics
import time

import softtouch

ENVS = ("concrete", "styrofoam", "cardboard")
METHODS = ("position", "hybrid", "init", "brake", "proposed", "adaptive")


def configs(n, links):
    out = []
    for i in range(n):
        c = softtouch.default_config(ENVS[i % 3], METHODS[(i // 3) % 6])
        c["seed"] = i // 18
        c["links"] = links
        out.append(c)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--links", default="rapier,reduced",
                    help="the link integrators to time, comma-separated (default: both)")
    args = ap.parse_args()
    variants = tuple(v.strip() for v in args.links.split(",") if v.strip())
    for v in variants:
        if v not in ("rapier", "reduced"):
            ap.error(f"--links: {v!r} is not rapier or reduced")
    times = {v: [] for v in variants}
    cpu = {v: [] for v in variants}
    for _ in range(args.rounds):
        for v in variants:
            cs = configs(args.runs, v)
            t, c = time.perf_counter(), time.process_time()
            res = softtouch.sweep(cs, workers=args.workers, progress=False)
            times[v].append(time.perf_counter() - t)
            cpu[v].append(time.process_time() - c)
            assert len(res) == args.runs
    print(f"softtouch {softtouch.__version__}: {args.runs} runs of 10 s on {args.workers} "
          f"workers, median of {args.rounds} round(s)")
    base = statistics.median(times[variants[0]])
    for v in variants:
        t, c = statistics.median(times[v]), statistics.median(cpu[v])
        print(f"links = {v:8s} wall {t:8.2f} s ({t / args.runs * 1000:6.1f} s per 1,000 runs, "
              f"{t / base:.2f} of {variants[0]}); CPU {c:7.2f} s ({c / args.workers / args.runs * 1000:6.1f} "
              f"s per 1,000 runs on {args.workers} idle cores)")


if __name__ == "__main__":
    main()
