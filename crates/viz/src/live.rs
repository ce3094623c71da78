//! The live view (`softtouch run --live [ADDR]`, Python's `simulate(..., live=...)`): the
//! log's topics served while the run goes, on a Foxglove WebSocket server (the `foxglove`
//! crate's), paced to wall-clock time.
//!
//! The channels are the log's ([`crate::topics::TOPICS`], [`crate::topics::SCENE_TOPICS`]) with the
//! same schemas and encodings; each message's log time is the simulated time (ns). A record
//! of simulated time `t` is published no earlier than `t / speed` after the start: `speed`
//! 1 is real time, 2 twice as fast, 0.5 half. `/joint_states` and `/record` go out at every
//! control period, `/tf` and `/scene` when [`SceneSchedule`] says (as in the log),
//! `/robot_description`
//! once at the start (the server keeps no backlog: a client connecting later gets the URDF
//! from the log, or restarts the run). The server binds loopback (127.0.0.1:8765) unless
//! told otherwise, and stops when the run ends, is interrupted, or [`Live`] is dropped.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use foxglove::messages::{FrameTransforms, SceneUpdate};
use foxglove::{Channel, ChannelBuilder, Context, PartialMetadata, RawChannel, Schema};
use foxglove::{WebSocketServer, WebSocketServerHandle};
use serde_json::json;
use softtouch_sim::{ArmModel, Record, ScenarioConfig};

use crate::messages::{log_time_ns, RunMessages, SceneSchedule};
use crate::scene::{PlateScene, RobotTree};
use crate::topics::{schemas, string_schema, SCENE_TOPICS, TOPICS};
use crate::Error;

/// The default address of `--live`: loopback only.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// A live view being served.
pub struct Live {
    server: Option<WebSocketServerHandle>,
    /// The channels' context: they are advertised while it lives.
    _ctx: Arc<Context>,
    /// `/joint_states`, `/record`, `/force_reference`.
    json: [Arc<RawChannel>; 3],
    tf: Channel<FrameTransforms>,
    scene: Channel<SceneUpdate>,
    tree: RobotTree,
    plate: PlateScene,
    messages: RunMessages,
    scene_due: SceneSchedule,
    speed: f64,
    start: Instant,
}

impl Live {
    /// Starts the server on `addr` and advertises the channels; `speed` (> 0, finite) is the
    /// ratio of simulated to wall-clock time. [`Error::BadSpeed`] for a bad `speed`,
    /// [`Error::Serve`] when the server cannot start (address in use, not local).
    pub fn start(
        addr: SocketAddr,
        speed: f64,
        model: &ArmModel,
        cfg: &ScenarioConfig,
        touch: usize,
    ) -> Result<Self, Error> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(Error::BadSpeed(speed));
        }
        let tree = RobotTree::new(model)?;
        let plate = PlateScene::new(model, cfg, &tree.root)?;
        let ctx = Context::new();
        let raw = |topic: &str, name: &str, data: Vec<u8>| {
            ChannelBuilder::new(topic)
                .context(&ctx)
                .message_encoding("json")
                .schema(Schema::new(name, "jsonschema", data))
                .build_raw()
                .map_err(|e| Error::Serve(format!("cannot create channel {topic}: {e}")))
        };
        let [a, b, c] = schemas();
        let json = [
            raw(TOPICS[0], a.0, a.1)?,
            raw(TOPICS[1], b.0, b.1)?,
            raw(TOPICS[2], c.0, c.1)?,
        ];
        let robot = raw(SCENE_TOPICS[0], "std_msgs/msg/String", string_schema())?;
        let tf = ChannelBuilder::new(SCENE_TOPICS[1])
            .context(&ctx)
            .build::<FrameTransforms>();
        let scene = ChannelBuilder::new(SCENE_TOPICS[2])
            .context(&ctx)
            .build::<SceneUpdate>();
        let server = WebSocketServer::new()
            .name(format!("softtouch {}", env!("CARGO_PKG_VERSION")))
            .bind(addr.ip().to_string(), addr.port())
            .context(&ctx)
            .start_blocking()
            .map_err(|e| Error::Serve(format!("cannot serve on {addr}: {e}")))?;
        let text = encode(&json!({ "data": &*model.urdf }))?;
        robot.log_with_meta(&text, PartialMetadata { log_time: Some(0) });
        Ok(Live {
            server: Some(server),
            _ctx: ctx,
            json,
            tf,
            scene,
            tree,
            plate,
            messages: RunMessages::new(model, cfg, touch),
            scene_due: SceneSchedule::new(cfg.control_dt),
            speed,
            start: Instant::now(),
        })
    }

    /// The wall-clock time still to wait before `r` is due (`r.t / speed` after the
    /// start); zero when it is due.
    pub fn wait_for(&self, r: &Record) -> Duration {
        let due = Duration::from_secs_f64((r.t / self.speed).max(0.0));
        due.saturating_sub(self.start.elapsed())
    }

    /// Waits until `r` is due ([`Live::wait_for`]), then publishes it.
    pub fn publish(&mut self, r: &Record) -> Result<(), Error> {
        std::thread::sleep(self.wait_for(r));
        let ns = log_time_ns(r.t);
        let meta = || PartialMetadata { log_time: Some(ns) };
        self.json[0].log_with_meta(&encode(&self.messages.joint_states(r))?, meta());
        self.json[1].log_with_meta(&encode(r)?, meta());
        self.json[2].log_with_meta(&encode(&self.messages.force_reference(r))?, meta());
        if self.scene_due.due(r) {
            self.tf
                .log_with_time(&self.tree.transforms(&r.link_angle, r.t), ns);
            self.scene.log_with_time(&self.plate.update(r), ns);
        }
        Ok(())
    }

    /// Stops the server: clients are disconnected, its tasks end.
    pub fn stop(mut self) {
        if let Some(s) = self.server.take() {
            s.stop().wait_blocking();
        }
    }
}

/// `v` as JSON bytes.
fn encode<T: serde::Serialize>(v: &T) -> Result<Vec<u8>, Error> {
    serde_json::to_vec(v).map_err(|e| Error::Model(format!("cannot encode a message: {e}")))
}

impl Drop for Live {
    fn drop(&mut self) {
        if let Some(s) = self.server.take() {
            s.stop().wait_blocking();
        }
    }
}
