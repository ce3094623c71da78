"""`simulate(..., live=...)`: the run served on a Foxglove WebSocket server, as
`softtouch run --live`. A client on 127.0.0.1 (subprotocol `foxglove.sdk.v1`: the
`foxglove` crate's 0.30 server refuses the older `foxglove.websocket.v1` with HTTP 400)
subscribes to `/joint_states` from the `advertise` message and receives them in order of
simulated time; Ctrl-C stops the run and closes the server; bad arguments raise."""

import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

import pytest
import websocket

import softtouch

SUBPROTOCOL = "foxglove.sdk.v1"


def free_addr():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"127.0.0.1:{s.getsockname()[1]}"


def connect(addr, alive, timeout=30.0):
    """Connects once the server is up (retrying while `alive()`), subscribed to nothing."""
    t0 = time.monotonic()
    while True:
        try:
            return websocket.create_connection(
                f"ws://{addr}", subprotocols=[SUBPROTOCOL], timeout=10
            )
        except ConnectionRefusedError:
            assert alive(), "the run ended before its server accepted a connection"
            assert time.monotonic() - t0 < timeout, "no server"
            time.sleep(0.02)


def subscribe_joint_states(ws):
    """Reads the advertisements until /joint_states is there; subscribes to it as id 7."""
    channels = {}
    while "/joint_states" not in channels:
        op, data = ws.recv_data()
        if op == websocket.ABNF.OPCODE_TEXT:
            msg = json.loads(data)
            if msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
    js = channels["/joint_states"]
    assert js["encoding"] == "json"
    assert js["schemaName"] == "foxglove.JointStates"
    sub = {"op": "subscribe", "subscriptions": [{"id": 7, "channelId": js["id"]}]}
    ws.send(json.dumps(sub))
    return channels


def joint_states(ws, until_ns):
    """Message-data frames of subscription 7 until log time `until_ns` or the close:
    `(log time ns, decoded JSON)` in arrival order."""
    out = []
    while not out or out[-1][0] < until_ns:
        try:
            op, data = ws.recv_data()
        except (websocket.WebSocketConnectionClosedException, ConnectionError):
            break
        if op == websocket.ABNF.OPCODE_CLOSE:
            break
        if op != websocket.ABNF.OPCODE_BINARY:
            continue
        assert data[0] == 1, "message data"
        sub, t = struct.unpack_from("<IQ", data, 1)
        assert sub == 7
        out.append((t, json.loads(data[13:])))
    return out


def test_simulate_live_serves_joint_states_in_order():
    addr = free_addr()
    # 20 s of simulated time at 10x: about 2 s of wall-clock time.
    box = {}

    def run():
        try:
            box["result"] = softtouch.simulate(duration=20.0, live=addr, live_speed=10.0)
        except BaseException as e:  # pragma: no cover - reported below
            box["error"] = e

    th = threading.Thread(target=run)
    th.start()
    try:
        ws = connect(addr, th.is_alive)
        channels = subscribe_joint_states(ws)
        assert {"/record", "/force_reference", "/robot_description", "/tf", "/scene"} <= set(
            channels
        )
        assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
        got = joint_states(ws, until_ns=20 * 10**9)
        ws.close()
    finally:
        th.join(timeout=60)
    assert not th.is_alive()
    assert "error" not in box, box.get("error")
    res = box["result"]
    assert len(got) > 100, len(got)
    times = [t for t, _ in got]
    assert all(b > a for a, b in zip(times, times[1:])), "in order of simulated time"
    dt_ns = round(res.config["control_dt"] * 1e9)
    assert all(b - a == dt_ns for a, b in zip(times, times[1:])), "one per control period"
    # The served states are the run's: the same link angles at the same times.
    k = {round(t * 1e9): i for i, t in enumerate(res.time)}
    for t, msg in got[:: max(1, len(got) // 20)]:
        stamp = msg["timestamp"]["sec"] * 10**9 + msg["timestamp"]["nsec"]
        assert stamp == t
        assert [j["name"] for j in msg["joints"]] == ["joint1", "joint2", "joint3"]
        i = k[t]
        for j in range(3):
            assert msg["joints"][j]["position"] == res.link_angle[i, j]


SCRIPT = r"""
import sys
import softtouch

print("ready", flush=True)
try:
    softtouch.simulate(duration=3600.0, live=sys.argv[1])
    print("finished", flush=True)
except KeyboardInterrupt:
    print("KeyboardInterrupt", flush=True)
    sys.exit(130)
"""


@pytest.mark.skipif(os.name != "posix", reason="SIGINT")
def test_ctrl_c_stops_the_live_run_and_its_server():
    addr = free_addr()
    p = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, addr],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert p.stdout is not None
        assert p.stdout.readline().strip() == "ready"
        ws = connect(addr, lambda: p.poll() is None)
        subscribe_joint_states(ws)
        assert len(joint_states(ws, until_ns=200_000_000)) > 10
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
        # The server is gone with the run: the connection closes.
        joint_states(ws, until_ns=2**63)
        ws.close()
    finally:
        if p.poll() is None:
            p.kill()
    assert "KeyboardInterrupt" in out, (out, err)
    assert p.returncode == 130, (p.returncode, err)
    assert f"live view on ws://{addr}" in err, err
    host, port = addr.rsplit(":", 1)
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection((host, int(port)), timeout=5).close()


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"live": "localhost"}, "live: localhost"),
        ({"live": "127.0.0.1:99999"}, "expected HOST:PORT"),
        ({"live": True, "live_speed": 0.0}, "live_speed: 0 is not a positive finite number"),
        ({"live": True, "live_speed": -2.0}, "live_speed: -2 is not a positive"),
        ({"live": True, "live_speed": math.nan}, "live_speed: NaN"),
        ({"live": True, "live_speed": math.inf}, "live_speed: inf"),
    ],
)
def test_bad_live_arguments_raise_value_error(kw, match):
    with pytest.raises(ValueError, match=match):
        softtouch.simulate(duration=0.1, **kw)


def test_live_address_in_use_raises_value_error():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        addr = f"127.0.0.1:{s.getsockname()[1]}"
        with pytest.raises(ValueError, match=f"live: cannot serve on {addr}"):
            softtouch.simulate(duration=0.1, live=addr)


def test_live_must_be_bool_or_address():
    with pytest.raises(TypeError, match="live must be a bool"):
        softtouch.simulate(duration=0.1, live=8765)
    assert softtouch.LIVE_ADDR == "127.0.0.1:8765"
