import concurrent.futures
import os
import signal
import threading
import time

import numpy as np
import pytest

import softtouch


def _configs():
    return [
        {"env": env, "method": m, "duration": 4.0}
        for env in ("concrete", "styrofoam", "cardboard")
        for m in ("hybrid", "proposed")
    ]


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.config == y.config
        assert x.metrics == y.metrics
        for name in ("time", "link_angle", "est_external_torque", "contact_torque", "mode"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name))


@pytest.fixture(scope="module")
def serial():
    return [softtouch.run_config(c) for c in _configs()]


def test_threads_match_serial(serial):
    _same(softtouch.sweep(_configs(), workers=2), serial)
    _same(softtouch.sweep(_configs(), workers=1, progress=False), serial)
    _same(softtouch.sweep(_configs()), serial)


def test_sweep_edge_cases():
    assert softtouch.sweep([]) == []
    with pytest.raises(ValueError, match="workers must be"):
        softtouch.sweep([{"duration": 0.1}], workers=0)
    with pytest.raises(ValueError, match=r"configs\[1\]: .*unknown variant `lava`"):
        softtouch.sweep([{"duration": 0.1}, {"env": "lava"}])


def test_thread_pool_executor(serial):
    with concurrent.futures.ThreadPoolExecutor(2) as ex:
        _same(softtouch.sweep(_configs(), executor=ex), serial)


def test_process_pool_executor_pickles(serial):
    with concurrent.futures.ProcessPoolExecutor(2) as ex:
        _same(softtouch.sweep(_configs()[:2], executor=ex, progress=False), serial[:2])


def test_dask_cluster(serial):
    distributed = pytest.importorskip(
        "dask.distributed", reason="dask[distributed] is not installed (pip install 'dask[distributed]')"
    )
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        ex = client.get_executor()
        _same(softtouch.sweep(_configs()[:3], executor=ex), serial[:3])


def test_ctrl_c_stops_the_sweep():
    # Long runs; SIGINT after 0.5 s must raise KeyboardInterrupt within a second or so.
    configs = [{"duration": 600.0} for _ in range(4)]
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        softtouch.sweep(configs, workers=2, progress=False)
    assert time.monotonic() - start < 5.0


def test_progress_callback_errors_propagate():
    def boom():
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        softtouch._softtouch.sweep([softtouch.load_config({"duration": 0.1})], 1, boom)
