//! The arm model loaded from a URDF and its companion drive file.
//!
//! [`ArmModel`] is plain data: per revolute joint the URDF origin (`xyz`, `rpy`), the axis,
//! the limits, the link-side friction and the mass data of the link it moves (fixed children,
//! such as the tool, lumped in), plus the drive parameters from the TOML file. Both the
//! rapier multibody ([`crate::Sim`]) and, later, the core's `LinkChain` are built from it, so
//! the simulated plant and the controller's model agree by construction.
//!
//! Frames follow the URDF convention: the frame of the link moved by joint `i` is
//! `parent frame * Trans(xyz) * Rpy(rpy) * Rot(axis, q_i)`. Inertias are about the link's
//! centre of mass, in the link frame (the URDF inertial origin's `rpy` already applied,
//! `I = R I' Rᵀ`).

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use serde::Deserialize;
use softtouch_core::JointDrive;

use crate::error::{finite, non_negative, positive, SimError};

/// Number of actuated joints of the arm.
pub const NJ: usize = 3;

/// Drive data of one joint (from the drive file). SI units; sides as in
/// [`softtouch_core::JointDrive`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveParams {
    /// `R_g`: gear ratio (motor turns per link turn).
    pub gear_ratio: f64,
    /// `J_M`: rotor inertia on the motor shaft, kg·m².
    pub rotor_inertia: f64,
    /// `K_T`: torque constant, N·m/A (motor side).
    pub torque_constant: f64,
    /// `K_S`: torsional stiffness, N·m/rad (link side).
    pub stiffness: f64,
    /// `D_S`: torsional damping, N·m·s/rad (link side).
    pub torsion_damping: f64,
    /// `D_M`: motor viscous friction, N·m·s/rad (motor side).
    pub motor_damping: f64,
    /// Current saturation, A.
    pub current_limit: f64,
    /// Current-loop bandwidth (first-order lag pole), rad/s. The file gives it in Hz
    /// (`current_bandwidth_hz`, default 500 Hz).
    pub current_bandwidth: f64,
}

/// One revolute joint and the link it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct JointModel {
    /// Joint name in the URDF.
    pub name: String,
    /// Name of the (first) child link, the body this joint moves.
    pub link_name: String,
    /// Joint origin translation in the parent link frame, m.
    pub origin_xyz: Vector3<f64>,
    /// Joint origin roll, pitch, yaw, rad (as written in the URDF; for a joint hanging off a
    /// fixed child these are of the composed rotation).
    pub origin_rpy: [f64; 3],
    /// Joint origin rotation `Rpy(rpy)` (parent frame → joint frame).
    pub origin_rotation: Matrix3<f64>,
    /// Unit rotation axis in the joint (= child link) frame.
    pub axis: Vector3<f64>,
    /// Lower position limit, rad (`-inf` for a continuous joint).
    pub lower: f64,
    /// Upper position limit, rad (`+inf` for a continuous joint).
    pub upper: f64,
    /// Speed limit, rad/s, from the URDF `<limit velocity>` (`+inf` when the URDF gives
    /// none, or 0, as for a continuous joint without a `<limit>`).
    pub velocity_limit: f64,
    /// `D_L`: link-side viscous friction from URDF `<dynamics damping>`, N·m·s/rad.
    pub damping: f64,
    /// Link-side Coulomb friction from URDF `<dynamics friction>`, N·m.
    pub friction: f64,
    /// Mass of the moved body (fixed children lumped in), kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, link frame axes, kg·m².
    pub inertia: Matrix3<f64>,
    /// Drive data of this joint.
    pub drive: DriveParams,
}

/// The contact tip: a sphere fixed to the last link.
#[derive(Clone, Debug, PartialEq)]
pub struct ToolTip {
    /// URDF link that carries the sphere.
    pub link_name: String,
    /// Sphere centre in the last moving link's frame, m.
    pub center: Vector3<f64>,
    /// Sphere radius, m.
    pub radius: f64,
    /// Pose of the link `link_name` (its URDF frame) in the last moving link's frame.
    pub link_pose: Frame,
}

/// A 3-DOF flexible-joint arm: kinematics, mass data, friction and drives.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmModel {
    /// Robot name in the URDF.
    pub name: String,
    /// The three revolute joints from the base out.
    pub joints: [JointModel; NJ],
    /// The contact tip on the last link.
    pub tool: ToolTip,
    /// Gravity in the world (= base link) frame, m/s². Default `(0, 0, -9.81)`.
    pub gravity: Vector3<f64>,
    /// Coulomb friction smoothing speed: `f = F_c tanh(ω / coulomb_speed)`, rad/s.
    pub coulomb_speed: f64,
    /// Link angles at which [`ArmModel::joint_drives`] evaluates `link_inertia`, rad.
    pub reference_pose: [f64; NJ],
    /// The URDF text this model was parsed from, for viewers (the CLI embeds it in its logs);
    /// nothing in the simulation reads it.
    pub urdf: std::sync::Arc<str>,
}

/// World pose of a link frame: rotation and origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Rotation link → world.
    pub rotation: Matrix3<f64>,
    /// Origin in the world, m.
    pub origin: Vector3<f64>,
}

impl Frame {
    /// Maps a point given in this frame to the world, m.
    pub fn point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.origin + self.rotation * p
    }
}

/// URDF `rpy` → rotation matrix `Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn rpy_matrix(rpy: [f64; 3]) -> Matrix3<f64> {
    let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), rpy[0]);
    let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), rpy[1]);
    let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), rpy[2]);
    (rz * ry * rx).into_inner()
}

/// The bundled URDF (`urdf/arm3.urdf` at the repository root).
pub const BUNDLED_URDF: &str = include_str!("../../../urdf/arm3.urdf");
/// The bundled drive file (`urdf/arm3.drive.toml`).
pub const BUNDLED_DRIVE: &str = include_str!("../../../urdf/arm3.drive.toml");

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DriveFile {
    coulomb_speed: f64,
    reference_pose: [f64; NJ],
    tool: ToolSection,
    joints: BTreeMap<String, DriveEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ToolSection {
    link: String,
}

fn default_bandwidth_hz() -> f64 {
    500.0
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DriveEntry {
    gear_ratio: f64,
    rotor_inertia: f64,
    torque_constant: f64,
    stiffness: f64,
    torsion_damping: f64,
    motor_damping: f64,
    current_limit: f64,
    #[serde(default = "default_bandwidth_hz")]
    current_bandwidth_hz: f64,
}

/// Mass data being accumulated while lumping fixed children.
#[derive(Clone, Copy)]
struct Mass {
    m: f64,
    /// First moment `Σ m c`.
    mc: Vector3<f64>,
    /// Inertia about the body frame origin, body axes.
    i_origin: Matrix3<f64>,
}

impl Mass {
    fn zero() -> Self {
        Mass {
            m: 0.0,
            mc: Vector3::zeros(),
            i_origin: Matrix3::zeros(),
        }
    }
    /// Adds a point-mass-plus-inertia `(m, c, I_c)` given in the body frame.
    fn add(&mut self, m: f64, c: Vector3<f64>, i_c: Matrix3<f64>) {
        self.m += m;
        self.mc += m * c;
        self.i_origin += i_c + m * (c.dot(&c) * Matrix3::identity() - c * c.transpose());
    }
    fn com_and_inertia(&self) -> (Vector3<f64>, Matrix3<f64>) {
        if self.m <= 0.0 {
            return (Vector3::zeros(), self.i_origin);
        }
        let c = self.mc / self.m;
        let i_c = self.i_origin - self.m * (c.dot(&c) * Matrix3::identity() - c * c.transpose());
        (c, i_c)
    }
}

fn link_of<'a>(robot: &'a urdf_rs::Robot, name: &str) -> Option<&'a urdf_rs::Link> {
    robot.links.iter().find(|l| l.name == name)
}

/// Checks that the URDF's links and joints form one tree and returns its root link's name.
///
/// Refused, each naming the joint (or link) at fault: a duplicate link or joint name, a
/// joint whose parent or child link does not exist, a joint whose parent is its own child,
/// a link that is the child of two joints, a cycle of joints (`a → b → a`, which also
/// leaves its links unreachable from the root), and several root links (links that are
/// nobody's child). Runs in `O(n log n)` time and `O(n)` memory for `n` links and joints.
pub(crate) fn check_tree(robot: &urdf_rs::Robot, un: &str) -> Result<String, SimError> {
    use std::collections::{BTreeMap, BTreeSet};
    let mut links = BTreeSet::new();
    for l in &robot.links {
        if !links.insert(l.name.as_str()) {
            return Err(SimError::bad(
                un,
                format!("link \"{}\"", l.name),
                "defined twice",
            ));
        }
    }
    // child link -> the joint that moves it
    let mut parent_joint: BTreeMap<&str, &urdf_rs::Joint> = BTreeMap::new();
    let mut joint_names = BTreeSet::new();
    for j in &robot.joints {
        let jn = format!("joint \"{}\"", j.name);
        if !joint_names.insert(j.name.as_str()) {
            return Err(SimError::bad(un, jn, "defined twice"));
        }
        for (role, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains(l.as_str()) {
                return Err(SimError::bad(
                    un,
                    jn,
                    format!("its {role} link \"{l}\" does not exist"),
                ));
            }
        }
        if j.parent.link == j.child.link {
            return Err(SimError::bad(
                un,
                jn,
                format!(
                    "its parent link \"{}\" is its own child (a cycle): the links must form a tree",
                    j.parent.link
                ),
            ));
        }
        if let Some(other) = parent_joint.insert(j.child.link.as_str(), j) {
            return Err(SimError::bad(
                un,
                jn,
                format!(
                    "link \"{}\" is already the child of joint \"{}\" (a closed loop): the links must form a tree",
                    j.child.link, other.name
                ),
            ));
        }
    }
    // Each link has at most one parent joint: walking up from any link either reaches a
    // root or comes back onto its own walk (a cycle). Links already known to reach a root
    // end a walk, so every link is walked once (`O(n log n)` in all).
    let mut reaches_root: BTreeSet<&str> = BTreeSet::new();
    for l in &robot.links {
        let mut walk: Vec<&str> = Vec::new();
        let mut on_walk: BTreeMap<&str, usize> = BTreeMap::new();
        let mut link = l.name.as_str();
        while !reaches_root.contains(link) {
            if let Some(&m) = on_walk.get(link) {
                // walk[m..] is a cycle: the joints moving those links, top down.
                let mut names: Vec<&str> = walk[m..]
                    .iter()
                    .rev()
                    .map(|l| parent_joint[l].name.as_str())
                    .collect();
                names.push(names[0]);
                return Err(SimError::bad(
                    un,
                    format!("joint \"{}\"", names[names.len() - 2]),
                    format!(
                        "the joints {} form a cycle (their links are not reachable from the root): the links must form a tree",
                        names.join(" -> ")
                    ),
                ));
            }
            on_walk.insert(link, walk.len());
            walk.push(link);
            match parent_joint.get(link) {
                Some(up) => link = up.parent.link.as_str(),
                None => break,
            }
        }
        reaches_root.extend(walk);
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !parent_joint.contains_key(l))
        .collect();
    match roots.as_slice() {
        [root] => Ok(root.to_string()),
        [] => Err(SimError::bad(
            un,
            "robot",
            "no root link (every link is a child)",
        )),
        [first, rest @ ..] => {
            let names = rest
                .iter()
                .map(|l| format!("\"{l}\""))
                .collect::<Vec<_>>()
                .join(", ");
            let hanging: Vec<String> = robot
                .joints
                .iter()
                .filter(|j| rest.contains(&j.parent.link.as_str()))
                .map(|j| format!("\"{}\"", j.name))
                .collect();
            Err(SimError::bad(
                un,
                "robot",
                format!(
                    "several root links: \"{first}\" and {names} are nobody's child (not reachable from \"{first}\"{}); connect them with a joint",
                    if hanging.is_empty() {
                        String::new()
                    } else {
                        format!(", nor are the joints {} under them", hanging.join(", "))
                    }
                ),
            ))
        }
    }
}

impl ArmModel {
    /// Loads a URDF and its drive file.
    ///
    /// The URDF must contain a serial chain of exactly three revolute (or continuous) joints
    /// from the root link; fixed joints are allowed anywhere and their children's mass data is
    /// lumped into the moving parent. Every revolute joint needs a `[joints.NAME]` table in the
    /// drive file, and the drive file's `tool.link` must name a link (fixed to the last moving
    /// link) with a `<collision>` sphere.
    pub fn load(
        urdf_path: impl AsRef<Path>,
        drive_path: impl AsRef<Path>,
    ) -> Result<Self, SimError> {
        let urdf_path = urdf_path.as_ref();
        let drive_path = drive_path.as_ref();
        let read = |p: &Path| {
            std::fs::read_to_string(p).map_err(|source| SimError::Io {
                path: p.to_path_buf(),
                source,
            })
        };
        let urdf = read(urdf_path)?;
        let drive = read(drive_path)?;
        Self::from_strs(
            &urdf,
            &urdf_path.display().to_string(),
            &drive,
            &drive_path.display().to_string(),
        )
    }

    /// The repository's arm (`urdf/arm3.urdf` + `urdf/arm3.drive.toml`, compiled in).
    pub fn bundled() -> Self {
        Self::from_strs(
            BUNDLED_URDF,
            "urdf/arm3.urdf",
            BUNDLED_DRIVE,
            "urdf/arm3.drive.toml",
        )
        .expect("the bundled arm model is valid (checked by the tests)")
    }

    /// Parses a URDF and a drive file given as text; `urdf_name` and `drive_name` are used in
    /// error messages.
    pub fn from_strs(
        urdf: &str,
        urdf_name: &str,
        drive: &str,
        drive_name: &str,
    ) -> Result<Self, SimError> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| SimError::Urdf {
            file: urdf_name.to_string(),
            message: e.to_string(),
        })?;
        let df: DriveFile = toml::from_str(drive).map_err(|e| SimError::Toml {
            file: drive_name.to_string(),
            message: e.to_string(),
        })?;
        let dn = drive_name;
        let un = urdf_name;

        // The links and joints must form one tree (checked before walking it: a cycle would
        // make the walk below run without end).
        let root = check_tree(&robot, un)?;
        let roots = [link_of(&robot, &root).expect("check_tree returns a link")];
        let link_by_name = |name: &str| robot.links.iter().find(|l| l.name == name);

        // Walk the chain. `body` holds the links rigidly attached to the current moving body
        // with their pose relative to its frame.
        let mut body: Vec<(String, Matrix3<f64>, Vector3<f64>)> =
            vec![(roots[0].name.clone(), Matrix3::identity(), Vector3::zeros())];
        let mut joints: Vec<JointModel> = Vec::new();
        let mut tool: Option<ToolTip> = None;
        loop {
            // Lump fixed children (transitively).
            let mut k = 0;
            while k < body.len() {
                let (pname, pr, pt) = body[k].clone();
                for j in robot.joints.iter().filter(|j| j.parent.link == pname) {
                    if matches!(j.joint_type, urdf_rs::JointType::Fixed) {
                        let r = pr * rpy_matrix(j.origin.rpy.0);
                        let t = pt + pr * Vector3::from(j.origin.xyz.0);
                        body.push((j.child.link.clone(), r, t));
                    }
                }
                k += 1;
            }
            // Lumped mass of the body (skip the root: it is fixed).
            if let Some(last) = joints.last_mut() {
                let mut mass = Mass::zero();
                for (name, r, t) in &body {
                    let l = link_by_name(name).ok_or_else(|| SimError::Missing {
                        file: un.to_string(),
                        what: format!("link \"{name}\""),
                    })?;
                    let ine = &l.inertial;
                    let field = format!("link \"{name}\" inertial");
                    let m = non_negative(un, &format!("{field} mass"), ine.mass.value)?;
                    let i = &ine.inertia;
                    let i_p = Matrix3::new(
                        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
                    );
                    if i_p.iter().any(|v| !v.is_finite()) {
                        return Err(SimError::bad(un, format!("{field} inertia"), "not finite"));
                    }
                    let r_in = r * rpy_matrix(ine.origin.rpy.0);
                    let c = t + r * Vector3::from(ine.origin.xyz.0);
                    mass.add(m, c, r_in * i_p * r_in.transpose());
                    if name == &df.tool.link {
                        let s = l
                            .collision
                            .iter()
                            .find_map(|c| match c.geometry {
                                urdf_rs::Geometry::Sphere { radius } => Some((c, radius)),
                                _ => None,
                            })
                            .ok_or_else(|| SimError::Missing {
                                file: un.to_string(),
                                what: format!("link \"{name}\" collision sphere (tool tip)"),
                            })?;
                        let radius = positive(un, &format!("link \"{name}\" sphere radius"), s.1)?;
                        tool = Some(ToolTip {
                            link_name: name.clone(),
                            center: t + r * Vector3::from(s.0.origin.xyz.0),
                            radius,
                            link_pose: Frame {
                                rotation: *r,
                                origin: *t,
                            },
                        });
                    }
                }
                if mass.m <= 0.0 {
                    return Err(SimError::bad(
                        un,
                        format!("link \"{}\" inertial mass", last.link_name),
                        "the moving body has no mass",
                    ));
                }
                let (c, i_c) = mass.com_and_inertia();
                last.mass = mass.m;
                last.com = c;
                last.inertia = i_c;
            }
            // Next moving joint.
            let names: Vec<&String> = body.iter().map(|b| &b.0).collect();
            let next: Vec<&urdf_rs::Joint> = robot
                .joints
                .iter()
                .filter(|j| names.contains(&&j.parent.link))
                .filter(|j| !matches!(j.joint_type, urdf_rs::JointType::Fixed))
                .collect();
            if next.is_empty() {
                break;
            }
            if next.len() > 1 {
                return Err(SimError::bad(
                    un,
                    format!("joint \"{}\"", next[1].name),
                    "the chain branches: only a serial chain is supported",
                ));
            }
            let j = next[0];
            let (lower, upper) = match j.joint_type {
                urdf_rs::JointType::Revolute => (j.limit.lower, j.limit.upper),
                urdf_rs::JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                _ => {
                    return Err(SimError::bad(
                        un,
                        format!("joint \"{}\" type", j.name),
                        "only revolute, continuous and fixed joints are supported",
                    ))
                }
            };
            if lower.partial_cmp(&upper) != Some(std::cmp::Ordering::Less) {
                return Err(SimError::bad(
                    un,
                    format!("joint \"{}\" limit", j.name),
                    format!("lower {lower} must be below upper {upper}"),
                ));
            }
            let velocity_limit = if j.limit.velocity > 0.0 {
                j.limit.velocity
            } else if j.limit.velocity == 0.0 {
                f64::INFINITY
            } else {
                return Err(SimError::bad(
                    un,
                    format!("joint \"{}\" limit velocity", j.name),
                    format!("must be >= 0 rad/s (got {})", j.limit.velocity),
                ));
            };
            let parent = body
                .iter()
                .find(|b| b.0 == j.parent.link)
                .expect("filtered above");
            let origin_rotation = parent.1 * rpy_matrix(j.origin.rpy.0);
            let origin_xyz = parent.2 + parent.1 * Vector3::from(j.origin.xyz.0);
            let (r, p, y) = Rotation3::from_matrix_unchecked(origin_rotation).euler_angles();
            let axis = Vector3::from(j.axis.xyz.0);
            let n = axis.norm();
            if !(n.is_finite() && n > 1e-9) {
                return Err(SimError::bad(
                    un,
                    format!("joint \"{}\" axis", j.name),
                    "zero or not finite",
                ));
            }
            for (v, f) in origin_xyz
                .iter()
                .chain(j.origin.rpy.0.iter())
                .zip(["xyz"; 6])
            {
                finite(un, &format!("joint \"{}\" origin {f}", j.name), *v)?;
            }
            let (damping, friction) = match &j.dynamics {
                Some(d) => (
                    non_negative(
                        un,
                        &format!("joint \"{}\" dynamics damping", j.name),
                        d.damping,
                    )?,
                    non_negative(
                        un,
                        &format!("joint \"{}\" dynamics friction", j.name),
                        d.friction,
                    )?,
                ),
                None => (0.0, 0.0),
            };
            let e = df.joints.get(&j.name).ok_or_else(|| SimError::Missing {
                file: dn.to_string(),
                what: format!("[joints.{}] table", j.name),
            })?;
            let f = |key: &str| format!("joints.{}.{key}", j.name);
            let drive = DriveParams {
                gear_ratio: positive(dn, &f("gear_ratio"), e.gear_ratio)?,
                rotor_inertia: positive(dn, &f("rotor_inertia"), e.rotor_inertia)?,
                torque_constant: positive(dn, &f("torque_constant"), e.torque_constant)?,
                stiffness: positive(dn, &f("stiffness"), e.stiffness)?,
                torsion_damping: non_negative(dn, &f("torsion_damping"), e.torsion_damping)?,
                motor_damping: non_negative(dn, &f("motor_damping"), e.motor_damping)?,
                current_limit: positive(dn, &f("current_limit"), e.current_limit)?,
                current_bandwidth: 2.0
                    * std::f64::consts::PI
                    * positive(dn, &f("current_bandwidth_hz"), e.current_bandwidth_hz)?,
            };
            joints.push(JointModel {
                name: j.name.clone(),
                link_name: j.child.link.clone(),
                origin_xyz,
                origin_rpy: [r, p, y],
                origin_rotation,
                axis: axis / n,
                lower,
                upper,
                velocity_limit,
                damping,
                friction,
                mass: 0.0,
                com: Vector3::zeros(),
                inertia: Matrix3::zeros(),
                drive,
            });
            body = vec![(j.child.link.clone(), Matrix3::identity(), Vector3::zeros())];
        }
        if joints.len() != NJ {
            return Err(SimError::bad(
                un,
                "robot",
                format!(
                    "expected {NJ} revolute joints in a chain, found {}",
                    joints.len()
                ),
            ));
        }
        for name in df.joints.keys() {
            if !joints.iter().any(|j| &j.name == name) {
                return Err(SimError::bad(
                    dn,
                    format!("joints.{name}"),
                    format!("no revolute joint \"{name}\" in {un}"),
                ));
            }
        }
        let tool = tool.ok_or_else(|| SimError::Missing {
            file: un.to_string(),
            what: format!(
                "link \"{}\" (drive file tool.link) fixed to the last moving link",
                df.tool.link
            ),
        })?;
        let coulomb_speed = positive(dn, "coulomb_speed", df.coulomb_speed)?;
        for (i, q) in df.reference_pose.iter().enumerate() {
            finite(dn, &format!("reference_pose[{i}]"), *q)?;
        }
        let joints: [JointModel; NJ] = joints.try_into().expect("length checked");
        let model = ArmModel {
            name: robot.name.clone(),
            joints,
            tool,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            coulomb_speed,
            reference_pose: df.reference_pose,
            urdf: urdf.into(),
        };
        for (i, d) in model.joint_drives().iter().enumerate() {
            d.validate().map_err(|e| {
                SimError::bad(
                    dn,
                    format!("joints.{}", model.joints[i].name),
                    e.to_string(),
                )
            })?;
        }
        Ok(model)
    }

    /// World frames of the three moving links at link angles `q` (rad).
    pub fn link_frames(&self, q: &[f64; NJ]) -> [Frame; NJ] {
        let mut r = Matrix3::identity();
        let mut t = Vector3::zeros();
        let mut out = [Frame {
            rotation: r,
            origin: t,
        }; NJ];
        for (i, j) in self.joints.iter().enumerate() {
            t += r * j.origin_xyz;
            r = r
                * j.origin_rotation
                * Rotation3::from_axis_angle(&Unit::new_normalize(j.axis), q[i]).into_inner();
            out[i] = Frame {
                rotation: r,
                origin: t,
            };
        }
        out
    }

    /// Joint axes in the world at `q` (unit vectors).
    pub fn joint_axes(&self, q: &[f64; NJ]) -> [Vector3<f64>; NJ] {
        let f = self.link_frames(q);
        std::array::from_fn(|i| f[i].rotation * self.joints[i].axis)
    }

    /// Tool-tip sphere centre in the world at `q`, m.
    pub fn tip_position(&self, q: &[f64; NJ]) -> Vector3<f64> {
        self.link_frames(q)[NJ - 1].point(&self.tool.center)
    }

    /// `H_ii(q)`: inertia about joint `i`'s axis of everything it moves with the other joints
    /// locked (the diagonal of the joint-space mass matrix), kg·m².
    pub fn axis_inertia(&self, i: usize, q: &[f64; NJ]) -> f64 {
        let f = self.link_frames(q);
        let a = f[i].rotation * self.joints[i].axis;
        let o = f[i].origin;
        (i..NJ)
            .map(|k| {
                let j = &self.joints[k];
                let c = f[k].point(&j.com) - o;
                let i_w = f[k].rotation * j.inertia * f[k].rotation.transpose();
                j.mass * a.cross(&c).norm_squared() + a.dot(&(i_w * a))
            })
            .sum()
    }

    /// The core's drive parameters per joint. `link_inertia` is `H_ii` at
    /// [`ArmModel::reference_pose`] (see [`ArmModel::axis_inertia`]); `link_damping` is the
    /// URDF `<dynamics damping>`.
    pub fn joint_drives(&self) -> [JointDrive<f64>; NJ] {
        std::array::from_fn(|i| {
            let d = &self.joints[i].drive;
            JointDrive {
                rotor_inertia: d.rotor_inertia,
                motor_damping: d.motor_damping,
                gear_ratio: d.gear_ratio,
                torque_constant: d.torque_constant,
                stiffness: d.stiffness,
                torsion_damping: d.torsion_damping,
                link_inertia: self.axis_inertia(i, &self.reference_pose),
                link_damping: self.joints[i].damping,
                current_limit: d.current_limit,
            }
        })
    }

    /// Static gravity load torque `c(q)` per joint, N·m: the joint torque the drives must
    /// supply to hold the links still at `q` (equal to the spring torque `K_S θ_S` in static
    /// equilibrium), `c_i = -a_i · Σ_{k≥i} (p_k - o_i) × m_k g` from the URDF masses and
    /// centres of mass (`a_i`, `o_i` joint `i`'s axis and origin, `p_k` link `k`'s centre of
    /// mass, all in the world at `q`). Plain kinematics, no physics engine; the sim's rapier
    /// multibody agrees to rounding (tests/physics.rs).
    pub fn gravity_torque(&self, q: &[f64; NJ]) -> [f64; NJ] {
        let f = self.link_frames(q);
        std::array::from_fn(|i| {
            let a = f[i].rotation * self.joints[i].axis;
            let o = f[i].origin;
            let moment: Vector3<f64> = (i..NJ)
                .map(|k| {
                    (f[k].point(&self.joints[k].com) - o)
                        .cross(&(self.gravity * self.joints[k].mass))
                })
                .sum();
            -a.dot(&moment)
        })
    }
}
