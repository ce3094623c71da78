"""Ctrl-C (SIGINT) stops `simulate` and `sweep` (Rust threads and a ThreadPoolExecutor)
within 0.5 s of wall time (asserted with a 2 s margin for loaded CI machines), as a
`KeyboardInterrupt` and never a Rust `PanicException`, also when it is the first call in
the process."""

import os
import signal
import subprocess
import sys
import time

import pytest

SCRIPT = r"""
import sys
import softtouch

mode = sys.argv[1]
long = {"duration": 3600.0}
print("ready", flush=True)
try:
    if mode == "simulate":
        softtouch.simulate(duration=3600.0)
    elif mode == "sweep":
        softtouch.sweep([long] * 4, workers=2, progress=False)
    elif mode == "threads":
        import concurrent.futures as cf
        with cf.ThreadPoolExecutor(2) as ex:
            softtouch.sweep([long] * 4, executor=ex, progress=False)
    print("finished", flush=True)
except KeyboardInterrupt:
    print("KeyboardInterrupt", flush=True)
    sys.exit(130)
"""


@pytest.mark.parametrize("mode", ["simulate", "sweep", "threads"])
def test_ctrl_c_stops_within_half_a_second(mode):
    p = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, mode],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert p.stdout is not None
        assert p.stdout.readline().strip() == "ready"
        time.sleep(1.5)  # well into the runs
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
    print(f"{mode}: SIGINT to exit {took:.3f} s")
    assert "KeyboardInterrupt" in out, (out, err)
    assert "PanicException" not in err and "panicked" not in err, err
    assert p.returncode == 130, (p.returncode, err)
    assert took < 2.0, f"{mode}: {took:.2f} s"
    assert os.environ.get("SOFTTOUCH_STRICT_TIMING") != "1" or took < 0.5
