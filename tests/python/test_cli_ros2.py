"""`softtouch run --log-format ros2` writes a ROS 2 bag: read back with the ROS 2 decoder of
the `mcap-ros2-support` package (no ROS install), its values are the JSON log's of the same
run (same seed), its channels CDR with rosbag2's `ros2msg` schemas.

Needs the CLI binary in `SOFTTOUCH_CLI`, as `test_cli_log.py`.
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

import softtouch

TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/wrench/estimate": "geometry_msgs/msg/WrenchStamped",
    "/wrench/true": "geometry_msgs/msg/WrenchStamped",
    "/mode": "std_msgs/msg/UInt8MultiArray",
}
# Dependencies each schema's text must carry after rosbag2's delimiter.
DEPENDENCIES = {
    "sensor_msgs/msg/JointState": ["std_msgs/Header", "builtin_interfaces/Time"],
    "geometry_msgs/msg/WrenchStamped": [
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "geometry_msgs/Wrench",
        "geometry_msgs/Vector3",
    ],
    "std_msgs/msg/UInt8MultiArray": ["std_msgs/MultiArrayLayout", "std_msgs/MultiArrayDimension"],
}
# The bundled arm's lever from joint3 to the tool tip: tool_mount 0.40 m + tool_tip_joint
# 0.12 m along the forearm's x (urdf/arm3.urdf); the tool tip's frame has the forearm's axes.
LEVER = 0.52
# Contact at 3.4 s: 4 s covers the impact and the switch to force control.
ARGS = ["--env", "concrete", "--method", "proposed", "--duration", "4", "--seed", "7"]
STEPS = 4000


def run(out: Path, *extra: str) -> Path:
    cli = os.environ.get("SOFTTOUCH_CLI")
    assert cli, "set SOFTTOUCH_CLI to the built softtouch binary (scripts/test_python.sh does)"
    subprocess.run([cli, "run", *ARGS, "--out", str(out), *extra], check=True, capture_output=True)
    return out


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """The JSON log and the bag (read back) of the same run."""
    d = tmp_path_factory.mktemp("ros2")
    return run(d / "run.mcap"), read_bag(run(d / "bag.mcap", "--log-format", "ros2"))


def read_bag(path: Path):
    """Per topic: the decoded messages, their log times (ns) and raw bytes; the summary,
    header and metadata."""
    msgs: dict[str, list] = {t: [] for t in TYPES}
    times: dict[str, list] = {t: [] for t in TYPES}
    raw: dict[str, list] = {t: [] for t in TYPES}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            msgs[channel.topic].append(decoded)
            times[channel.topic].append(message.log_time)
            raw[channel.topic].append(message.data)
        summary = reader.get_summary()
        header = reader.get_header()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return msgs, times, raw, summary, header, metadata


def test_bag_is_cdr_with_ros2msg_schemas(logs):
    _msgs, _times, raw, summary, header, metadata = logs[1]
    assert header.profile == "ros2"
    topics = {c.topic: c for c in summary.channels.values()}
    assert set(topics) == set(TYPES)
    sep = "\n" + "=" * 80 + "\nMSG: "
    for topic, channel in topics.items():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == "cdr", topic
        assert (schema.name, schema.encoding) == (TYPES[topic], "ros2msg"), topic
        text = schema.data.decode()
        deps = [part.split("\n", 1)[0] for part in text.split(sep)[1:]]
        assert deps == DEPENDENCIES[schema.name], topic
        # Little-endian CDR: the encapsulation header 00 01 00 00 before each message.
        assert len(raw[topic]) == STEPS, topic
        assert all(m[:4] == b"\x00\x01\x00\x00" for m in raw[topic]), topic
    codes = json.loads(topics["/mode"].metadata["codes"])
    assert codes["mode"] == {str(k): v for k, v in enumerate(softtouch.MODES)}
    # The same metadata records as the JSON log.
    assert set(metadata) == {"scenario", "result"}
    assert "seed = 7" in metadata["scenario"]["config"]
    assert metadata["result"]["interrupted"] == "false"


def test_bag_values_are_the_json_logs(logs):
    run_json, (msgs, times, _raw, _summary, _header, metadata) = logs
    log = softtouch.read_log(run_json)
    js, rec = log["/joint_states"], log["/record"]
    with open(run_json, "rb") as f:
        json_times = [m.log_time for _s, _c, m in make_reader(f).iter_messages(topics=["/record"])]
    assert metadata == log.metadata

    for topic in TYPES:
        assert times[topic] == json_times, topic
    states = msgs["/joint_states"]
    stamps = [s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for s in states]
    assert stamps == json_times
    assert all(s.name == list(js["joints.names"]) for s in states)
    assert {s.header.frame_id for s in states} == {""}
    for field in ("position", "velocity", "effort"):
        got = np.array([getattr(s, field) for s in states])
        np.testing.assert_array_equal(got, js[f"joints.{field}"], err_msg=field)

    modes = np.array([list(m.data) for m in msgs["/mode"]])
    np.testing.assert_array_equal(modes, rec["mode"])
    assert {(d.label, d.size, d.stride) for m in msgs["/mode"] for d in m.layout.dim} == {("joint", 3, 3)}
    assert 1 in modes[:, 2], "the run reaches force control"

    # The wrench at the tool: the touching joint's torque (joint3, the log's sign tau = -J^T F)
    # as a force along the tool tip frame's z, F_z = -tau / lever; no torque about the tip.
    for topic, torque in (("/wrench/true", "contact_torque"), ("/wrench/estimate", "est_external_torque")):
        ws = msgs[topic]
        assert {w.header.frame_id for w in ws} == {"tool_tip"}
        assert [w.header.stamp.sec * 10**9 + w.header.stamp.nanosec for w in ws] == json_times
        force = np.array([[w.wrench.force.x, w.wrench.force.y, w.wrench.force.z] for w in ws])
        moment = np.array([[w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z] for w in ws])
        tau = rec[torque][:, 2]
        np.testing.assert_allclose(force[:, 2], -tau / LEVER, rtol=1e-12, atol=1e-12, err_msg=topic)
        np.testing.assert_allclose(force[:, :2], 0.0, atol=1e-9, err_msg=topic)
        np.testing.assert_array_equal(moment, 0.0, err_msg=topic)
    # The true wrench is the contact force: its magnitude is the log's contact_force.
    true = np.array([[w.wrench.force.x, w.wrench.force.y, w.wrench.force.z] for w in msgs["/wrench/true"]])
    touching = rec["contact_force"] > 1.0
    assert touching.sum() > 100
    np.testing.assert_allclose(
        np.linalg.norm(true[touching], axis=1), rec["contact_force"][touching], rtol=1e-5
    )
