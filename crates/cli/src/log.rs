//! MCAP logs of a run, for Foxglove.
//!
//! One message per control period on the first three channels, `log_time` = `publish_time` =
//! simulated time in ns (the end of the period, [`Record::t`]), JSON with a JSON Schema;
//! then the 3D scene for Foxglove's 3D panel ([`softtouch_viz::scene`], [`SCENE_TOPICS`]):
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/joint_states` | `foxglove.JointStates` | per joint (URDF name): true link angle (rad), true link speed (rad/s), effort = motor torque on the link side `K_T·R_g·I_cmd` (N·m) |
//! | `/record` | `softtouch.Record` | the whole [`Record`] of the period, under its serde field names: the channels of [`softtouch_sim::schema::fields`], JSON Schema built from them ([`softtouch_viz::topics::record_schema`]); codes (`mode`, `hold`, `fault`) named in the channel's `codes` metadata |
//! | `/force_reference` | `softtouch.ForceReference` | `F_ref`, `F_th` (N·m, from the configuration) and whether the touching joint is in force mode, for Foxglove's plots |
//! | `/robot_description` | `std_msgs/msg/String` (JSON) | one message at t = 0, `data` = the simulated arm's URDF ([`ArmModel::urdf`]): Foxglove's 3D panel loads a URDF layer from a topic of this schema; also the attachment [`URDF_ATTACHMENT`] for other tools |
//! | `/tf` | `foxglove.FrameTransforms` (protobuf) | one transform per URDF joint at the true link angles, at [`softtouch_viz::topics::SCENE_RATE_HZ`] and where contact begins or ends |
//! | `/scene` | `foxglove.SceneUpdate` (protobuf) | the plate (a box, red in contact) and the contact-force arrow, at the times of `/tf` |
//!
//! `/tf` and `/scene` are the `foxglove` crate's typed messages, protobuf with the schemas
//! Foxglove ships (the crate's 0.30 writes nothing here: their bytes go through this file's
//! own mcap 0.26 writer, the version the crate uses too).
//!
//! `/record` is the project's one per-sample channel: it is derived from [`Record`], so a
//! field added there is logged (and described) without a change here.
//!
//! Metadata records: `scenario` (the full configuration as TOML, the softtouch version, the
//! joint names, the touching joint, what `effort` means) at the start, `result` (metrics,
//! steps done, whether the run was interrupted) at the end.
//!
//! The file is written under a unique temporary name `FILE.<pid>-<n>.part` ([`crate::output`])
//! and [`McapLog::finish`] hands it back complete, for the command to rename onto `FILE`
//! once all its outputs are complete; the current chunk is closed and flushed every
//! [`FLUSH_PERIOD_S`] of simulated time, so a killed run loses at most that much (a
//! non-seeking reader recovers the completed chunks of the `.part`).
//!
//! [`LogFormat::Ros2`] writes ROS 2 messages (CDR) instead of the JSON channels, with the
//! same metadata, chunking and file handling: [`crate::ros2`].

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use foxglove::messages::FrameTransforms;
use foxglove::Encode;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, WriteOptions, Writer};
use serde::Serialize;
use serde_json::json;
use softtouch_sim::schema;
use softtouch_sim::{ArmModel, Metrics, Record, ScenarioConfig};

use crate::output::{create_part, Pending};
use crate::{ros2, Failure};
use softtouch_viz::messages::{log_time_ns, RunMessages, SceneSchedule};
use softtouch_viz::scene::{PlateScene, RobotTree};

/// Simulated time between two flushes (chunk boundaries), s.
pub const FLUSH_PERIOD_S: f64 = 0.5;

/// What the log's channels hold (`--log-format`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// JSON messages with JSON Schemas, for Foxglove ([`TOPICS`]).
    #[default]
    Json,
    /// ROS 2 messages (CDR, `ros2msg` schemas, profile `ros2`): a bag for `ros2 bag play`
    /// ([`crate::ros2::TOPICS`]).
    Ros2,
}

impl LogFormat {
    /// The MCAP header's profile: `ros2` for a ROS 2 bag, none for the JSON log.
    pub fn profile(self) -> &'static str {
        match self {
            LogFormat::Json => "",
            LogFormat::Ros2 => "ros2",
        }
    }
}

pub use softtouch_viz::topics::{schemas, string_schema, RECORD_TOPIC, SCENE_TOPICS, TOPICS};

/// Name of the URDF attachment.
pub const URDF_ATTACHMENT: &str = "robot_description.urdf";

/// The code channels' names as JSON, `{"mode": {"0": "position", ...}, "hold": {...},
/// "fault": {...}}` (from the core's `as_str`): the `/record` channel's `codes` metadata.
pub fn codes_json() -> String {
    let mut out = serde_json::Map::new();
    for f in schema::fields() {
        if let Some(c) = f.codes {
            let t: serde_json::Map<String, serde_json::Value> = c
                .table()
                .into_iter()
                .map(|(k, n)| (k.to_string(), n.into()))
                .collect();
            out.insert(f.name.to_string(), t.into());
        }
    }
    serde_json::Value::Object(out).to_string()
}

/// `msg` as JSON into `buf` (cleared first).
fn json_into<T: Serialize>(buf: &mut Vec<u8>, msg: &T) -> Result<(), Failure> {
    buf.clear();
    serde_json::to_writer(buf, msg).map_err(|e| Failure(format!("cannot encode a message: {e}")))
}

/// An MCAP log being written (to its `.part` file). Dropped without [`McapLog::finish`],
/// or when a write fails, it removes the `.part` file.
pub struct McapLog {
    writer: Option<Writer<File>>,
    part: PathBuf,
    dest: PathBuf,
    channels: [u16; 3],
    sequence: u32,
    flush_every: usize,
    since_flush: usize,
    run: RunMessages,
    buf: Vec<u8>,
    messages: u64,
    /// The ROS 2 channels, which replace the JSON ones ([`LogFormat::Ros2`]).
    ros2: Option<ros2::Channels>,
    /// `/tf`, `/scene` channels.
    scene_channels: [u16; 2],
    tree: RobotTree,
    plate: PlateScene,
    scene_due: SceneSchedule,
}

/// `cannot write DEST: reason`, with the I/O reason when there is one (`disk full`).
pub(crate) fn mcap_err(dest: &Path, e: mcap::McapError) -> Failure {
    match e {
        mcap::McapError::Io(io) => crate::output::write_error(dest, &io),
        e => Failure(format!("cannot write {}: {e}", dest.display())),
    }
}

impl McapLog {
    /// Creates `dest.part`, writes the header, schemas, channels and the `scenario`
    /// metadata.
    pub fn create(
        dest: &Path,
        model: &ArmModel,
        cfg: &ScenarioConfig,
        touch: usize,
        format: LogFormat,
    ) -> Result<Self, Failure> {
        crate::output::check_output(dest)?;
        let (file, part) = create_part(dest)?;
        Self::create_on(file, part, dest, model, cfg, touch, format)
    }

    /// As [`McapLog::create`], on an open file `file` whose name is `part`.
    fn create_on(
        file: File,
        part: PathBuf,
        dest: &Path,
        model: &ArmModel,
        cfg: &ScenarioConfig,
        touch: usize,
        format: LogFormat,
    ) -> Result<Self, Failure> {
        let tree = RobotTree::new(model)?;
        let plate = PlateScene::new(model, cfg, &tree.root)?;
        let mut log = McapLog {
            writer: None,
            part,
            dest: dest.to_path_buf(),
            channels: [0; 3],
            sequence: 0,
            flush_every: ((FLUSH_PERIOD_S / cfg.control_dt).round() as usize).max(1),
            since_flush: 0,
            run: RunMessages::new(model, cfg, touch),
            buf: Vec::with_capacity(1024),
            messages: 0,
            ros2: None,
            scene_channels: [0; 2],
            tree,
            plate,
            scene_due: SceneSchedule::new(cfg.control_dt),
        };
        let opts = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            // Chunks close only at our flushes: one chunk = FLUSH_PERIOD_S of whole periods.
            .chunk_size(None)
            .profile(format.profile())
            .library(format!("softtouch {}", env!("CARGO_PKG_VERSION")));
        let mut w = opts.create(file).map_err(|e| mcap_err(dest, e))?;
        let none = BTreeMap::new();
        let record_meta = BTreeMap::from([("codes".to_string(), codes_json())]);
        if format == LogFormat::Ros2 {
            let ch = ros2::Channels::add(&mut w, model, touch, &codes_json());
            log.ros2 = Some(ch.map_err(|e| mcap_err(dest, e))?);
        }
        // The JSON channels: none in a ROS 2 log (a bag's channels share one encoding).
        let json = match format {
            LogFormat::Json => Vec::from(schemas()),
            LogFormat::Ros2 => Vec::new(),
        };
        for (i, (name, data)) in json.iter().enumerate() {
            let sid = w
                .add_schema(name, "jsonschema", data)
                .map_err(|e| mcap_err(dest, e))?;
            let meta = if TOPICS[i] == RECORD_TOPIC {
                &record_meta
            } else {
                &none
            };
            log.channels[i] = w
                .add_channel(sid, TOPICS[i], "json", meta)
                .map_err(|e| mcap_err(dest, e))?;
        }
        // The 3D scene (JSON and protobuf) only in the JSON log, for the same reason.
        if format == LogFormat::Json {
            log.add_scene_channels(&mut w, model)?;
        }
        let mut meta = BTreeMap::new();
        meta.insert("config".to_string(), cfg.to_toml());
        meta.insert(
            "softtouch_version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        );
        meta.insert("env".to_string(), cfg.env.name().to_string());
        meta.insert("method".to_string(), cfg.method.name().to_string());
        meta.insert("robot".to_string(), model.name.clone());
        let names = log.run.names();
        meta.insert("joint_names".to_string(), names.join(","));
        meta.insert("touch_joint".to_string(), names[touch].clone());
        meta.insert(
            "joint_states_effort".to_string(),
            "motor torque on the link side, K_T*R_g*current_command, N*m".to_string(),
        );
        w.write_metadata(&Metadata {
            name: "scenario".to_string(),
            metadata: meta,
        })
        .map_err(|e| mcap_err(dest, e))?;
        log.writer = Some(w);
        Ok(log)
    }

    /// The 3D scene's channels ([`SCENE_TOPICS`]), the URDF as the one `/robot_description`
    /// message (at time 0) and as the attachment [`URDF_ATTACHMENT`].
    fn add_scene_channels(
        &mut self,
        w: &mut Writer<File>,
        model: &ArmModel,
    ) -> Result<(), Failure> {
        let dest = self.dest.clone();
        let err = |e| mcap_err(&dest, e);
        let none = BTreeMap::new();
        let sid = w
            .add_schema("std_msgs/msg/String", "jsonschema", &string_schema())
            .map_err(err)?;
        let robot = w
            .add_channel(sid, SCENE_TOPICS[0], "json", &none)
            .map_err(err)?;
        let fg = [
            FrameTransforms::get_schema(),
            foxglove::messages::SceneUpdate::get_schema(),
        ];
        for (i, schema) in fg.into_iter().enumerate() {
            let schema = schema.expect("foxglove messages have a schema");
            let sid = w
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .map_err(err)?;
            self.scene_channels[i] = w
                .add_channel(sid, SCENE_TOPICS[i + 1], "protobuf", &none)
                .map_err(err)?;
        }
        let text = serde_json::to_vec(&json!({ "data": &*model.urdf }))
            .map_err(|e| Failure(format!("cannot encode a message: {e}")))?;
        let header = MessageHeader {
            channel_id: robot,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        w.write_to_known_channel(&header, &text).map_err(err)?;
        self.messages += 1;
        w.attach(&Attachment {
            log_time: 0,
            create_time: 0,
            name: URDF_ATTACHMENT.to_string(),
            media_type: "application/xml".to_string(),
            data: std::borrow::Cow::Borrowed(model.urdf.as_bytes()),
        })
        .map_err(err)?;
        Ok(())
    }

    /// Writes `/tf` and `/scene` for `r` when due ([`softtouch_viz::topics::SCENE_RATE_HZ`], contact changes).
    fn write_scene(&mut self, r: &Record, ns: u64) -> Result<(), Failure> {
        if !self.scene_due.due(r) {
            return Ok(());
        }
        let tf = self.tree.transforms(&r.link_angle, r.t);
        self.emit_proto(0, ns, &tf)?;
        let scene = self.plate.update(r);
        self.emit_proto(1, ns, &scene)
    }

    /// Writes `/tf` (`idx` 0) or `/scene` (1), protobuf-encoded.
    fn emit_proto<T: Encode>(&mut self, idx: usize, log_time: u64, msg: &T) -> Result<(), Failure> {
        self.buf.clear();
        msg.encode(&mut self.buf)
            .map_err(|e| Failure(format!("cannot encode a message: {e}")))?;
        self.write_buf(self.scene_channels[idx], log_time)
    }

    /// Writes one of [`TOPICS`] (`idx` in channel order), JSON-encoded.
    fn emit<T: Serialize>(&mut self, idx: usize, log_time: u64, msg: &T) -> Result<(), Failure> {
        json_into(&mut self.buf, msg)?;
        self.write_buf(self.channels[idx], log_time)
    }

    /// Writes the encoded message in `self.buf` on `channel_id` at `log_time` (ns).
    fn write_buf(&mut self, channel_id: u16, log_time: u64) -> Result<(), Failure> {
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        let w = self.writer.as_mut().expect("log not finished");
        w.write_to_known_channel(&header, &self.buf)
            .map_err(|e| mcap_err(&self.dest, e))?;
        self.messages += 1;
        Ok(())
    }

    /// Writes one control period (one message per channel); flushes every
    /// [`FLUSH_PERIOD_S`] of simulated time.
    pub fn write(&mut self, r: &Record) -> Result<(), Failure> {
        let ns = log_time_ns(r.t);
        if let Some(ch) = self.ros2.as_mut() {
            let w = self.writer.as_mut().expect("log not finished");
            let n = ch
                .write(w, self.sequence, ns, r)
                .map_err(|e| mcap_err(&self.dest, e))?;
            self.messages += n;
            return self.period_done();
        }
        json_into(&mut self.buf, &self.run.joint_states(r))?;
        self.write_buf(self.channels[0], ns)?;
        self.emit(1, ns, r)?;
        json_into(&mut self.buf, &self.run.force_reference(r))?;
        self.write_buf(self.channels[2], ns)?;
        self.write_scene(r, ns)?;
        self.period_done()
    }

    /// Ends a control period: flushes every [`FLUSH_PERIOD_S`] of simulated time.
    fn period_done(&mut self) -> Result<(), Failure> {
        self.sequence = self.sequence.wrapping_add(1);
        self.since_flush += 1;
        if self.since_flush >= self.flush_every {
            self.since_flush = 0;
            let dest = self.dest.clone();
            self.writer
                .as_mut()
                .expect("log not finished")
                .flush()
                .map_err(|e| mcap_err(&dest, e))?;
        }
        Ok(())
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes the `result` metadata, the summary and the footer; returns the complete file,
    /// still under its temporary name ([`Pending::commit`] renames it onto `FILE`).
    pub fn finish(
        mut self,
        metrics: &Metrics,
        steps: usize,
        interrupted: bool,
    ) -> Result<Pending, Failure> {
        let dest = self.dest.clone();
        let mut w = self.writer.take().expect("log not finished");
        let mut meta = BTreeMap::new();
        meta.insert(
            "metrics".to_string(),
            serde_json::to_string(metrics).unwrap_or_default(),
        );
        meta.insert("steps".to_string(), steps.to_string());
        meta.insert("interrupted".to_string(), interrupted.to_string());
        let r = w
            .write_metadata(&Metadata {
                name: "result".to_string(),
                metadata: meta,
            })
            .and_then(|_| w.finish().map(|_| ()))
            .map_err(|e| mcap_err(&dest, e))
            // On disk before it is renamed: a crash after the rename must not leave a
            // partial file under the requested name.
            .and_then(|_| {
                w.into_inner()
                    .sync_all()
                    .map_err(|e| crate::output::write_error(&dest, &e))
            });
        let part = std::mem::take(&mut self.part);
        let pending = Pending::new(part, dest);
        r?;
        Ok(pending)
    }
}

impl Drop for McapLog {
    fn drop(&mut self) {
        // Not finished (or failed): the part file goes.
        drop(self.writer.take());
        if !self.part.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.part);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A log on `/dev/full` (every write fails with ENOSPC), in either format: the error
    /// says "disk full".
    #[test]
    fn disk_full_names_the_reason() {
        for format in [LogFormat::Json, LogFormat::Ros2] {
            let Ok(file) = File::options().write(true).open("/dev/full") else {
                eprintln!("no /dev/full: skipped");
                return;
            };
            let model = ArmModel::bundled();
            let cfg = ScenarioConfig::default();
            let part = std::env::temp_dir().join("softtouch-never-created.part");
            let dest = Path::new("full.mcap");
            let r = McapLog::create_on(file, part, dest, &model, &cfg, 2, format).and_then(
                |mut log| {
                    let rec = softtouch_sim::Record::default();
                    for _ in 0..2000 {
                        log.write(&rec)?;
                    }
                    log.finish(&Metrics::default(), 2000, false).map(|_| ())
                },
            );
            let e = r.expect_err("writes to /dev/full fail");
            assert_eq!(
                e.0, "cannot write full.mcap: disk full (no space left on device)",
                "{format:?}"
            );
        }
    }
}
