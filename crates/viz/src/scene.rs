//! The 3D scene of a run, for Foxglove's 3D panel: the URDF's joint tree posed at the
//! simulated link angles (`/tf`, `foxglove.FrameTransforms`) and the plate with the contact
//! force (`/scene`, `foxglove.SceneUpdate`), as the `foxglove` crate's typed (protobuf)
//! messages.
//!
//! `/tf` is what `robot_state_publisher` publishes in ROS: one transform per URDF joint,
//! parent link → child link, `Trans(xyz) · Rpy(rpy) · Rot(axis, q)` with `q` the true link
//! angle of a revolute joint (0 for a fixed joint); forward kinematics of the URDF, no
//! physics. The world frame is the URDF's root link (the simulator's base frame).
//!
//! `/scene` holds two entities in the root frame: `plate`, a box whose top face is the
//! plate's surface, moved along its normal by the plate deflection (grey-blue while apart,
//! red in contact), and `contact_force`, an arrow of the contact force on the tool tip
//! (along the plate normal, [`ARROW_M_PER_N`] long per newton, tail at the contact point;
//! no arrow without contact). A run without a plate (`--env none`) has no entities.

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, FrameTransform, FrameTransforms, Pose, Quaternion,
    SceneEntity, SceneUpdate, Timestamp, Vector3 as FgVector3,
};
use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use softtouch_sim::model::rpy_matrix;
use softtouch_sim::{ArmModel, Record, ScenarioConfig, NJ};

use crate::Error;

/// Length of the contact-force arrow per newton of contact force, m/N (2 mm/N: the
/// 38 N of a −20 N·m force reference on the 0.52 m lever is a 7.7 cm arrow).
pub const ARROW_M_PER_N: f64 = 0.002;
/// Edge of the square plate drawn, m.
pub const PLATE_SIZE_M: f64 = 0.30;
/// Thickness of the plate drawn, m.
pub const PLATE_THICKNESS_M: f64 = 0.04;

/// One URDF joint as `/tf` poses it.
#[derive(Clone, Debug)]
struct TreeJoint {
    parent: String,
    child: String,
    /// Origin translation in the parent frame, m.
    xyz: Vector3<f64>,
    /// Origin rotation `Rpy(rpy)`.
    rotation: Matrix3<f64>,
    /// Unit axis in the joint frame.
    axis: Unit<Vector3<f64>>,
    /// Index into the link angles of a revolute joint; `None` for a fixed joint.
    angle: Option<usize>,
}

/// The URDF's joint tree of the simulated arm, for `/tf`.
#[derive(Clone, Debug)]
pub struct RobotTree {
    joints: Vec<TreeJoint>,
    /// The root link: the world (base) frame.
    pub root: String,
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn fg_vec(v: &Vector3<f64>) -> FgVector3 {
    FgVector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn fg_quat(r: &Matrix3<f64>) -> Quaternion {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

/// The rotation taking the unit vector `from` onto the unit vector `to` (a half turn about
/// an axis perpendicular to `from` when they are opposite).
fn rotation_between(from: &Vector3<f64>, to: &Vector3<f64>) -> Matrix3<f64> {
    Rotation3::rotation_between(from, to)
        .unwrap_or_else(|| {
            let perp = if from.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            let axis = Unit::new_normalize(from.cross(&perp));
            Rotation3::from_axis_angle(&axis, std::f64::consts::PI)
        })
        .into_inner()
}

fn stamp(t: f64) -> Timestamp {
    let ns = (t * 1e9).round().max(0.0) as u64;
    Timestamp::new(
        (ns / 1_000_000_000).min(u32::MAX as u64) as u32,
        (ns % 1_000_000_000) as u32,
    )
}

impl RobotTree {
    /// The joint tree of `model`'s URDF ([`ArmModel::urdf`]); its revolute joints are
    /// `model`'s joints by name.
    pub fn new(model: &ArmModel) -> Result<Self, Error> {
        let robot = urdf_rs::read_from_string(&model.urdf)
            .map_err(|e| Error::Model(format!("cannot read the arm's URDF for /tf: {e}")))?;
        let mut joints = Vec::with_capacity(robot.joints.len());
        for j in &robot.joints {
            let angle = match j.joint_type {
                urdf_rs::JointType::Fixed => None,
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => Some(
                    model
                        .joints
                        .iter()
                        .position(|m| m.name == j.name)
                        .ok_or_else(|| {
                            Error::Model(format!(
                                "URDF joint {} is not a joint of the model",
                                j.name
                            ))
                        })?,
                ),
                ref t => {
                    return Err(Error::Model(format!(
                        "URDF joint {} of type {t:?}: /tf poses revolute and fixed joints only",
                        j.name
                    )))
                }
            };
            let axis = Unit::try_new(v3(&j.axis.xyz), 1e-12)
                .ok_or_else(|| Error::Model(format!("URDF joint {} has a zero axis", j.name)))?;
            joints.push(TreeJoint {
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                xyz: v3(&j.origin.xyz),
                rotation: rpy_matrix(*j.origin.rpy),
                axis,
                angle,
            });
        }
        let root = robot
            .links
            .iter()
            .map(|l| &l.name)
            .find(|n| !joints.iter().any(|j| &j.child == *n))
            .cloned()
            .ok_or_else(|| Error::Model("the arm's URDF has no root link".into()))?;
        Ok(RobotTree { joints, root })
    }

    /// `/tf` at link angles `q` (rad) and time `t` (s): one transform per URDF joint.
    pub fn transforms(&self, q: &[f64; NJ], t: f64) -> FrameTransforms {
        let ts = stamp(t);
        FrameTransforms {
            transforms: self
                .joints
                .iter()
                .map(|j| {
                    let r = match j.angle {
                        Some(i) => {
                            j.rotation * Rotation3::from_axis_angle(&j.axis, q[i]).into_inner()
                        }
                        None => j.rotation,
                    };
                    FrameTransform {
                        timestamp: Some(ts),
                        parent_frame_id: j.parent.clone(),
                        child_frame_id: j.child.clone(),
                        translation: Some(fg_vec(&j.xyz)),
                        rotation: Some(fg_quat(&r)),
                    }
                })
                .collect(),
        }
    }
}

/// The plate and the contact force of a run, for `/scene`.
#[derive(Clone, Debug)]
pub struct PlateScene {
    frame: String,
    /// Undeformed surface point (m) and unit outward normal; `None` without a plate.
    plane: Option<(Vector3<f64>, Vector3<f64>)>,
    /// The simulated arm, for the tool-tip position.
    model: ArmModel,
}

impl PlateScene {
    /// The scene of `cfg`'s environment on `model`, in the frame `frame` (the root link).
    pub fn new(model: &ArmModel, cfg: &ScenarioConfig, frame: &str) -> Result<Self, Error> {
        let env = cfg.environment();
        let plane = match env.surface.params() {
            Some(_) => Some(env.plane(model).map_err(|e| Error::Model(e.to_string()))?),
            None => None,
        };
        Ok(PlateScene {
            frame: frame.to_string(),
            plane,
            model: model.clone(),
        })
    }

    /// `/scene` for record `r`.
    pub fn update(&self, r: &Record) -> SceneUpdate {
        let Some((point, n)) = self.plane else {
            return SceneUpdate::default();
        };
        let ts = stamp(r.t);
        let contact = r.contact_force > 0.0;
        let entity = |id: &str| SceneEntity {
            timestamp: Some(ts),
            frame_id: self.frame.clone(),
            id: id.to_string(),
            ..SceneEntity::default()
        };
        let surface = point + r.plate_deflection * n;
        let centre = surface - 0.5 * PLATE_THICKNESS_M * n;
        let color = if contact {
            Color {
                r: 0.90,
                g: 0.20,
                b: 0.15,
                a: 0.85,
            }
        } else {
            Color {
                r: 0.45,
                g: 0.55,
                b: 0.75,
                a: 0.70,
            }
        };
        let mut plate = entity("plate");
        plate.cubes.push(CubePrimitive {
            pose: Some(Pose {
                position: Some(fg_vec(&centre)),
                orientation: Some(fg_quat(&rotation_between(&Vector3::z(), &n))),
            }),
            size: Some(FgVector3 {
                x: PLATE_SIZE_M,
                y: PLATE_SIZE_M,
                z: PLATE_THICKNESS_M,
            }),
            color: Some(color),
        });
        let mut force = entity("contact_force");
        if contact {
            let tip = self.model.tip_position(&r.link_angle);
            let at = tip - self.model.tool.radius * n;
            let len = ARROW_M_PER_N * r.contact_force;
            let head = (0.3 * len).min(0.03);
            force.arrows.push(ArrowPrimitive {
                pose: Some(Pose {
                    position: Some(fg_vec(&at)),
                    orientation: Some(fg_quat(&rotation_between(&Vector3::x(), &n))),
                }),
                shaft_length: len - head,
                shaft_diameter: 0.008,
                head_length: head,
                head_diameter: 0.02,
                color: Some(Color {
                    r: 1.0,
                    g: 0.85,
                    b: 0.1,
                    a: 1.0,
                }),
            });
        }
        SceneUpdate {
            deletions: Vec::new(),
            entities: vec![plate, force],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `/tf` composed from the root reproduces the simulator's link frames
    /// ([`ArmModel::link_frames`]) and the tool tip.
    #[test]
    fn tf_chain_matches_the_models_forward_kinematics() {
        let model = ArmModel::bundled();
        let tree = RobotTree::new(&model).unwrap();
        assert_eq!(tree.root, "base_link");
        let q = [0.3, -0.7, 1.1];
        let tf = tree.transforms(&q, 1.5);
        assert_eq!(tf.transforms.len(), 5);
        let mut pose = std::collections::HashMap::new();
        pose.insert(tree.root.clone(), (Matrix3::identity(), Vector3::zeros()));
        for t in &tf.transforms {
            let (rp, op) = pose[&t.parent_frame_id];
            let tr = t.translation.as_ref().unwrap();
            let qr = t.rotation.as_ref().unwrap();
            let r =
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qr.w, qr.x, qr.y, qr.z))
                    .to_rotation_matrix()
                    .into_inner();
            pose.insert(
                t.child_frame_id.clone(),
                (rp * r, op + rp * Vector3::new(tr.x, tr.y, tr.z)),
            );
            assert_eq!(t.timestamp.unwrap().total_nanos(), 1_500_000_000);
        }
        let frames = model.link_frames(&q);
        for (i, j) in model.joints.iter().enumerate() {
            let (r, o) = pose[&j.link_name];
            assert!((r - frames[i].rotation).norm() < 1e-12, "{}", j.link_name);
            assert!((o - frames[i].origin).norm() < 1e-12, "{}", j.link_name);
        }
        let (r, o) = pose["tool_tip"];
        let _ = r;
        assert!((o - model.tip_position(&q)).norm() < 1e-12);
    }

    /// The plate's top face is the plane the tip touches; the arrow starts at the
    /// contact point and is as long as the force says.
    #[test]
    fn plate_and_force_arrow_sit_at_the_contact() {
        let model = ArmModel::bundled();
        let cfg = ScenarioConfig::default();
        let scene = PlateScene::new(&model, &cfg, "base_link").unwrap();
        let (point, n) = cfg.environment().plane(&model).unwrap();
        let mut link_angle = softtouch_sim::environment::PAPER_START_POSE;
        link_angle[2] = softtouch_sim::environment::PAPER_TOUCH_ANGLE;
        let mut r = Record {
            link_angle,
            ..Record::default()
        };
        let free = scene.update(&r);
        assert_eq!(free.entities.len(), 2);
        assert!(free.entities[1].arrows.is_empty());
        let cube = &free.entities[0].cubes[0];
        let c = cube.pose.as_ref().unwrap().position.as_ref().unwrap();
        let top = Vector3::new(c.x, c.y, c.z) + 0.5 * PLATE_THICKNESS_M * n;
        assert!((top - point).norm() < 1e-12);
        r.contact_force = 40.0;
        let touch = scene.update(&r);
        let arrow = &touch.entities[1].arrows[0];
        assert!((arrow.shaft_length + arrow.head_length - 0.08).abs() < 1e-12);
        let p = arrow.pose.as_ref().unwrap().position.as_ref().unwrap();
        let tip = model.tip_position(&r.link_angle) - model.tool.radius * n;
        assert!((Vector3::new(p.x, p.y, p.z) - tip).norm() < 1e-12);
        assert!(
            (tip - point).norm() < 1e-9,
            "the tip touches the plate at the touch pose"
        );
        assert!(touch.entities[0].cubes[0].color.unwrap().r > 0.8);
    }
}
