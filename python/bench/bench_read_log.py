"""Benchmark (not a test): `softtouch.read_log` (the Rust reader) against the pure-Python
reader it replaced (`softtouch.log._read_log_py`: the `mcap` package's StreamReader and
`json.loads` per message), side by side on logs written by the real CLI.

    cargo build --release -p softtouch-cli
    pip install "./python[log]"          # the old reader needs the mcap package
    python python/bench/bench_read_log.py [--cli target/release/softtouch] [--rounds 5]

It writes a 10 s and a 50 s log (`softtouch run --env concrete --method proposed`, 1 kHz:
10,000 and 50,000 messages per channel) into a temporary directory, checks once that both
readers return the same topics and arrays, then times them interleaved (rounds alternate
which reader goes first) and prints the median seconds of each and the ratio old / new. It
measures; it asserts nothing. The CLI is `--cli`, else `$SOFTTOUCH_CLI`, else
`target/release/softtouch` under `$CARGO_TARGET_DIR` or the repository.
"""

import argparse
import os
import platform
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import softtouch
from softtouch.log import _read_log_py

ROOT = Path(__file__).resolve().parents[2]


def default_cli() -> str:
    if os.environ.get("SOFTTOUCH_CLI"):
        return os.environ["SOFTTOUCH_CLI"]
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return str(target / "release" / "softtouch")


def write(cli: str, out: Path, duration: float) -> float:
    t = time.perf_counter()
    subprocess.run(
        [cli, "run", "--env", "concrete", "--method", "proposed", "--duration", str(duration), "--out", str(out)],
        check=True,
        capture_output=True,
    )
    return time.perf_counter() - t


def same(a, b) -> bool:
    if list(a.topics) != list(b.topics) or a.channels != b.channels or a.metadata != b.metadata:
        return False
    for t in a.topics:
        if list(a[t]) != list(b[t]):
            return False
        for k, x in a[t].items():
            y = b[t][k]
            if x.dtype != y.dtype or x.shape != y.shape:
                return False
            if x.dtype == object:
                if x.tolist() != y.tolist():
                    return False
            elif x.tobytes() != y.tobytes():
                return False
    return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cli", default=default_cli())
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--durations", type=float, nargs="+", default=[10.0, 50.0])
    args = ap.parse_args()
    print(f"{platform.python_implementation()} {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.machine()}, {os.cpu_count()} cpus; rounds {args.rounds}")
    readers = {"old (pure Python)": _read_log_py, "new (Rust)": softtouch.read_log}
    with tempfile.TemporaryDirectory() as d:
        for duration in args.durations:
            path = Path(d) / f"run{duration:g}.mcap"
            wrote = write(args.cli, path, duration)
            size = path.stat().st_size / 1e6
            equal = same(_read_log_py(path), softtouch.read_log(path))
            times = {name: [] for name in readers}
            for r in range(args.rounds):
                order = list(readers.items())
                if r % 2:
                    order.reverse()
                for name, read in order:
                    t = time.perf_counter()
                    read(path)
                    times[name].append(time.perf_counter() - t)
            med = {name: statistics.median(v) for name, v in times.items()}
            old, new = med["old (pure Python)"], med["new (Rust)"]
            print(f"\n{duration:g} s log: {size:.1f} MB, written by the CLI in {wrote:.2f} s; "
                  f"same arrays: {equal}")
            for name, m in med.items():
                print(f"  {name:18s} median {m:8.4f} s  (min {min(times[name]):.4f}, max {max(times[name]):.4f})")
            print(f"  ratio old / new: {old / new:.1f}x")


if __name__ == "__main__":
    main()
