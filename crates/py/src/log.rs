//! `read_mcap`: the fast path of `softtouch.read_log`. Reads an MCAP log in one pass (the
//! GIL released), decodes its JSON messages and stacks them into columns with exactly the
//! rules of the pure-Python reader (`softtouch.log._read_log_py`), so both return the same
//! arrays bit for bit. Whatever those rules would not turn into a plain float/bool/string
//! column (protobuf channels, lists of strings, mixed types, `NaN` tokens, messages out of
//! log-time order, ...) makes it answer `{"unsupported": reason}`, and the Python layer
//! then reads the file with the pure-Python reader. Protobuf channels (the CLI's `/tf` and
//! `/scene`) are not decoded: their topics are listed in `skipped`, as the pure-Python
//! reader lists them when `mcap-protobuf-support` is not installed.

use std::borrow::Cow;
use std::collections::HashMap;
use std::fmt;
use std::io::Read;

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use numpy::ndarray::{Array1, Array2};
use numpy::IntoPyArray;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde::de::{Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};

/// A JSON value as Python's `json.loads` sees it: objects keep their keys' order, a repeated
/// key keeps its first position and its last value. Keys borrow from the message.
enum J<'de> {
    Null,
    Bool(bool),
    Num(f64),
    Str(String),
    Arr(Vec<J<'de>>),
    Obj(Vec<(Cow<'de, str>, J<'de>)>),
}

/// A key, borrowed from the message unless it has escapes.
struct Key<'de>(Cow<'de, str>);

impl<'de> Deserialize<'de> for Key<'de> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Key<'de>, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Key<'de>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a string")
            }
            fn visit_borrowed_str<E>(self, v: &'de str) -> Result<Key<'de>, E> {
                Ok(Key(Cow::Borrowed(v)))
            }
            fn visit_str<E>(self, v: &str) -> Result<Key<'de>, E> {
                Ok(Key(Cow::Owned(v.to_owned())))
            }
        }
        d.deserialize_str(V)
    }
}

impl<'de> Deserialize<'de> for J<'de> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<J<'de>, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = J<'de>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a JSON value")
            }
            fn visit_bool<E>(self, v: bool) -> Result<J<'de>, E> {
                Ok(J::Bool(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<J<'de>, E> {
                Ok(J::Num(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<J<'de>, E> {
                Ok(J::Num(v as f64))
            }
            fn visit_f64<E>(self, v: f64) -> Result<J<'de>, E> {
                Ok(J::Num(v))
            }
            fn visit_str<E>(self, v: &str) -> Result<J<'de>, E> {
                Ok(J::Str(v.to_owned()))
            }
            fn visit_string<E>(self, v: String) -> Result<J<'de>, E> {
                Ok(J::Str(v))
            }
            fn visit_unit<E>(self) -> Result<J<'de>, E> {
                Ok(J::Null)
            }
            fn visit_none<E>(self) -> Result<J<'de>, E> {
                Ok(J::Null)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<J<'de>, A::Error> {
                let mut v = Vec::with_capacity(a.size_hint().unwrap_or(4));
                while let Some(x) = a.next_element()? {
                    v.push(x);
                }
                Ok(J::Arr(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<J<'de>, A::Error> {
                let mut v: Vec<(Cow<'de, str>, J<'de>)> = Vec::with_capacity(8);
                while let Some((Key(k), x)) = a.next_entry::<Key<'de>, J<'de>>()? {
                    match v.iter_mut().find(|(k2, _)| *k2 == k) {
                        Some(slot) => slot.1 = x,
                        None => v.push((k, x)),
                    }
                }
                Ok(J::Obj(v))
            }
        }
        d.deserialize_any(V)
    }
}

fn get<'a, 'de>(m: &'a [(Cow<'de, str>, J<'de>)], key: &str) -> Option<&'a J<'de>> {
    m.iter().find(|(k, _)| k == key).map(|(_, v)| v)
}

/// One flattened field of one message (Python's `_flatten` output); `None` is a JSON null,
/// which the Python reader treats like a missing field. A list's numbers are in its
/// column's `nums` (`start`, `len`).
#[derive(Clone)]
enum Cell {
    None,
    Bool(bool),
    Num(f64),
    Str(String),
    List(usize, usize),
    Names(Vec<String>),
}

type Unsupported = String;

/// One flattened field over the messages of a topic.
struct Column {
    name: String,
    rows: Vec<Cell>,
    nums: Vec<f64>,
}

#[derive(Default)]
struct Topic {
    name: String,
    log_time: Vec<u64>,
    publish_time: Vec<u64>,
    /// In first-appearance order (Python's key order).
    cols: Vec<Column>,
    index: HashMap<String, usize>,
    /// The column after the last one set: the likely next key.
    guess: usize,
}

/// A list value on its way into a column.
enum Val<'v> {
    Cell(Cell),
    List(&'v [f64]),
}

impl Topic {
    /// Sets field `key` of message `row` (the last one): Python's `out[key] = value`, which
    /// keeps the position of a key already set.
    fn set(&mut self, row: usize, key: &str, v: Val<'_>) {
        let ci = if self.cols.get(self.guess).is_some_and(|c| c.name == key) {
            self.guess
        } else if let Some(&ci) = self.index.get(key) {
            ci
        } else {
            self.index.insert(key.to_owned(), self.cols.len());
            self.cols.push(Column {
                name: key.to_owned(),
                rows: vec![Cell::None; row],
                nums: Vec::new(),
            });
            self.cols.len() - 1
        };
        self.guess = ci + 1;
        let c = &mut self.cols[ci];
        let cell = match v {
            Val::Cell(cell) => cell,
            Val::List(xs) => {
                let start = c.nums.len();
                c.nums.extend_from_slice(xs);
                Cell::List(start, xs.len())
            }
        };
        if c.rows.len() > row {
            c.rows[row] = cell;
        } else {
            c.rows.push(cell);
        }
    }

    /// Ends message `row`: a null for every column it did not set.
    fn end_row(&mut self, row: usize) {
        self.guess = 0;
        for c in self.cols.iter_mut() {
            if c.rows.len() == row {
                c.rows.push(Cell::None);
            }
        }
    }
}

/// `float(x)` of a time field, for the values `float()` takes the same way everywhere.
fn time_part(v: Option<&J>) -> Result<f64, Unsupported> {
    match v {
        None => Ok(0.0),
        Some(J::Num(x)) => Ok(*x),
        Some(J::Bool(b)) => Ok(f64::from(u8::from(*b))),
        Some(_) => Err("a time field that is not a number".into()),
    }
}

/// An element of a list: `_number(v)`, later `np.asarray(row, dtype=float64)`.
fn element(v: Option<&J>) -> Result<f64, Unsupported> {
    match v {
        None | Some(J::Null) => Ok(f64::NAN),
        Some(J::Num(x)) => Ok(*x),
        Some(J::Bool(b)) => Ok(f64::from(u8::from(*b))),
        Some(_) => Err("a list element that is not a number".into()),
    }
}

/// Python's `_flatten(value, prefix, out)` into message `row` of `t`; `prefix` is restored.
fn flatten(
    value: &J,
    prefix: &mut String,
    t: &mut Topic,
    row: usize,
    buf: &mut Vec<f64>,
) -> Result<(), Unsupported> {
    const TIME: [&str; 4] = ["sec", "nsec", "seconds", "nanos"];
    if let J::Obj(m) = value {
        if m.len() == 2 && m.iter().all(|(k, _)| TIME.contains(&k.as_ref())) {
            let sec = time_part(get(m, "sec").or_else(|| get(m, "seconds")))?;
            let nsec = time_part(get(m, "nsec").or_else(|| get(m, "nanos")))?;
            t.set(
                row,
                prefix.trim_end_matches('.'),
                Val::Cell(Cell::Num(sec + nsec * 1e-9)),
            );
            return Ok(());
        }
        for (k, v) in m {
            let n = prefix.len();
            prefix.push_str(k);
            prefix.push('.');
            let r = flatten(v, prefix, t, row, buf);
            prefix.truncate(n);
            r?;
        }
        return Ok(());
    }
    let key = prefix.trim_end_matches('.');
    let v = match value {
        J::Obj(_) => unreachable!(),
        J::Null => Cell::None,
        J::Bool(b) => Cell::Bool(*b),
        J::Num(x) => Cell::Num(*x),
        J::Str(s) => Cell::Str(s.clone()),
        J::Arr(vs) => {
            if !vs.is_empty() && vs.iter().all(|v| matches!(v, J::Obj(_))) {
                let maps: Vec<&[(Cow<str>, J)]> = vs
                    .iter()
                    .map(|v| match v {
                        J::Obj(m) => m.as_slice(),
                        _ => unreachable!(),
                    })
                    .collect();
                let n = prefix.len();
                if maps.iter().all(|m| get(m, "name").is_some()) {
                    let names = maps
                        .iter()
                        .map(|m| match get(m, "name") {
                            Some(J::Str(s)) => Ok(s.clone()),
                            _ => Err("a name that is not a string".to_owned()),
                        })
                        .collect::<Result<Vec<_>, _>>()?;
                    prefix.push_str("names");
                    t.set(row, prefix, Val::Cell(Cell::Names(names)));
                    prefix.truncate(n);
                }
                let mut fields: Vec<&str> = Vec::new();
                for m in &maps {
                    for (k, _) in m.iter() {
                        if k != "name" && !fields.contains(&k.as_ref()) {
                            fields.push(k);
                        }
                    }
                }
                for f in fields {
                    buf.clear();
                    for m in &maps {
                        buf.push(element(get(m, f))?);
                    }
                    prefix.push_str(f);
                    t.set(row, prefix, Val::List(buf));
                    prefix.truncate(n);
                }
                return Ok(());
            }
            buf.clear();
            for v in vs {
                buf.push(element(Some(v))?);
            }
            t.set(row, key, Val::List(buf));
            return Ok(());
        }
    };
    t.set(row, key, Val::Cell(v));
    Ok(())
}

/// A stacked column (Python's `_stack`).
enum Col {
    F1(Vec<f64>),
    F2(Vec<f64>, usize, usize),
    B1(Vec<bool>),
    Obj(Vec<String>),
}

fn stack(c: Column) -> Result<Option<Col>, Unsupported> {
    let Column { mut rows, nums, .. } = c;
    let Some(first_present) = rows.iter().find(|r| !matches!(r, Cell::None)).cloned() else {
        return Ok(None);
    };
    let filler = match first_present {
        Cell::Str(_) | Cell::List(..) | Cell::Names(_) => first_present,
        _ => Cell::Num(f64::NAN),
    };
    for r in rows.iter_mut() {
        if matches!(r, Cell::None) {
            *r = filler.clone();
        }
    }
    let mixed = || "a field of mixed types".to_owned();
    Ok(Some(match &rows[0] {
        Cell::Names(n) => Col::Obj(n.clone()),
        Cell::Str(_) => Col::Obj(
            rows.into_iter()
                .map(|r| match r {
                    Cell::Str(s) => Ok(s),
                    _ => Err(mixed()),
                })
                .collect::<Result<_, _>>()?,
        ),
        Cell::Bool(_) => Col::B1(
            rows.iter()
                .map(|r| match r {
                    Cell::Bool(b) => Ok(*b),
                    Cell::Num(x) => Ok(*x != 0.0),
                    _ => Err(mixed()),
                })
                .collect::<Result<_, _>>()?,
        ),
        Cell::List(..) => {
            let mut width = 0;
            for r in &rows {
                match r {
                    Cell::List(_, len) => width = width.max(*len),
                    _ => return Err(mixed()),
                }
            }
            let mut a = vec![f64::NAN; rows.len() * width];
            for (i, r) in rows.iter().enumerate() {
                if let Cell::List(start, len) = *r {
                    a[i * width..i * width + len].copy_from_slice(&nums[start..start + len]);
                }
            }
            Col::F2(a, rows.len(), width)
        }
        Cell::Num(_) => Col::F1(
            rows.iter()
                .map(|r| match r {
                    Cell::Num(x) => Ok(*x),
                    Cell::Bool(b) => Ok(f64::from(u8::from(*b))),
                    _ => Err(mixed()),
                })
                .collect::<Result<_, _>>()?,
        ),
        Cell::None => unreachable!(),
    }))
}

struct ChannelInfo {
    topic: String,
    schema_id: u16,
    message_encoding: String,
    metadata: Vec<(String, String)>,
}

#[derive(Default)]
struct Parsed {
    not_mcap: Option<String>,
    damage: Option<String>,
    seen_footer: bool,
    schemas: HashMap<u16, (String, String)>,
    /// In the order of their ids' first appearance (a repeated id keeps its place).
    channels: Vec<(u16, ChannelInfo)>,
    metadata: Vec<(String, Vec<(String, String)>)>,
    topics: Vec<Topic>,
    /// Topics whose messages were not decoded, and why (in order of first appearance).
    skipped: Vec<(String, String)>,
}

fn parse(data: &[u8]) -> Result<Parsed, Unsupported> {
    let mut p = Parsed::default();
    let mut topic_of: HashMap<String, usize> = HashMap::new();
    // A garbled length must be an error, not an allocation of exabytes (an abort): no record
    // is longer than 16 times the file (a record inside a compressed chunk can be longer
    // than the file) or 64 MiB, whichever is more. A chunk whose CRC does not match is
    // damage before any of its records is read (as the pure-Python reader's
    // `validate_crcs=True`): garbage that happens to decompress is not read as messages.
    let limit = data.len().saturating_mul(16).max(1 << 26);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(limit)
            .with_prevalidate_chunk_crcs(true),
    );
    let mut pos = 0usize;
    let mut seen_any = false;
    let mut prefix = String::new();
    let mut buf: Vec<f64> = Vec::new();
    while let Some(event) = reader.next_event() {
        let event = match event {
            Ok(e) => e,
            Err(e) => {
                if seen_any {
                    p.damage = Some(format!("McapError: {e}"));
                } else {
                    p.not_mcap = Some(e.to_string());
                }
                break;
            }
        };
        let (opcode, body) = match event {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(data.len() - pos);
                reader.insert(n).copy_from_slice(&data[pos..pos + n]);
                reader.notify_read(n);
                pos += n;
                continue;
            }
            LinearReadEvent::Record { opcode, data } => (opcode, data),
        };
        let rec = match mcap::parse_record(opcode, body) {
            Ok(r) => r,
            Err(e) => {
                if seen_any {
                    p.damage = Some(format!("McapError: {e}"));
                } else {
                    p.not_mcap = Some(e.to_string());
                }
                break;
            }
        };
        seen_any = true;
        match rec {
            Record::Footer(_) => p.seen_footer = true,
            Record::Schema { header, .. } => {
                p.schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                let info = ChannelInfo {
                    topic: c.topic,
                    schema_id: c.schema_id,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata.into_iter().collect(),
                };
                match p.channels.iter_mut().find(|(id, _)| *id == c.id) {
                    Some(slot) => slot.1 = info,
                    None => p.channels.push((c.id, info)),
                }
            }
            Record::Metadata(m) => {
                let md = m.metadata.into_iter().collect();
                match p.metadata.iter_mut().find(|(n, _)| *n == m.name) {
                    Some(slot) => slot.1 = md,
                    None => p.metadata.push((m.name, md)),
                }
            }
            Record::Message { header, data } => {
                let Some((_, ch)) = p.channels.iter().find(|(id, _)| *id == header.channel_id)
                else {
                    continue;
                };
                if ch.message_encoding == "protobuf" && p.schemas.contains_key(&ch.schema_id) {
                    if !p.skipped.iter().any(|(t, _)| *t == ch.topic) {
                        p.skipped.push((
                            ch.topic.clone(),
                            "protobuf: install mcap-protobuf-support to decode".into(),
                        ));
                    }
                    continue;
                }
                if ch.message_encoding != "json" {
                    return Err(format!("message encoding {:?}", ch.message_encoding));
                }
                let msg: J = serde_json::from_slice(&data)
                    .map_err(|e| format!("a JSON message serde_json does not take: {e}"))?;
                let ti = match topic_of.get(&ch.topic) {
                    Some(&i) => i,
                    None => {
                        topic_of.insert(ch.topic.clone(), p.topics.len());
                        p.topics.push(Topic {
                            name: ch.topic.clone(),
                            ..Topic::default()
                        });
                        p.topics.len() - 1
                    }
                };
                let t = &mut p.topics[ti];
                if t.log_time
                    .last()
                    .is_some_and(|&last| header.log_time < last)
                {
                    return Err("messages out of log-time order".into());
                }
                let row = t.log_time.len();
                t.log_time.push(header.log_time);
                t.publish_time.push(header.publish_time);
                prefix.clear();
                if !matches!(msg, J::Obj(_)) {
                    prefix.push_str("value.");
                }
                flatten(&msg, &mut prefix, t, row, &mut buf)?;
                t.end_row(row);
            }
            _ => {}
        }
    }
    Ok(p)
}

struct Stacked {
    name: String,
    log_time: Vec<f64>,
    publish_time: Vec<f64>,
    cols: Vec<(String, Col)>,
}

fn seconds(ns: &[u64]) -> Vec<f64> {
    ns.iter().map(|&t| t as f64 * 1e-9).collect()
}

/// The whole read without the GIL: parse, then stack every topic.
fn read(path: &str) -> Result<Result<(Parsed, Vec<Stacked>), Unsupported>, std::io::Error> {
    let mut data = Vec::new();
    std::fs::File::open(path)?.read_to_end(&mut data)?;
    let mut parsed = match parse(&data) {
        Ok(p) => p,
        Err(u) => return Ok(Err(u)),
    };
    drop(data);
    let mut stacked = Vec::new();
    for t in std::mem::take(&mut parsed.topics) {
        let mut cols = Vec::new();
        for c in t.cols {
            let k = c.name.clone();
            match stack(c) {
                Ok(Some(c)) => cols.push((k, c)),
                Ok(None) => {}
                Err(u) => return Ok(Err(u)),
            }
        }
        stacked.push(Stacked {
            log_time: seconds(&t.log_time),
            publish_time: seconds(&t.publish_time),
            name: t.name,
            cols,
        });
        parsed.topics.push(Topic {
            log_time: t.log_time,
            ..Topic::default()
        });
    }
    Ok(Ok((parsed, stacked)))
}

fn pairs<'py>(py: Python<'py>, kv: &[(String, String)]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in kv {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// Reads an MCAP log for `softtouch.read_log` (use that). Returns `{"unsupported": reason}`
/// for a log the fast path does not cover, else `not_mcap` (the error, or None), `damage`
/// (the first error after a record was read, or None), `footer`, `n_messages`, `topics`
/// (topic -> column -> numpy array; string columns as lists), `channels` (topic -> info),
/// `metadata` (name -> dict), `skipped` (topic -> why its messages were not decoded).
#[pyfunction]
pub fn read_mcap<'py>(py: Python<'py>, path: String) -> PyResult<Bound<'py, PyDict>> {
    let (parsed, stacked) = match py.detach(|| read(&path))? {
        Ok(r) => r,
        Err(reason) => {
            let d = PyDict::new(py);
            d.set_item("unsupported", reason)?;
            return Ok(d);
        }
    };
    let out = PyDict::new(py);
    out.set_item("unsupported", py.None())?;
    out.set_item("not_mcap", parsed.not_mcap)?;
    out.set_item("damage", parsed.damage)?;
    out.set_item("footer", parsed.seen_footer)?;
    let counts: HashMap<&str, usize> = stacked
        .iter()
        .zip(parsed.topics.iter())
        .map(|(s, t)| (s.name.as_str(), t.log_time.len()))
        .collect();
    out.set_item("n_messages", counts.values().sum::<usize>())?;
    let shape_err = |e: numpy::ndarray::ShapeError| PyRuntimeError::new_err(e.to_string());
    let channels = PyDict::new(py);
    for (_, ch) in &parsed.channels {
        let info = PyDict::new(py);
        let (name, enc) = parsed
            .schemas
            .get(&ch.schema_id)
            .cloned()
            .unwrap_or_default();
        info.set_item("schema", name)?;
        info.set_item("schema_encoding", enc)?;
        info.set_item("message_encoding", &ch.message_encoding)?;
        info.set_item("metadata", pairs(py, &ch.metadata)?)?;
        info.set_item("count", counts.get(ch.topic.as_str()).copied().unwrap_or(0))?;
        channels.set_item(&ch.topic, info)?;
    }
    out.set_item("channels", channels)?;
    let metadata = PyDict::new(py);
    for (name, kv) in &parsed.metadata {
        metadata.set_item(name, pairs(py, kv)?)?;
    }
    out.set_item("metadata", metadata)?;
    out.set_item("skipped", pairs(py, &parsed.skipped)?)?;
    let topics = PyDict::new(py);
    for s in stacked {
        let cols = PyDict::new(py);
        cols.set_item("log_time", Array1::from(s.log_time).into_pyarray(py))?;
        cols.set_item(
            "publish_time",
            Array1::from(s.publish_time).into_pyarray(py),
        )?;
        for (k, c) in s.cols {
            let a = match c {
                Col::F1(v) => Array1::from(v).into_pyarray(py).into_any(),
                Col::F2(v, n, w) => Array2::from_shape_vec((n, w), v)
                    .map_err(shape_err)?
                    .into_pyarray(py)
                    .into_any(),
                Col::B1(v) => Array1::from(v).into_pyarray(py).into_any(),
                Col::Obj(v) => PyList::new(py, v)?.into_any(),
            };
            cols.set_item(k, a)?;
        }
        topics.set_item(s.name, cols)?;
    }
    out.set_item("topics", topics)?;
    Ok(out)
}
