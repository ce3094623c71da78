//! ROS 2 messages for `--log-format ros2`: the log as a ROS 2 bag (rosbag2's MCAP layout).
//!
//! Every channel is CDR (`message_encoding = "cdr"`: little-endian plain CDR behind the
//! 4-byte encapsulation header `00 01 00 00`) with a `ros2msg` schema named as rosbag2 names
//! it (`sensor_msgs/msg/JointState`), whose text is the message definition followed by its
//! dependencies, each behind rosbag2's delimiter (80 `=`, then `MSG: pkg/Type`). The header's
//! profile is `ros2`. One message per channel per control period, `log_time` =
//! `publish_time` = the header stamp = simulated time (ns):
//!
//! | topic | type | content |
//! |---|---|---|
//! | `/joint_states` | `sensor_msgs/msg/JointState` | as the JSON log's `/joint_states`: per joint (URDF name) true link angle (rad), true link speed (rad/s), effort = `K_T·R_g·I_cmd` (N·m) |
//! | `/wrench/estimate` | `geometry_msgs/msg/WrenchStamped` | the touching joint's sensorless torque estimate as a force at the tool ([`tool_wrench`]), N, in the tool link's frame |
//! | `/wrench/true` | `geometry_msgs/msg/WrenchStamped` | the same from the true contact torque of the touching joint |
//! | `/mode` | `std_msgs/msg/UInt8MultiArray` | the controller mode code per joint (dimension `joint`), as `/record.mode`; names in the channel's `codes` metadata |
//!
//! Only CDR channels: `ros2 bag play` refuses a bag whose topics have different
//! serialization formats, so the JSON channels (`/record`, ...) are not in this file.
//!
//! CDR: the `cdr-encoding` crate (RustDDS's, serde): each field aligned to its size from the
//! start of the data after the encapsulation header; a `string` is its `uint32` length
//! (with the NUL), its bytes and a NUL; a `T[]` is its `uint32` count and the elements. The message structs below are the
//! definitions' fields in order, unbounded arrays as slices (a Rust array would encode
//! without the count).

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use byteorder::LittleEndian;
use mcap::records::MessageHeader;
use mcap::Writer;
use nalgebra::Vector3;
use serde::Serialize;
use softtouch_sim::{ArmModel, Record, NJ};

/// The encapsulation header of little-endian plain CDR (`CDR_LE`), before every message.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The topics, in channel order.
pub const TOPICS: [&str; 4] = ["/joint_states", "/wrench/estimate", "/wrench/true", "/mode"];

/// The message types of [`TOPICS`] (the schema names).
pub const TYPES: [&str; 4] = [
    "sensor_msgs/msg/JointState",
    "geometry_msgs/msg/WrenchStamped",
    "geometry_msgs/msg/WrenchStamped",
    "std_msgs/msg/UInt8MultiArray",
];

// Message definitions (the fields of the ROS 2 interfaces, Humble and later).
const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const JOINT_STATE: &str =
    "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n";
const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const WRENCH: &str = "Vector3 force\nVector3 torque\n";
const WRENCH_STAMPED: &str = "std_msgs/Header header\nWrench wrench\n";
const DIMENSION: &str = "string label\nuint32 size\nuint32 stride\n";
const LAYOUT: &str = "MultiArrayDimension[] dim\nuint32 data_offset\n";
const UINT8_MULTI_ARRAY: &str = "MultiArrayLayout layout\nuint8[] data\n";

/// A `ros2msg` schema as rosbag2 writes it: the root definition, then each dependency (once,
/// depth first in order of use) as `\n` + 80 `=` + `\nMSG: pkg/Type\n` + its definition.
pub fn definition(root: &str, deps: &[(&str, &str)]) -> String {
    let mut s = root.to_string();
    for (name, text) in deps {
        s.push('\n');
        s.push_str(&"=".repeat(80));
        s.push_str("\nMSG: ");
        s.push_str(name);
        s.push('\n');
        s.push_str(text);
    }
    s
}

/// The schema texts of [`TYPES`], in [`TOPICS`] order.
pub fn definitions() -> [String; 4] {
    let header = [
        ("std_msgs/Header", HEADER),
        ("builtin_interfaces/Time", TIME),
    ];
    let wrench = definition(
        WRENCH_STAMPED,
        &[
            header[0],
            header[1],
            ("geometry_msgs/Wrench", WRENCH),
            ("geometry_msgs/Vector3", VECTOR3),
        ],
    );
    [
        definition(JOINT_STATE, &header),
        wrench.clone(),
        wrench,
        definition(
            UINT8_MULTI_ARRAY,
            &[
                ("std_msgs/MultiArrayLayout", LAYOUT),
                ("std_msgs/MultiArrayDimension", DIMENSION),
            ],
        ),
    ]
}

/// `builtin_interfaces/msg/Time`.
#[derive(Serialize, Clone, Copy, Debug, PartialEq)]
pub struct Time {
    /// s.
    pub sec: i32,
    /// ns, `[0, 1e9)`.
    pub nanosec: u32,
}

impl Time {
    /// From a time in ns (seconds saturate at `i32::MAX`, 68 years).
    pub fn from_ns(ns: u64) -> Self {
        Time {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Serialize, Debug)]
pub struct Header<'a> {
    /// When.
    pub stamp: Time,
    /// The frame the data is expressed in (empty: none).
    pub frame_id: &'a str,
}

/// `sensor_msgs/msg/JointState`.
#[derive(Serialize, Debug)]
pub struct JointState<'a> {
    /// Stamp; no frame.
    pub header: Header<'a>,
    /// Joint names.
    pub name: &'a [String],
    /// rad.
    pub position: &'a [f64],
    /// rad/s.
    pub velocity: &'a [f64],
    /// N·m.
    pub effort: &'a [f64],
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Serialize, Clone, Copy, Debug, PartialEq)]
pub struct Vector3Msg {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl From<Vector3<f64>> for Vector3Msg {
    fn from(v: Vector3<f64>) -> Self {
        Vector3Msg {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

/// `geometry_msgs/msg/Wrench`.
#[derive(Serialize, Clone, Copy, Debug, PartialEq)]
pub struct Wrench {
    /// N.
    pub force: Vector3Msg,
    /// N·m.
    pub torque: Vector3Msg,
}

/// `geometry_msgs/msg/WrenchStamped`.
#[derive(Serialize, Debug)]
pub struct WrenchStamped<'a> {
    /// Stamp and frame.
    pub header: Header<'a>,
    /// The wrench in `header.frame_id`'s axes, about its origin.
    pub wrench: Wrench,
}

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Serialize, Debug)]
pub struct MultiArrayDimension<'a> {
    /// Name of the dimension.
    pub label: &'a str,
    /// Elements along it.
    pub size: u32,
    /// Elements spanned by one step of the enclosing dimension.
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Serialize, Debug)]
pub struct MultiArrayLayout<'a> {
    /// Dimensions, outermost first.
    pub dim: &'a [MultiArrayDimension<'a>],
    /// Elements before the data.
    pub data_offset: u32,
}

/// `std_msgs/msg/UInt8MultiArray`.
#[derive(Serialize, Debug)]
pub struct UInt8MultiArray<'a> {
    /// Shape.
    pub layout: MultiArrayLayout<'a>,
    /// Values.
    pub data: &'a [u8],
}

/// Encodes `msg` into `buf` (cleared first): [`CDR_LE`] then the CDR of `msg`, aligned from
/// the byte after the header.
pub fn encode<T: Serialize>(buf: &mut Vec<u8>, msg: &T) -> Result<(), cdr_encoding::Error> {
    buf.clear();
    buf.extend_from_slice(&CDR_LE);
    cdr_encoding::to_writer::<T, LittleEndian, _>(&mut *buf, msg)
}

/// The wrench at the tool that joint `joint`'s external torque `tau` (N·m, the log's sign:
/// `τ = −J_jᵀ F`) stands for, with the arm at link angles `q` (rad): the smallest force `F`
/// on the tool tip (the sphere centre `c`) that gives it, `F = −τ J_j / |J_j|²` with
/// `J_j = a_j × (c − o_j)` the joint's Jacobian column (the tip's velocity per rad/s of the
/// joint), so along the direction the joint moves the tip: at the touch pose the plate's
/// normal. Expressed in the tool link's frame (`model.tool.link_name`): force in its axes,
/// N; torque about its origin, `(c − p) × F`, N·m (zero when the frame is at the sphere
/// centre, as in the bundled URDF). NaN if the tip is on the joint's axis (no lever).
pub fn tool_wrench(model: &ArmModel, q: &[f64; NJ], joint: usize, tau: f64) -> Wrench {
    let frames = model.link_frames(q);
    let last = &frames[NJ - 1];
    let c = last.point(&model.tool.center);
    let a = frames[joint].rotation * model.joints[joint].axis;
    let jac = a.cross(&(c - frames[joint].origin));
    let n2 = jac.norm_squared();
    let f_world = if n2 > 1e-18 {
        jac * (-tau / n2)
    } else {
        Vector3::repeat(f64::NAN)
    };
    let pose = &model.tool.link_pose;
    // Tool link → world rotation.
    let r = last.rotation * pose.rotation;
    let force = r.transpose() * f_world;
    let lever = pose.rotation.transpose() * (model.tool.center - pose.origin);
    Wrench {
        force: force.into(),
        torque: lever.cross(&force).into(),
    }
}

/// The ROS 2 channels of one log and the scratch state to encode them.
pub struct Channels {
    ids: [u16; 4],
    model: ArmModel,
    names: [String; NJ],
    effort_per_amp: [f64; NJ],
    tool_frame: String,
    touch: usize,
    buf: Vec<u8>,
}

impl Channels {
    /// Adds the schemas and channels of [`TOPICS`] to `w`, for a run of `model` touching
    /// with joint `touch`; `codes` (the mode names as JSON) goes to `/mode`'s metadata.
    pub fn add<W: Write + Seek>(
        w: &mut Writer<W>,
        model: &ArmModel,
        touch: usize,
        codes: &str,
    ) -> Result<Self, mcap::McapError> {
        let mut ids = [0; 4];
        let mut schema_ids: BTreeMap<&str, u16> = BTreeMap::new();
        let defs = definitions();
        for (i, topic) in TOPICS.iter().enumerate() {
            let sid = match schema_ids.get(TYPES[i]) {
                Some(&s) => s,
                None => {
                    let s = w.add_schema(TYPES[i], "ros2msg", defs[i].as_bytes())?;
                    schema_ids.insert(TYPES[i], s);
                    s
                }
            };
            let mut meta = BTreeMap::new();
            if *topic == "/mode" {
                meta.insert("codes".to_string(), codes.to_string());
            }
            ids[i] = w.add_channel(sid, topic, "cdr", &meta)?;
        }
        Ok(Channels {
            ids,
            model: model.clone(),
            names: std::array::from_fn(|i| model.joints[i].name.clone()),
            effort_per_amp: softtouch_viz::messages::effort_per_amp(model),
            tool_frame: model.tool.link_name.clone(),
            touch,
            buf: Vec::with_capacity(256),
        })
    }

    /// Writes one control period `r` at `ns` (one message per channel); returns the number
    /// of messages written.
    pub fn write<W: Write + Seek>(
        &mut self,
        w: &mut Writer<W>,
        sequence: u32,
        ns: u64,
        r: &Record,
    ) -> Result<u64, mcap::McapError> {
        let stamp = Time::from_ns(ns);
        let effort: [f64; NJ] =
            std::array::from_fn(|i| self.effort_per_amp[i] * r.current_command[i]);
        let j = self.touch;
        let wrench = |tau: f64| tool_wrench(&self.model, &r.link_angle, j, tau);
        let (estimate, truth) = (
            wrench(r.est_external_torque[j]),
            wrench(r.contact_torque[j]),
        );
        let dim = [MultiArrayDimension {
            label: "joint",
            size: NJ as u32,
            stride: NJ as u32,
        }];
        let header = |frame_id| Header { stamp, frame_id };
        let mut put = |k: usize, buf: &[u8]| {
            let h = MessageHeader {
                channel_id: self.ids[k],
                sequence,
                log_time: ns,
                publish_time: ns,
            };
            w.write_to_known_channel(&h, buf)
        };
        let buf = &mut self.buf;
        let cdr = |e: cdr_encoding::Error| mcap::McapError::Io(std::io::Error::other(e));
        encode(
            buf,
            &JointState {
                header: header(""),
                name: &self.names,
                position: &r.link_angle,
                velocity: &r.link_speed,
                effort: &effort,
            },
        )
        .map_err(cdr)?;
        put(0, buf)?;
        for (k, wr) in [(1, estimate), (2, truth)] {
            encode(
                buf,
                &WrenchStamped {
                    header: header(&self.tool_frame),
                    wrench: wr,
                },
            )
            .map_err(cdr)?;
            put(k, buf)?;
        }
        encode(
            buf,
            &UInt8MultiArray {
                layout: MultiArrayLayout {
                    dim: &dim,
                    data_offset: 0,
                },
                data: &r.mode,
            },
        )
        .map_err(cdr)?;
        put(3, buf)?;
        Ok(TOPICS.len() as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bytes(msg: &impl Serialize) -> Vec<u8> {
        let mut b = Vec::new();
        encode(&mut b, msg).unwrap();
        b
    }

    /// A JointState by hand: the float64 sequence after the names is padded to 8 from the
    /// start of the data (after the 4-byte header), not from the start of the buffer.
    #[test]
    fn joint_state_bytes_by_hand() {
        let names = ["joint1".to_string()];
        let msg = JointState {
            header: Header {
                stamp: Time { sec: 3, nanosec: 5 },
                frame_id: "",
            },
            name: &names,
            position: &[1.0, -2.0],
            velocity: &[],
            effort: &[0.5],
        };
        // Offsets from the start of the data.
        #[rustfmt::skip]
        let mut want: Vec<u8> = vec![
            0, 1, 0, 0,             // CDR_LE
            3, 0, 0, 0,             //  0: stamp.sec (int32)
            5, 0, 0, 0,             //  4: stamp.nanosec (uint32)
            1, 0, 0, 0, 0,          //  8: frame_id "": length 1 (the NUL), NUL
            0, 0, 0,                // 13: pad to 4
            1, 0, 0, 0,             // 16: name: 1 string
            7, 0, 0, 0,             // 20: its length with the NUL
            b'j', b'o', b'i', b'n', b't', b'1', 0, // 24
            0,                      // 31: pad to 4
            2, 0, 0, 0,             // 32: position: 2 float64
            0, 0, 0, 0,             // 36: pad to 8 (40 in the buffer: aligned there, not here)
        ];
        want.extend(1.0f64.to_le_bytes()); // 40
        want.extend((-2.0f64).to_le_bytes()); // 48
        want.extend([0, 0, 0, 0]); // 56: velocity: empty
        want.extend([1, 0, 0, 0]); // 60: effort: 1 float64, at 64 without padding
        want.extend(0.5f64.to_le_bytes()); // 64
        assert_eq!(bytes(&msg), want);
    }

    /// A WrenchStamped: the float64s after the frame id "tool_tip" (length 9 + 4 = 13 bytes
    /// after the stamp, ending at 21) start at 24.
    #[test]
    fn wrench_stamped_bytes_by_hand() {
        let v = |x, y, z| Vector3Msg { x, y, z };
        let msg = WrenchStamped {
            header: Header {
                stamp: Time {
                    sec: 0,
                    nanosec: 1_000_000,
                },
                frame_id: "tool_tip",
            },
            wrench: Wrench {
                force: v(1.0, 2.0, 3.0),
                torque: v(-1.0, 0.0, 0.25),
            },
        };
        let mut want: Vec<u8> = vec![0, 1, 0, 0, 0, 0, 0, 0];
        want.extend(1_000_000u32.to_le_bytes());
        want.extend(9u32.to_le_bytes());
        want.extend(b"tool_tip\0");
        want.extend([0, 0, 0]); // 21 -> 24
        for x in [1.0f64, 2.0, 3.0, -1.0, 0.0, 0.25] {
            want.extend(x.to_le_bytes());
        }
        assert_eq!(bytes(&msg), want);
    }

    /// A UInt8MultiArray: a sequence of structs with a string, then the uint8 sequence.
    #[test]
    fn uint8_multi_array_bytes_by_hand() {
        let dim = [MultiArrayDimension {
            label: "joint",
            size: 3,
            stride: 3,
        }];
        let msg = UInt8MultiArray {
            layout: MultiArrayLayout {
                dim: &dim,
                data_offset: 0,
            },
            data: &[0, 1, 2],
        };
        #[rustfmt::skip]
        let want: Vec<u8> = vec![
            0, 1, 0, 0,
            1, 0, 0, 0,                             //  0: dim: 1 element
            6, 0, 0, 0, b'j', b'o', b'i', b'n', b't', 0, //  4: label "joint"
            0, 0,                                   // 14: pad to 4
            3, 0, 0, 0,                             // 16: size
            3, 0, 0, 0,                             // 20: stride
            0, 0, 0, 0,                             // 24: data_offset
            3, 0, 0, 0, 0, 1, 2,                    // 28: data
        ];
        assert_eq!(bytes(&msg), want);
    }

    /// The schema text: rosbag2's delimiter between the definitions.
    #[test]
    fn definition_has_rosbag2_delimiters() {
        let d = &definitions()[0];
        let sep = format!("\n{}\nMSG: ", "=".repeat(80));
        assert!(d.starts_with("std_msgs/Header header\n"));
        assert_eq!(d.matches(&sep).count(), 2);
        assert!(d.contains(&format!(
            "{sep}std_msgs/Header\nbuiltin_interfaces/Time stamp\n"
        )));
        assert!(d.ends_with(&format!(
            "{sep}builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
        )));
        // Vector3 once, though Wrench uses it twice.
        assert_eq!(
            definitions()[1]
                .matches("MSG: geometry_msgs/Vector3")
                .count(),
            1
        );
    }

    /// The wrench gives back the joint's torque through the Jacobian transpose, at any
    /// pose, and at the bundled arm's tool it is along the forearm's z: `F_z = −τ / 0.52 m`.
    #[test]
    fn tool_wrench_inverts_the_jacobian_transpose() {
        let model = ArmModel::bundled();
        for q in [[0.0, 0.0, 0.0], [0.4, -0.3, 0.7], [-1.0, 0.5, -0.2]] {
            let frames = model.link_frames(&q);
            let c = frames[NJ - 1].point(&model.tool.center);
            let r = frames[NJ - 1].rotation * model.tool.link_pose.rotation;
            for (j, frame) in frames.iter().enumerate() {
                let w = tool_wrench(&model, &q, j, -20.0);
                let f = r * Vector3::new(w.force.x, w.force.y, w.force.z);
                let a = frame.rotation * model.joints[j].axis;
                let tau = -a.dot(&(c - frame.origin).cross(&f));
                assert!((tau + 20.0).abs() < 1e-9, "q {q:?} joint {j}: {tau}");
                assert_eq!((w.torque.x, w.torque.y, w.torque.z), (0.0, 0.0, 0.0));
            }
            let w = tool_wrench(&model, &q, 2, -20.0);
            assert!(w.force.x.abs() < 1e-12 && w.force.y.abs() < 1e-12, "{w:?}");
            assert!((w.force.z - 20.0 / 0.52).abs() < 1e-9, "{w:?}");
        }
        // The tip on joint 1's axis (the arm folded over it): no lever, NaN.
        let mut m = model.clone();
        m.tool.center = Vector3::new(0.0, 0.0, 0.0);
        m.joints[2].origin_xyz = Vector3::new(-0.10, 0.0, 0.45);
        let w = tool_wrench(&m, &[0.0, 0.0, 0.0], 0, 1.0);
        assert!(w.force.x.is_nan());
    }
}
