"""Reading softtouch MCAP logs back into numpy arrays.

The CLI writes (issue 4) ``/joint_states`` as ``foxglove.JointStates`` (named joints with
position, velocity, effort), ``/record`` (``softtouch.Record``: every field of the
simulator's record under the names of :data:`softtouch.RECORD_FIELDS`, the same as
:class:`softtouch.Result`'s arrays) and ``/force_reference``, with the scenario's
configuration as a metadata record. ``/record``'s channel metadata ``codes`` names the codes
of ``mode``, ``hold`` and ``fault`` (:meth:`Log.codes`, :meth:`Log.names`). This reader
does not depend on the exact field names: every message of a topic is flattened the same way
and stacked into arrays, so new fields appear without a change here:

- a number (or bool) field ``x`` becomes an array ``x`` of shape ``(n,)``;
- a list of numbers becomes shape ``(n, k)``;
- a nested table ``a: {b: ...}`` becomes ``a.b``; a ``{sec, nsec}`` time becomes seconds;
- a list of tables with a ``name`` (the joints of ``foxglove.JointStates``) becomes one
  ``(n, joints)`` array per field (``position``, ``velocity``, ``effort``, ...) and
  ``names`` (the joint names of the first message);
- strings become object arrays.

Each topic also gets ``log_time`` and ``publish_time`` (s). Messages are read in one pass
over the file, so a log whose writer was killed (no summary, no footer) still gives every
completed chunk with ``read_log(path, recover=True)``: ``Log.truncated`` is then true,
``Log.recovered_until`` the log time (s) of the last message read, and a warning names it.
:meth:`Log.to_pandas` gives a topic as a ``pandas.DataFrame`` indexed by time.

The file is read, decompressed, decoded and stacked in Rust (``softtouch._softtouch.read_mcap``,
the GIL released), which needs no extra package and covers the JSON messages the CLI writes.
A log it does not cover (protobuf channels, such as ``foxglove.JointStates`` written by the
foxglove SDK; lists of strings; fields of mixed types; ``NaN`` tokens; messages out of
log-time order) is read by the pure-Python reader :func:`_read_log_py` with the same rules,
which needs the ``mcap`` package (``softtouch[log]``); protobuf messages are decoded when
``mcap-protobuf-support`` is installed, otherwise the topic is listed in ``Log.skipped``.
The Rust reader lists protobuf topics (the CLI's ``/tf`` and ``/scene``, Foxglove's 3D
scene) in ``Log.skipped`` without decoding them.
"""

from __future__ import annotations

import dataclasses
import json
import os
import warnings
from typing import Any, Dict, Iterator, List, Mapping, Optional, Tuple, Union

import numpy as np

__all__ = ["Log", "code_names", "read_log"]


def code_names(codes: Any, table: Mapping[int, str]) -> np.ndarray:
    """An array of codes as names: an object array of the same shape, None where a code has
    no name in ``table`` (0 of ``hold``/``fault``, or a missing sample)."""
    a = np.asarray(codes)
    out = np.empty(a.shape, dtype=object)
    flat = out.reshape(-1)
    for i, v in enumerate(a.reshape(-1)):
        f = float(v)
        flat[i] = table.get(int(f)) if f == f else None
    return out


@dataclasses.dataclass
class Log:
    """A log read back: ``topics[topic][field]`` arrays, channel info, metadata records.

    ``truncated``: the file was damaged or cut (read with ``recover=True``);
    ``recovered_until``: then the log time of the last message read, s (None for an intact
    log, or if no message could be read)."""

    topics: Dict[str, Dict[str, np.ndarray]]
    channels: Dict[str, Dict[str, Any]]
    metadata: Dict[str, Dict[str, str]]
    skipped: Dict[str, str]
    truncated: bool
    recovered_until: Optional[float] = None

    def __getitem__(self, topic: str) -> Dict[str, np.ndarray]:
        return self.topics[topic]

    def __contains__(self, topic: object) -> bool:
        return topic in self.topics

    def __iter__(self) -> Iterator[str]:
        return iter(self.topics)

    def codes(self, topic: str = "/record") -> Dict[str, Dict[int, str]]:
        """The code tables of ``topic``'s code fields (``{"mode": {0: "position", ...},
        "hold": {...}, "fault": {...}}``) from its channel metadata ``codes`` (written by
        the CLI from the core's names); the installed softtouch's tables for a log without
        them."""
        raw = self.channels.get(topic, {}).get("metadata", {}).get("codes")
        if raw:
            return {f: {int(k): str(v) for k, v in t.items()} for f, t in json.loads(raw).items()}
        from . import _softtouch

        return {
            f["name"]: dict(f["codes"]) for f in _softtouch.RECORD_FIELDS if f["codes"] is not None
        }

    def names(self, field: str, topic: str = "/record") -> np.ndarray:
        """A code field of ``topic`` (``"mode"``, ``"hold"``, ``"fault"``) as names (object
        array, None where a code has no name: 0 = not holding, no fault)."""
        tables = self.codes(topic)
        if field not in tables:
            raise ValueError(f"{field!r} is not a code field of {topic} (one of {sorted(tables)})")
        return code_names(self.topics[topic][field], tables[field])

    @property
    def joint_names(self) -> List[str]:
        """The joint names of ``/joint_states`` (``joints.names``); empty without them."""
        names = self.topics.get("/joint_states", {}).get("joints.names")
        return [] if names is None else [str(n) for n in names]

    def to_pandas(self, topic: str = "/record") -> Any:
        """``topic`` as a ``pandas.DataFrame`` indexed by its ``time`` field (s; the log time
        for a topic without one), one column per field; a field of shape ``(n, k)`` becomes
        ``k`` columns ``"<field>.<joint>"`` (joint names from ``/joint_states`` when ``k`` is
        their number, else ``"<field>.<i>"``). For the CLI's ``/record`` the columns are
        those of ``Result.to_pandas()``. Needs pandas (``pip install softtouch[pandas]``)."""
        try:
            import pandas as pd  # type: ignore[import-untyped,unused-ignore]
        except ImportError as e:  # pragma: no cover - exercised only without pandas
            raise ImportError("Log.to_pandas() needs pandas: pip install softtouch[pandas]") from e
        if topic not in self.topics:
            raise ValueError(f"no topic {topic!r} in this log (topics: {sorted(self.topics)})")
        cols = self.topics[topic]
        key = "time" if "time" in cols else "timestamp" if "timestamp" in cols else "log_time"
        index = cols[key]
        n = len(index)
        joints = self.joint_names
        out: Dict[str, np.ndarray] = {}
        for name, a in cols.items():
            if name in (key, "log_time", "publish_time") or a.ndim == 0 or a.shape[0] != n:
                continue
            if a.ndim == 1:
                out[name] = a
            elif a.ndim == 2:
                labels = joints if a.shape[1] == len(joints) else [str(i) for i in range(a.shape[1])]
                for j, label in enumerate(labels):
                    out[f"{name}.{label}"] = a[:, j]
        return pd.DataFrame(out, index=pd.Index(index, name="time"))

    @property
    def config_toml(self) -> Optional[str]:
        """The scenario configuration, if a metadata record carries one as TOML."""
        for rec in self.metadata.values():
            for key in ("toml", "config", "config_toml", "scenario"):
                if key in rec:
                    return rec[key]
        return None


def _flatten(value: Any, prefix: str, out: Dict[str, Any]) -> None:
    if isinstance(value, Mapping):
        keys = set(value)
        if keys and keys <= {"sec", "nsec", "seconds", "nanos"} and len(keys) == 2:
            sec = value.get("sec", value.get("seconds", 0))
            nsec = value.get("nsec", value.get("nanos", 0))
            out[prefix.rstrip(".")] = float(sec) + float(nsec) * 1e-9
            return
        for k, v in value.items():
            _flatten(v, f"{prefix}{k}.", out)
        return
    key = prefix.rstrip(".")
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, Mapping) for v in value):
            if all("name" in v for v in value):
                out[f"{prefix}names"] = tuple(str(v["name"]) for v in value)
            fields: List[str] = []
            for v in value:
                for f in v:
                    if f != "name" and f not in fields:
                        fields.append(f)
            for f in fields:
                out[f"{prefix}{f}"] = [_number(v.get(f)) for v in value]
            return
        out[key] = [_number(v) for v in value]
        return
    out[key] = value


def _number(v: Any) -> Any:
    if v is None:
        return float("nan")
    return v


def _stack(rows: List[Any]) -> np.ndarray:
    first = rows[0]
    if isinstance(first, tuple):  # names: constant per log; keep the first message's
        return np.asarray(first, dtype=object)
    if isinstance(first, str):
        return np.asarray(rows, dtype=object)
    try:
        if isinstance(first, bool):
            return np.asarray(rows, dtype=bool)
        if isinstance(first, list):
            width = max(len(r) for r in rows)
            a = np.full((len(rows), width), np.nan)
            for i, r in enumerate(rows):
                a[i, : len(r)] = np.asarray(r, dtype=np.float64)
            return a
        return np.asarray(rows, dtype=np.float64)
    except (TypeError, ValueError):
        return np.asarray(rows, dtype=object)


def _protobuf_decoder(schema: Any) -> Optional[Any]:
    try:
        from mcap_protobuf.decoder import DecoderFactory  # type: ignore[import-not-found,import-untyped,unused-ignore]
    except ImportError:
        return None
    return DecoderFactory().decoder_for("protobuf", schema)


def _proto_to_dict(msg: Any) -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    for field, value in msg.ListFields():
        if field.message_type is not None and field.message_type.full_name == "google.protobuf.Timestamp":
            out[field.name] = {"sec": value.seconds, "nsec": value.nanos}
        elif field.message_type is not None:
            if field.label == field.LABEL_REPEATED:
                out[field.name] = [_proto_to_dict(v) for v in value]
            else:
                out[field.name] = _proto_to_dict(value)
        elif field.label == field.LABEL_REPEATED:
            out[field.name] = list(value)
        else:
            out[field.name] = value
    return out


def _recovered_until(
    path: Union[str, "os.PathLike[str]"], topics: Mapping[str, Mapping[str, np.ndarray]], damage: str
) -> Optional[float]:
    """The log time (s) of the last message read from a damaged log, with a warning naming it
    (and the damage)."""
    last = [float(np.max(c["log_time"])) for c in topics.values() if len(c.get("log_time", ())) > 0]
    n = sum(len(c["log_time"]) for c in topics.values() if "log_time" in c)
    until = max(last) if last else None
    read = f"read up to t = {until:.6g} s ({n} messages)" if until is not None else "no message could be read"
    warnings.warn(
        f"{os.fspath(path)}: corrupt or truncated MCAP log ({damage}): {read}; the rest is lost",
        RuntimeWarning,
        stacklevel=3,
    )
    return until


def read_log(path: Union[str, "os.PathLike[str]"], recover: bool = False) -> Log:
    """Reads a softtouch MCAP log into numpy arrays (see the module docs).

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a file that is not
    MCAP, and for a file that is corrupt or truncated (a record that does not decode, or no
    footer at the end: a killed writer's ``.part``) unless ``recover=True``: then the
    records before the damage are returned with ``Log.truncated`` true and
    ``Log.recovered_until`` the log time of the last message read (s), and a
    ``RuntimeWarning`` says up to which time the log was read. Softtouch's own logs are read
    in Rust; others may need ``pip install mcap`` (see the module docs).
    """
    with open(path, "rb"):  # the errors of open() for a missing or unreadable file
        pass
    from . import _softtouch

    r = _softtouch.read_mcap(os.fspath(path))
    if r["unsupported"] is not None:
        return _read_log_py(path, recover)
    if r["not_mcap"] is not None:
        raise ValueError(f"{os.fspath(path)}: not an MCAP file ({r['not_mcap']})")
    damage = r["damage"] or ("" if r["footer"] else "no footer: the file ends early")
    truncated = bool(damage)
    if truncated and not recover:
        raise ValueError(
            f"{os.fspath(path)}: corrupt or truncated MCAP log ({damage}; "
            f"{r['n_messages']} messages before the damage); pass recover=True to read them"
        )
    topics: Dict[str, Dict[str, np.ndarray]] = {
        topic: {k: np.asarray(v, dtype=object) if isinstance(v, list) else v for k, v in cols.items()}
        for topic, cols in r["topics"].items()
    }
    until = _recovered_until(path, topics, damage) if truncated else None
    return Log(
        topics=topics,
        channels=r["channels"],
        metadata=r["metadata"],
        skipped=dict(r["skipped"]),
        truncated=truncated,
        recovered_until=until,
    )


def _read_log_py(path: Union[str, "os.PathLike[str]"], recover: bool = False) -> Log:
    """The pure-Python reader (the ``mcap`` package's StreamReader and ``json.loads`` per
    message): :func:`read_log`'s fallback for logs the Rust reader does not cover, and the
    reference it is tested against. Same results and errors as :func:`read_log`.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a file that is not
    MCAP, and for a file that is corrupt or truncated (a record that does not decode, or no
    footer at the end: a killed writer's ``.part``) unless ``recover=True``: then the
    records before the damage are returned with ``Log.truncated`` true and
    ``Log.recovered_until`` set, with a warning. Needs ``pip install mcap`` (or
    ``softtouch[log]``).
    """
    try:
        from mcap.exceptions import McapError
        from mcap.records import Channel, Footer, Message, Metadata, Schema
        from mcap.stream_reader import StreamReader
    except ImportError as e:  # pragma: no cover - exercised only without mcap
        raise ImportError("read_log() needs the mcap package: pip install mcap") from e

    schemas: Dict[int, Any] = {}
    channels: Dict[int, Any] = {}
    decoders: Dict[int, Any] = {}
    rows: Dict[str, List[Tuple[int, int, Dict[str, Any]]]] = {}
    metadata: Dict[str, Dict[str, str]] = {}
    skipped: Dict[str, str] = {}
    truncated = False
    damage = ""
    seen_any = False
    seen_footer = False
    with open(path, "rb") as f:
        # A chunk whose CRC does not match is damage (not garbage read as messages).
        reader = StreamReader(f, validate_crcs=True)
        records = reader.records
        while True:
            try:
                rec = next(records)
            except StopIteration:
                break
            except (McapError, EOFError, ValueError, OSError) as e:
                if not seen_any:
                    raise ValueError(f"{os.fspath(path)}: not an MCAP file ({e})") from None
                truncated, damage = True, f"{type(e).__name__}: {e}"
                break
            except Exception as e:  # a half-written record: struct or decompression errors
                if not seen_any:
                    raise ValueError(f"{os.fspath(path)}: not an MCAP file ({e})") from None
                truncated, damage = True, f"{type(e).__name__}: {e}"
                break
            seen_any = True
            if isinstance(rec, Footer):
                seen_footer = True
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Metadata):
                metadata[rec.name] = dict(rec.metadata)
            elif isinstance(rec, Message):
                ch = channels.get(rec.channel_id)
                if ch is None:
                    continue
                msg = _decode(ch, schemas.get(ch.schema_id), rec.data, decoders, skipped)
                if msg is None:
                    continue
                flat: Dict[str, Any] = {}
                _flatten(msg, "", flat)
                rows.setdefault(ch.topic, []).append((rec.log_time, rec.publish_time, flat))

    if not truncated and not seen_footer:
        truncated, damage = True, "no footer: the file ends early"
    if truncated and not recover:
        n = sum(len(m) for m in rows.values())
        raise ValueError(
            f"{os.fspath(path)}: corrupt or truncated MCAP log ({damage or 'unknown'}; "
            f"{n} messages before the damage); pass recover=True to read them"
        )
    topics: Dict[str, Dict[str, np.ndarray]] = {}
    for topic, msgs in rows.items():
        msgs.sort(key=lambda m: m[0])
        cols: Dict[str, np.ndarray] = {
            "log_time": np.asarray([m[0] for m in msgs], dtype=np.float64) * 1e-9,
            "publish_time": np.asarray([m[1] for m in msgs], dtype=np.float64) * 1e-9,
        }
        keys: List[str] = []
        for _, _, flat in msgs:
            for k in flat:
                if k not in keys:
                    keys.append(k)
        for k in keys:
            vals = [flat.get(k) for _, _, flat in msgs]
            present = [v for v in vals if v is not None]
            if not present:
                continue
            if len(present) != len(vals):
                filler: Any = float("nan") if not isinstance(present[0], (str, tuple, list)) else present[0]
                vals = [filler if v is None else v for v in vals]
            cols[k] = _stack(vals)
        topics[topic] = cols
    info: Dict[str, Dict[str, Any]] = {}
    for ch in channels.values():
        sc = schemas.get(ch.schema_id)
        info[ch.topic] = {
            "schema": sc.name if sc is not None else "",
            "schema_encoding": sc.encoding if sc is not None else "",
            "message_encoding": ch.message_encoding,
            "metadata": dict(ch.metadata),
            "count": len(rows.get(ch.topic, [])),
        }
    until = _recovered_until(path, topics, damage or "unknown") if truncated else None
    return Log(
        topics=topics,
        channels=info,
        metadata=metadata,
        skipped=skipped,
        truncated=truncated,
        recovered_until=until,
    )


def _decode(
    ch: Any, schema: Any, data: bytes, decoders: Dict[int, Any], skipped: Dict[str, str]
) -> Optional[Dict[str, Any]]:
    enc = ch.message_encoding
    if enc == "json":
        try:
            msg = json.loads(data)
        except ValueError as e:
            skipped[ch.topic] = f"bad JSON message: {e}"
            return None
        return msg if isinstance(msg, dict) else {"value": msg}
    if enc == "protobuf" and schema is not None:
        if ch.id not in decoders:
            decoders[ch.id] = _protobuf_decoder(schema)
        dec = decoders[ch.id]
        if dec is None:
            skipped[ch.topic] = "protobuf: install mcap-protobuf-support to decode"
            return None
        return _proto_to_dict(dec(data))
    skipped[ch.topic] = f"unsupported message encoding {enc!r}"
    return None
