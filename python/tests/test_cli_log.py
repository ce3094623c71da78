"""A log written by the real `softtouch` CLI, read back with the `mcap` package and with
`softtouch.read_log`, matches the same scenario run through `softtouch.simulate`.

Needs the CLI binary: `scripts/test_python.sh` passes it as `SOFTTOUCH_CLI` (built by the
Rust test step); without it the test fails rather than skips, so CI cannot lose it.
"""

import os
import subprocess
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

import softtouch

TOPICS = {
    "/joint_states",
    "/external_torque/estimated",
    "/external_torque/true",
    "/force_reference",
    "/mode",
    "/current_command",
    "/controller",
    "/environment",
}


def write_log(tmp_path: Path) -> Path:
    cli = os.environ.get("SOFTTOUCH_CLI")
    assert cli, "set SOFTTOUCH_CLI to the built softtouch binary (scripts/test_python.sh does)"
    out = tmp_path / "run.mcap"
    subprocess.run(
        [cli, "run", "--env", "styrofoam", "--method", "proposed", "--duration", "2", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    return out


def test_cli_log_has_every_channel_at_the_control_rate(tmp_path):
    path = write_log(tmp_path)
    counts: dict[str, int] = {}
    schemas: dict[str, str] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, _message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            schemas[channel.topic] = schema.name
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert set(counts) == TOPICS
    assert all(n == 2000 for n in counts.values()), counts  # 2 s at 1 kHz
    assert schemas["/joint_states"] == "foxglove.JointStates"
    assert 'env = "styrofoam"' in metadata["scenario"]["config"]


def test_cli_log_values_match_simulate(tmp_path):
    path = write_log(tmp_path)
    log = softtouch.read_log(path)
    result = softtouch.simulate(env="styrofoam", method="proposed", duration=2.0)
    true_torque = np.asarray(log.topics["/external_torque/true"]["torque"])
    est_torque = np.asarray(log.topics["/external_torque/estimated"]["torque"])
    assert true_torque.shape == (2000, 3)
    np.testing.assert_array_equal(true_torque, result.true_external_torque)
    np.testing.assert_array_equal(est_torque, result.est_external_torque)
