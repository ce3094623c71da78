//! The view's topics: their names in channel order, the JSON Schemas of the JSON channels
//! and the rate of the 3D scene; the MCAP log and the live view use the same.

use serde_json::json;
use softtouch_sim::schema::{self, Dtype, Shape};
use softtouch_sim::NJ;

/// The topics, in channel order.
pub const TOPICS: [&str; 3] = ["/joint_states", "/record", "/force_reference"];

/// The per-sample record channel's topic and schema name.
pub const RECORD_TOPIC: &str = "/record";
/// The record channel's schema name.
pub const RECORD_SCHEMA: &str = "softtouch.Record";

/// The 3D scene's topics, after [`TOPICS`] in channel order: the URDF, the link transforms
/// and the plate with the contact force ([`crate::scene`]).
pub const SCENE_TOPICS: [&str; 3] = ["/robot_description", "/tf", "/scene"];

/// Rate of `/tf` and `/scene`, Hz (every `1 / (SCENE_RATE_HZ · control_dt)`-th period, and
/// at every period where contact begins or ends): enough to watch the arm move, a tenth of
/// the control rate's log size.
pub const SCENE_RATE_HZ: f64 = 100.0;

/// `std_msgs/msg/String` as JSON: what Foxglove's 3D panel takes as a robot description.
pub fn string_schema() -> Vec<u8> {
    object(
        "std_msgs/msg/String",
        "A string (here: the URDF of the simulated arm)",
        json!({"data": {"type": "string", "description": "URDF XML"}}),
    )
    .to_string()
    .into_bytes()
}

fn object(title: &str, desc: &str, props: serde_json::Value) -> serde_json::Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": desc,
        "type": "object",
        "properties": props,
    })
}

fn num(desc: &str) -> serde_json::Value {
    json!({"type": "number", "description": desc})
}

/// The JSON Schema of `/record` (`softtouch.Record`), from the one schema: one property
/// per [`schema::fields`] entry (number or integer code, per joint or scalar), its
/// description with the unit and the code names.
pub fn record_schema() -> serde_json::Value {
    let mut props = serde_json::Map::new();
    for f in schema::fields() {
        let mut item = match f.dtype {
            Dtype::F64 => json!({"type": "number"}),
            Dtype::U8 => json!({"type": "integer", "minimum": 0, "maximum": 255}),
        };
        let mut desc = f.description.to_string();
        if !f.unit.is_empty() {
            desc = format!("{desc}, {}", f.unit);
        }
        if let Some(c) = f.codes {
            let table = c.table();
            desc = format!("{desc}: {}", c.summary());
            item["oneOf"] = table
                .iter()
                .map(|(code, name)| json!({"const": code, "title": name}))
                .collect();
        }
        let value = match f.shape {
            Shape::Scalar => {
                item["description"] = desc.into();
                item
            }
            Shape::PerJoint => json!({
                "type": "array", "items": item, "minItems": NJ, "maxItems": NJ,
                "description": format!("{desc} (per joint)"),
            }),
        };
        props.insert(f.name.to_string(), value);
    }
    let mut s = object(
        RECORD_SCHEMA,
        "One control period of a softtouch run (softtouch_sim::Record)",
        serde_json::Value::Object(props),
    );
    s["required"] = schema::fields().iter().map(|f| f.name).collect();
    s
}

/// The JSON Schemas, in [`TOPICS`] order: `(schema name, schema bytes)`.
pub fn schemas() -> [(&'static str, Vec<u8>); 3] {
    let joint_states = json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "foxglove.JointStates",
        "description": "The state of a set of joints at a given time",
        "type": "object",
        "properties": {
            "timestamp": {
                "type": "object", "title": "time", "description": "Timestamp of the joint states",
                "properties": {
                    "sec": {"type": "integer", "minimum": 0},
                    "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}
                }
            },
            "joints": {
                "type": "array", "description": "Joint states",
                "items": {
                    "type": "object", "title": "foxglove.JointState",
                    "properties": {
                        "name": {"type": "string", "description": "Joint name"},
                        "position": {"type": "number", "description": "Joint position, rad"},
                        "velocity": {"type": "number", "description": "Joint velocity, rad/s"},
                        "acceleration": {"type": "number", "description": "Joint acceleration, rad/s^2"},
                        "effort": {"type": "number", "description": "Joint effort, N·m"}
                    }
                }
            }
        }
    });
    let force_reference = object(
        "softtouch.ForceReference",
        "Force reference of the touching joint (configuration), for plots",
        json!({
            "force_ref": num("F_ref, N·m"),
            "switch_threshold": num("F_th, N·m"),
            "active": {"type": "boolean", "description": "the touching joint is in force mode"}
        }),
    );
    let bytes = |v: serde_json::Value| v.to_string().into_bytes();
    [
        ("foxglove.JointStates", bytes(joint_states)),
        (RECORD_SCHEMA, bytes(record_schema())),
        ("softtouch.ForceReference", bytes(force_reference)),
    ]
}
