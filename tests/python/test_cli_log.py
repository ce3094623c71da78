"""A log written by the real `softtouch` CLI, read back with the `mcap` package and with
`softtouch.read_log`, matches the same scenario run through `softtouch.simulate`.

Needs the CLI binary: `scripts/test_python.sh` passes it as `SOFTTOUCH_CLI` (built by the
Rust test step); without it the test fails rather than skips, so CI cannot lose it.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import softtouch

TOPICS = {"/joint_states", "/record", "/force_reference"}
# The 3D scene for Foxglove's 3D panel: the URDF once, /tf and /scene (protobuf) at 100 Hz.
SCENE_TOPICS = {"/robot_description", "/tf", "/scene"}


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
    assert set(counts) == TOPICS | SCENE_TOPICS
    assert all(counts[t] == 2000 for t in TOPICS), counts  # 2 s at 1 kHz
    assert counts["/robot_description"] == 1
    assert counts["/tf"] == counts["/scene"] >= 200, counts
    assert schemas["/joint_states"] == "foxglove.JointStates"
    assert schemas["/record"] == "softtouch.Record"
    assert 'env = "styrofoam"' in metadata["scenario"]["config"]


def test_cli_log_values_match_simulate(tmp_path):
    path = write_log(tmp_path)
    log = softtouch.read_log(path)
    result = softtouch.simulate(env="styrofoam", method="proposed", duration=2.0)
    rec = log.topics["/record"]
    assert rec["contact_torque"].shape == (2000, 3)
    # Every schema field, value for value, under the same name as the Result's array.
    for f in softtouch.RECORD_FIELDS:
        np.testing.assert_array_equal(rec[f["name"]], getattr(result, f["name"]), err_msg=f["name"])
    np.testing.assert_array_equal(log.names("mode"), result.mode_names)
    np.testing.assert_array_equal(log.names("hold"), result.hold_names)
    np.testing.assert_array_equal(log.names("fault"), result.fault_names)
    # The same DataFrame as the Result's (the log stores the codes as numbers).
    pd = pytest.importorskip("pandas")
    frame = log.to_pandas()
    pd.testing.assert_frame_equal(frame, result.to_pandas(), check_dtype=False)
    assert frame.index.name == "time" and frame.shape == (2000, len(result.to_pandas().columns))
    with pytest.raises(ValueError, match="no topic '/none'"):
        log.to_pandas("/none")


def test_cli_log_record_has_exactly_the_schema_fields(tmp_path):
    path = write_log(tmp_path)
    log = softtouch.read_log(path)
    names = [f["name"] for f in softtouch.RECORD_FIELDS]
    assert set(log["/record"]) - {"log_time", "publish_time"} == set(names)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    (schema,) = [s for s in summary.schemas.values() if s.name == "softtouch.Record"]
    assert sorted(json.loads(schema.data)["properties"]) == sorted(names)
    # The log's code names are the package's (both from the core).
    codes = log.codes()
    assert codes["mode"] == dict(enumerate(softtouch.MODES))
    assert codes["hold"] == softtouch.HOLD_REASONS and codes["fault"] == softtouch.FAULTS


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
    assert new.channels == old.channels
    assert new.metadata == old.metadata
    assert new.skipped == old.skipped
    assert new.truncated == old.truncated
    assert new.recovered_until == old.recovered_until


def test_rust_reader_matches_the_pure_python_reader(tmp_path):
    from softtouch import _softtouch
    from softtouch.log import _read_log_py

    path = write_log(tmp_path)
    # The CLI's log is covered by the Rust reader (no fallback to the Python one); the 3D
    # scene's protobuf topics are listed as skipped, not decoded.
    r = _softtouch.read_mcap(str(path))
    assert r["unsupported"] is None
    assert set(r["skipped"]) == {"/tf", "/scene"}
    assert_same_log(softtouch.read_log(path), _read_log_py(path))
    # Damaged copies: the same error without recover=True, the same records with it.
    data = path.read_bytes()
    cases = {
        "cut": data[: len(data) * 3 // 4],
        "garbled": data[: len(data) // 2] + bytes(range(256)) * 8 + data[len(data) // 2 + 2048 :],
        "no_footer": data[: data.rfind(b"\x89MCAP0\r\n") - 8],
    }
    full = softtouch.read_log(path)
    assert full.recovered_until is None and not full.truncated
    for name, blob in cases.items():
        q = tmp_path / f"{name}.mcap"
        q.write_bytes(blob)
        for read in (softtouch.read_log, _read_log_py):
            with pytest.raises(ValueError, match="corrupt or truncated MCAP log.*recover=True"):
                read(q)
        with pytest.warns(RuntimeWarning, match=r"read up to t = [0-9.]+ s") as w:
            new = softtouch.read_log(q, recover=True)
        with pytest.warns(RuntimeWarning):
            old = _read_log_py(q, recover=True)
        assert new.truncated, name
        assert_same_log(new, old)
        # Up to which time: the last message read, named in the warning; every record up
        # to it is the intact log's.
        until = new.recovered_until
        assert until is not None and f"t = {until:.6g} s" in str(w[0].message), name
        rec = new["/record"]
        assert until == rec["log_time"].max() and 0.0 < until < 2.0 + 1e-6, (name, until)
        k = len(rec["time"])
        np.testing.assert_array_equal(rec["contact_torque"], full["/record"]["contact_torque"][:k])
        if name == "no_footer":  # every message is there, only the end of the file is gone
            assert k == 2000 and abs(until - 2.0) < 1e-6
        else:
            assert k < 2000 and until < 2.0, (name, k)


def test_read_log_of_a_cli_log_needs_no_mcap_package(tmp_path):
    path = write_log(tmp_path)
    code = (
        "import sys; sys.modules['mcap'] = None; import softtouch; "
        f"log = softtouch.read_log({str(path)!r}); "
        "assert len(log['/record']['time']) == 2000 and not log.truncated"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
