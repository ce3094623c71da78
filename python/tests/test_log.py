"""read_log on logs written here with the mcap Python writer in the shape the CLI writes
(issue 4): foxglove.JointStates and JSON custom channels, config as metadata."""

import json

import numpy as np
import pytest

import softtouch

mcap_writer = pytest.importorskip("mcap.writer", reason="the mcap package is not installed")

TOPICS = {
    "/joint_states": "foxglove.JointStates",
    "/external_torque/estimated": "softtouch.JointTorques",
    "/external_torque/true": "softtouch.JointTorques",
    "/mode": "softtouch.Modes",
    "/current_command": "softtouch.JointCurrents",
    "/controller": "softtouch.ControllerTerms",
    "/environment": "softtouch.Environment",
}


def write_log(path, r, every=10, chunk_size=1024 * 1024, finish=True, skip=()):
    f = open(path, "wb")
    w = mcap_writer.Writer(f, chunk_size=chunk_size)
    w.start(profile="", library="softtouch-test")
    ch = {}
    for topic, schema in TOPICS.items():
        if topic in skip:
            continue
        sid = w.register_schema(name=schema, encoding="jsonschema", data=b"{}")
        ch[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
    w.add_metadata("scenario", {"toml": r.config_toml})
    names = r.joint_names
    for k in range(0, len(r), every):
        t = r.time[k]
        ns = int(round(t * 1e9))
        ts = {"sec": ns // 10**9, "nsec": ns % 10**9}
        msgs = {
            "/joint_states": {
                "timestamp": ts,
                "joints": [
                    {
                        "name": n,
                        "position": r.link_angle[k, j],
                        "velocity": r.link_speed[k, j],
                        "effort": r.contact_torque[k, j],
                    }
                    for j, n in enumerate(names)
                ],
            },
            "/external_torque/estimated": {"timestamp": ts, "torque": r.est_external_torque[k].tolist()},
            "/external_torque/true": {"timestamp": ts, "torque": r.contact_torque[k].tolist()},
            "/mode": {"timestamp": ts, "mode": [softtouch.MODES[int(m)] for m in r.mode[k]], "code": r.mode[k].tolist()},
            "/current_command": {"timestamp": ts, "current": r.current_command[k].tolist()},
            "/controller": {
                "timestamp": ts,
                "w_int": r.w_int[k], "w_ffb": r.w_ffb[k], "w_pfb": r.w_pfb[k],
                "brake": r.brake[k], "speed_ref": r.speed_ref[k],
            },
            "/environment": {
                "timestamp": ts,
                "contact_force": r.contact_force[k],
                "plate": {"deflection": r.plate_deflection[k], "penetration": r.penetration[k]},
                "in_contact": bool(r.contact_force[k] > 0),
            },
        }
        for topic, m in msgs.items():
            if topic in skip:
                continue
            w.add_message(ch[topic], log_time=ns, publish_time=ns, data=json.dumps(m).encode(), sequence=k)
    if finish:
        w.finish()
    else:
        f.flush()
    f.close()


@pytest.fixture(scope="module")
def run():
    return softtouch.simulate("concrete", "proposed", duration=5.0)


def test_read_log_round_trip(tmp_path, run):
    p = tmp_path / "run.mcap"
    write_log(p, run)
    log = softtouch.read_log(p)
    assert not log.truncated and log.skipped == {}
    assert set(log.topics) == set(TOPICS)
    n = len(run) // 10
    js = log["/joint_states"]
    assert log.channels["/joint_states"]["schema"] == "foxglove.JointStates"
    assert log.channels["/joint_states"]["count"] == n
    assert list(js["joints.names"]) == run.joint_names
    np.testing.assert_allclose(js["joints.position"], run.link_angle[::10])
    np.testing.assert_allclose(js["joints.velocity"], run.link_speed[::10])
    np.testing.assert_allclose(js["joints.effort"], run.contact_torque[::10])
    np.testing.assert_allclose(js["timestamp"], run.time[::10], atol=1e-9)
    np.testing.assert_allclose(js["log_time"], run.time[::10], atol=1e-9)
    est = log["/external_torque/estimated"]["torque"]
    assert est.shape == (n, 3)
    np.testing.assert_allclose(est, run.est_external_torque[::10])
    assert log["/mode"]["mode"].shape == (n, 3)
    np.testing.assert_array_equal(log["/mode"]["code"], run.mode[::10])
    np.testing.assert_allclose(log["/controller"]["w_int"], run.w_int[::10])
    env = log["/environment"]
    np.testing.assert_allclose(env["plate.deflection"], run.plate_deflection[::10])
    assert env["in_contact"].dtype == bool
    assert log.config_toml == run.config_toml
    assert softtouch.load_config(log.config_toml) == run.config_toml


def test_read_log_of_a_killed_writer(tmp_path, run):
    p = tmp_path / "killed.mcap"
    write_log(p, run, chunk_size=16 * 1024, finish=False)
    data = p.read_bytes()
    # Cut inside a chunk record (a fixed 100 bytes from the end can fall after the last
    # complete chunk, depending on the messages' sizes).
    p.write_bytes(data[: len(data) * 3 // 4])
    with pytest.raises(ValueError, match="corrupt or truncated MCAP log.*recover=True"):
        softtouch.read_log(p)
    log = softtouch.read_log(p, recover=True)
    assert log.truncated
    js = log["/joint_states"]
    assert 0 < len(js["log_time"]) < len(run) // 10
    k = len(js["log_time"])
    np.testing.assert_allclose(js["joints.position"], run.link_angle[::10][:k])


def test_read_log_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        softtouch.read_log(tmp_path / "none.mcap")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"this is not an mcap file")
    with pytest.raises(ValueError, match="not an MCAP file"):
        softtouch.read_log(bad)


def test_read_log_raises_on_corrupt_or_cut_files(tmp_path, run):
    p = tmp_path / "ok.mcap"
    write_log(p, run, chunk_size=16 * 1024)
    data = p.read_bytes()
    assert not softtouch.read_log(p).truncated
    cases = {
        # Garbage over the middle (two writers interleaving one file).
        "garbled": data[: len(data) // 2] + bytes(range(256)) * 8 + data[len(data) // 2 + 2048 :],
        # Cut at a record boundary is still cut: no footer.
        "cut": data[: len(data) // 3],
        # Only the header's magic.
        "magic": data[:8],
    }
    for name, blob in cases.items():
        q = tmp_path / f"{name}.mcap"
        q.write_bytes(blob)
        with pytest.raises(ValueError, match="corrupt or truncated|not an MCAP file"):
            softtouch.read_log(q)
        if name != "magic":
            log = softtouch.read_log(q, recover=True)
            assert log.truncated, name


def assert_same_log(new, old):
    """Bit-equal: the same topics, fields (in order), dtypes, shapes and bytes."""
    assert list(new.topics) == list(old.topics)
    for topic in old.topics:
        assert list(new[topic]) == list(old[topic]), topic
        for k, y in old[topic].items():
            x = new[topic][k]
            assert (x.dtype, x.shape) == (y.dtype, y.shape), (topic, k)
            if y.dtype == object:
                assert x.tolist() == y.tolist(), (topic, k)
            else:
                assert x.tobytes() == y.tobytes(), (topic, k)
    assert (new.channels, new.metadata, new.skipped, new.truncated, new.recovered_until) == (
        old.channels, old.metadata, old.skipped, old.truncated, old.recovered_until)


def test_rust_reader_matches_the_python_reader(tmp_path, run):
    from softtouch import _softtouch
    from softtouch.log import _read_log_py

    # Without /mode's lists of strings, the Rust reader covers the log: joint tables,
    # {sec, nsec} times, nested tables, bools, lists.
    p = tmp_path / "rust.mcap"
    write_log(p, run, skip=("/mode",), chunk_size=16 * 1024)
    assert _softtouch.read_mcap(str(p))["unsupported"] is None
    assert_same_log(softtouch.read_log(p), _read_log_py(p))
    cut = tmp_path / "rust-cut.mcap"
    cut.write_bytes(p.read_bytes()[: p.stat().st_size * 3 // 4])
    assert_same_log(softtouch.read_log(cut, recover=True), _read_log_py(cut, recover=True))
    # With them it falls back to the Python reader, with the same result.
    q = tmp_path / "mode.mcap"
    write_log(q, run)
    assert _softtouch.read_mcap(str(q))["unsupported"]
    assert_same_log(softtouch.read_log(q), _read_log_py(q))


def test_rust_reader_edge_cases(tmp_path):
    """Messages the flattening rules treat specially, each against the Python reader."""
    from softtouch.log import _read_log_py

    msgs = [
        {"a": 1, "b": True, "t": {"sec": 3, "nsec": 5}, "l": [1, None, 2.5], "s": "x", "n": None},
        {"a": 2.5, "b": False, "t": {"seconds": 1, "nanos": 7}, "l": [True], "s": "y", "e": {}},
        {"b": 0, "j": [{"name": "q1", "p": 1}, {"name": "q2", "v": None}], "l": [], "z": None},
        {"a": None, "j": [{"p": 3}], "s": "z", "dup": 1},
        [1, 2, 3],
    ]
    p = tmp_path / "edge.mcap"
    with open(p, "wb") as f:
        w = mcap_writer.Writer(f)
        w.start(profile="", library="softtouch-test")
        sid = w.register_schema(name="x", encoding="jsonschema", data=b"{}")
        c = w.register_channel(topic="/x", message_encoding="json", schema_id=sid, metadata={"k": "v"})
        for i, m in enumerate(msgs):
            data = json.dumps(m).encode()
            if i == 3:
                data = data.replace(b', "dup": 1}', b', "dup": 1, "dup": 2}')
            w.add_message(c, log_time=i, publish_time=2 * i, data=data)
        w.add_metadata("m", {"a": "b"})
        w.finish()
    from softtouch import _softtouch

    assert _softtouch.read_mcap(str(p))["unsupported"] is None
    assert_same_log(softtouch.read_log(p), _read_log_py(p))
