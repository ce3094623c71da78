//! Environments: a spring-damper plate on a compliant mount, touched by the tool-tip sphere.
//!
//! The contact is an explicit penalty model between the tool sphere (centre `c`, radius `r`,
//! from the URDF) and a plane (surface point `p₀`, unit normal `n` pointing out of the
//! material, toward the arm). The plate is a mass `m_p` that moves along `n` by `u` (m,
//! negative when pushed in), held by the mount spring-damper `K_m, D_m`:
//!
//! - penetration `δ = r − (c − p₀)·n + u`, its rate `δ̇ = −ċ·n + u̇`;
//! - elastic indentation `e = δ − y` (`y`: permanent, yielded depth, m);
//! - contact force on the tip `F n` with `F = max(0, K_c e + D_c δ̇)` while `e > 0`, else 0
//!   (unilateral: it never pulls);
//! - crushable material (`yield_force = Some(F_y)`): when `K_c e > F_y + K_h y` the material
//!   yields, `y ← (K_c δ − F_y) / (K_c + K_h)` (linear hardening `K_h`); `y` never decreases,
//!   so after unloading the surface does not spring back fully;
//! - plate: `m_p ü = −K_m u − D_m u̇ − F`.
//!
//! Statically the tip sees `K_c` and `K_m` in series (`K = K_c K_m / (K_c + K_m)`), the way a
//! real "concrete" contact is stiff only up to the compliance of the tool, the block's
//! support and the structure. At the touching joint that is `K_en = K (n·(a × (c − o)))²`
//! N·m/rad (joint axis `a`, origin `o`), reported by [`EnvironmentConfig::joint_stiffness`].
//!
//! ## Presets and where the plate is
//!
//! By default ([`Placement::paper`]) the plate is where the paper's experiment touches:
//! joint 3 (the elbow pitch, index [`PAPER_JOINT`]) starts at [`PAPER_START_POSE`] and moves
//! in the negative direction (down) at −0.25 rad/s; the sphere touches the plate when the
//! elbow reaches [`PAPER_TOUCH_ANGLE`] = 0.3 − 0.25·3.3 = −0.525 rad, i.e. after 3.3 s. The
//! plate's normal is perpendicular to the lever `c − o`, so the whole contact force acts on
//! the elbow with lever `L = 0.52 m` (forearm 0.40 m + tool 0.12 m); the pushing direction is
//! negative and the contact torque `τ_ext` is negative (the paper's `F_ref = −20 N·m`). The
//! elbow was chosen over the shoulder because it is the joint whose motion presses the tool
//! onto a surface in front of the arm while the shoulder holds the gravity load.
//!
//! | preset | K_c N/m | D_c N·s/m | m_p kg | K_m N/m | D_m N·s/m | yield | K series N/m | K_en N·m/rad |
//! |---|---|---|---|---|---|---|---|---|
//! | concrete | 5e5 | 300 | 5 | 3e5 | 800 | – | 1.875e5 | 5.07e4 |
//! | styrofoam | 4e3 | 40 | 0.5 | 2e5 | 400 | – | 3.92e3 | 1.06e3 |
//! | cardboard | 5e3 | 30 | 0.3 | 2e5 | 300 | 25 N, K_h 3e3 N/m | 4.88e3 (elastic) | 1.32e3 (yielding: 5.0e2) |
//!
//! Sources of the numbers: concrete — a steel probe on a concrete block is locally ~1e7 N/m
//! and more, but the tool flange, the probe and the block's support bring the series
//! stiffness down to the 1e5–1e6 N/m range (`K_c` stands for tool + surface, `K_m` for the
//! support); styrofoam — indentation of a 10 mm ball into expanded polystyrene (E ≈ 3–5 MPa)
//! a few mm deep, ~4e3 N/m, lossy; cardboard — a corrugated box face is a few kN/m until
//! the flutes buckle at a few tens of N (25 N), then it crushes with a low hardening slope.
//! `none`: free space, no plate.

use nalgebra::Vector3;

use crate::error::{non_negative, positive, SimError};
use crate::model::{ArmModel, NJ};

/// Index of the joint that touches in the paper's experiment (joint3, the elbow pitch).
pub const PAPER_JOINT: usize = 2;
/// Start pose of the paper's experiment, link angles (rad).
pub const PAPER_START_POSE: [f64; NJ] = [0.0, 0.0, 0.3];
/// Approach speed of the touching joint, rad/s (load side).
pub const PAPER_SPEED: f64 = -0.25;
/// Time from the start pose to the touch at [`PAPER_SPEED`], s.
pub const PAPER_TOUCH_TIME: f64 = 3.3;
/// Elbow angle at which the sphere touches the undeformed plate, rad:
/// `0.3 + PAPER_SPEED · PAPER_TOUCH_TIME`.
pub const PAPER_TOUCH_ANGLE: f64 = 0.3 + PAPER_SPEED * PAPER_TOUCH_TIME;

/// Mount-to-contact stiffness ratio of [`SurfaceParams::for_joint_stiffness`].
pub const GRID_MOUNT_RATIO: f64 = 100.0;
/// Contact damping ratio of [`SurfaceParams::for_joint_stiffness`], relative to the link
/// inertia: `D_en = 2 ζ sqrt(K_en J_L)` in joint space.
pub const GRID_DAMPING_RATIO: f64 = 0.05;
/// Plate frequency over contact frequency of [`SurfaceParams::for_joint_stiffness`].
pub const GRID_PLATE_FREQUENCY_RATIO: f64 = 5.0;

/// Largest `ω_c dt` of the physics step [`contact_physics_dt`] picks: half the 0.12 at which
/// the default step serves the concrete preset (`ω_c = sqrt(K_en / J_L)`).
pub const CONTACT_STEP: f64 = 0.06;

/// The physics step for a surface of joint-space stiffness `k_en` (N·m/rad) at the touching
/// joint of `model`: `control_dt / n` with the smallest whole `n >= 2` such that
/// `sqrt(k_en / J_L) control_dt / n <= CONTACT_STEP` (`J_L` at the touch pose), s.
pub fn contact_physics_dt(model: &ArmModel, k_en: f64, control_dt: f64) -> f64 {
    let mut pose = PAPER_START_POSE;
    pose[PAPER_JOINT] = PAPER_TOUCH_ANGLE;
    let w = (k_en / model.axis_inertia(PAPER_JOINT, &pose)).sqrt();
    let n = (w * control_dt / CONTACT_STEP).ceil().max(2.0);
    control_dt / n
}

/// Mechanical parameters of a plate and its contact. SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceParams {
    /// `K_c`: contact stiffness (tool + surface), N/m.
    pub contact_stiffness: f64,
    /// `D_c`: contact damping, N·s/m (acts only while in contact, never pulls).
    pub contact_damping: f64,
    /// `m_p`: plate mass, kg.
    pub plate_mass: f64,
    /// `K_m`: mount stiffness, N/m.
    pub mount_stiffness: f64,
    /// `D_m`: mount damping, N·s/m.
    pub mount_damping: f64,
    /// `F_y`: contact force at which the material starts to crush, N (`None`: elastic).
    pub yield_force: Option<f64>,
    /// `K_h`: hardening of the crushing material, N/m (force rise per metre of yielded depth).
    pub hardening_stiffness: f64,
}

impl SurfaceParams {
    /// Stiffness of the elastic contact and the mount in series, N/m.
    pub fn series_stiffness(&self) -> f64 {
        let (kc, km) = (self.contact_stiffness, self.mount_stiffness);
        kc * km / (kc + km)
    }

    /// Stiffness while crushing (contact in series with hardening, then with the mount), N/m;
    /// equal to [`SurfaceParams::series_stiffness`] for an elastic surface.
    pub fn yielding_stiffness(&self) -> f64 {
        match self.yield_force {
            None => self.series_stiffness(),
            Some(_) => {
                let (kc, kh, km) = (
                    self.contact_stiffness,
                    self.hardening_stiffness,
                    self.mount_stiffness,
                );
                1.0 / (1.0 / kc + 1.0 / kh.max(1e-300) + 1.0 / km)
            }
        }
    }

    /// An elastic surface that presents the joint-space stiffness `k_en` (N·m/rad) to the
    /// touching joint of the paper's placement ([`Placement::paper`]) on `model`:
    ///
    /// - a nearly rigid plate: the mount is [`GRID_MOUNT_RATIO`] times stiffer than the
    ///   contact, and the contact spring is raised by `(1 + 1/GRID_MOUNT_RATIO)` so the
    ///   series stiffness is exactly `k_en / L²` (`L` the lever of
    ///   [`EnvironmentConfig::lever`]);
    /// - contact damping `D_c = 2 ζ sqrt(k_en J_L) / L²` with ζ = [`GRID_DAMPING_RATIO`]
    ///   (`J_L`: the link inertia about the joint at the touch pose, [`ArmModel::axis_inertia`]);
    /// - a plate whose own frequency `sqrt((K_c + K_m)/m_p)` is [`GRID_PLATE_FREQUENCY_RATIO`]
    ///   times the contact frequency `sqrt(k_en / J_L)` (about 13 kg on the bundled arm,
    ///   whatever `k_en`), its mount damped at ζ = 0.1.
    ///
    /// Errors if `k_en` is not finite and positive, or the geometry is degenerate.
    pub fn for_joint_stiffness(k_en: f64, model: &ArmModel) -> Result<Self, SimError> {
        positive("SurfaceParams", "k_en", k_en)?;
        let env = EnvironmentConfig::none();
        let joint = PAPER_JOINT;
        let mut pose = PAPER_START_POSE;
        pose[joint] = PAPER_TOUCH_ANGLE;
        let l = env.lever(model, joint, &pose)?;
        let j_l = model.axis_inertia(joint, &pose);
        let k_series = k_en / (l * l);
        let r = GRID_MOUNT_RATIO;
        let k_c = k_series * (1.0 + 1.0 / r);
        let k_m = r * k_c;
        let w_c = (k_en / j_l).sqrt();
        let plate_mass = (k_c + k_m) / (GRID_PLATE_FREQUENCY_RATIO * w_c).powi(2);
        let p = SurfaceParams {
            contact_stiffness: k_c,
            contact_damping: 2.0 * GRID_DAMPING_RATIO * (k_en * j_l).sqrt() / (l * l),
            plate_mass,
            mount_stiffness: k_m,
            mount_damping: 2.0 * 0.1 * (k_m * plate_mass).sqrt(),
            yield_force: None,
            hardening_stiffness: 0.0,
        };
        p.validate()?;
        Ok(p)
    }

    /// Checks every parameter: finite, positive where it must be.
    pub fn validate(&self) -> Result<(), SimError> {
        let f = "EnvironmentConfig";
        positive(f, "contact_stiffness", self.contact_stiffness)?;
        non_negative(f, "contact_damping", self.contact_damping)?;
        positive(f, "plate_mass", self.plate_mass)?;
        positive(f, "mount_stiffness", self.mount_stiffness)?;
        non_negative(f, "mount_damping", self.mount_damping)?;
        if let Some(y) = self.yield_force {
            positive(f, "yield_force", y)?;
        }
        non_negative(f, "hardening_stiffness", self.hardening_stiffness)?;
        Ok(())
    }
}

/// Which surface the tool meets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Surface {
    /// Free space: no plate.
    None,
    /// Stiff: K_en ≈ 5e4 N·m/rad at the elbow (see the module table).
    Concrete,
    /// Soft, elastic: K_en ≈ 1e3 N·m/rad.
    Styrofoam,
    /// Soft and crushable: K_en ≈ 1.3e3 N·m/rad, yields above 25 N.
    Cardboard,
    /// Any parameters.
    Custom(SurfaceParams),
}

impl Surface {
    /// The plate parameters (`None` for free space).
    pub fn params(&self) -> Option<SurfaceParams> {
        match *self {
            Surface::None => None,
            Surface::Concrete => Some(SurfaceParams {
                contact_stiffness: 5e5,
                contact_damping: 300.0,
                plate_mass: 5.0,
                mount_stiffness: 3e5,
                mount_damping: 800.0,
                yield_force: None,
                hardening_stiffness: 0.0,
            }),
            Surface::Styrofoam => Some(SurfaceParams {
                contact_stiffness: 4e3,
                contact_damping: 40.0,
                plate_mass: 0.5,
                mount_stiffness: 2e5,
                mount_damping: 400.0,
                yield_force: None,
                hardening_stiffness: 0.0,
            }),
            Surface::Cardboard => Some(SurfaceParams {
                contact_stiffness: 5e3,
                contact_damping: 30.0,
                plate_mass: 0.3,
                mount_stiffness: 2e5,
                mount_damping: 300.0,
                yield_force: Some(25.0),
                hardening_stiffness: 3e3,
            }),
            Surface::Custom(p) => Some(p),
        }
    }
}

/// Where the plate is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Placement {
    /// The plate the tool sphere just touches when the arm is at `pose` (rad), with its normal
    /// along `a × (c − o)` of joint `joint` (facing a tip that arrives moving in that joint's
    /// negative direction).
    Touch {
        /// Index of the touching joint (0-based).
        joint: usize,
        /// Link angles at the first touch, rad.
        pose: [f64; NJ],
    },
    /// An explicit plane: a point on the undeformed surface (m, world) and the outward normal
    /// (toward the arm; normalised on use).
    Plane {
        /// Point on the surface, m.
        point: [f64; 3],
        /// Outward normal.
        normal: [f64; 3],
    },
}

impl Placement {
    /// The paper's touch: elbow at [`PAPER_TOUCH_ANGLE`], the other joints at
    /// [`PAPER_START_POSE`].
    pub fn paper() -> Self {
        let mut pose = PAPER_START_POSE;
        pose[PAPER_JOINT] = PAPER_TOUCH_ANGLE;
        Placement::Touch {
            joint: PAPER_JOINT,
            pose,
        }
    }
}

/// An environment: a surface and where it is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvironmentConfig {
    /// The material.
    pub surface: Surface,
    /// The plate's position.
    pub placement: Placement,
}

impl EnvironmentConfig {
    /// Free space.
    pub fn none() -> Self {
        Self::new(Surface::None)
    }
    /// The concrete preset at the paper's place.
    pub fn concrete() -> Self {
        Self::new(Surface::Concrete)
    }
    /// The styrofoam preset at the paper's place.
    pub fn styrofoam() -> Self {
        Self::new(Surface::Styrofoam)
    }
    /// The cardboard preset at the paper's place.
    pub fn cardboard() -> Self {
        Self::new(Surface::Cardboard)
    }
    /// Custom parameters at the paper's place.
    pub fn custom(p: SurfaceParams) -> Self {
        Self::new(Surface::Custom(p))
    }
    /// A surface at the paper's place ([`Placement::paper`]).
    pub fn new(surface: Surface) -> Self {
        EnvironmentConfig {
            surface,
            placement: Placement::paper(),
        }
    }

    /// The undeformed plane (point on it, m; unit outward normal) for this arm.
    pub fn plane(&self, model: &ArmModel) -> Result<(Vector3<f64>, Vector3<f64>), SimError> {
        let f = "EnvironmentConfig";
        match self.placement {
            Placement::Touch { joint, pose } => {
                if joint >= NJ {
                    return Err(SimError::bad(
                        f,
                        "placement.joint",
                        format!("{joint} >= {NJ}"),
                    ));
                }
                if pose.iter().any(|q| !q.is_finite()) {
                    return Err(SimError::bad(f, "placement.pose", "not finite"));
                }
                let fr = model.link_frames(&pose);
                let c = fr[NJ - 1].point(&model.tool.center);
                let a = fr[joint].rotation * model.joints[joint].axis;
                let t = a.cross(&(c - fr[joint].origin));
                if t.norm() < 1e-6 {
                    return Err(SimError::bad(
                        f,
                        "placement",
                        "the tip is on the joint axis",
                    ));
                }
                let n = t.normalize();
                Ok((c - model.tool.radius * n, n))
            }
            Placement::Plane { point, normal } => {
                let n = Vector3::from(normal);
                if !(n.norm().is_finite() && n.norm() > 1e-9)
                    || point.iter().any(|v| !v.is_finite())
                {
                    return Err(SimError::bad(f, "placement", "bad point or normal"));
                }
                Ok((Vector3::from(point), n.normalize()))
            }
        }
    }

    /// `K_en`: the static joint-space stiffness (N·m/rad) the elastic surface presents to
    /// joint `joint` at pose `q`: `K (n·(a × (c − o)))²` with `K` the series stiffness.
    /// `None` for free space.
    pub fn joint_stiffness(
        &self,
        model: &ArmModel,
        joint: usize,
        q: &[f64; NJ],
    ) -> Result<Option<f64>, SimError> {
        let Some(p) = self.surface.params() else {
            return Ok(None);
        };
        let l = self.lever(model, joint, q)?;
        Ok(Some(p.series_stiffness() * l * l))
    }

    /// `L = n·(a × (c − o))`: the lever of the plate normal about joint `joint`'s axis at
    /// pose `q`, m (the tip moves `L` m along the normal per rad of the joint).
    pub fn lever(&self, model: &ArmModel, joint: usize, q: &[f64; NJ]) -> Result<f64, SimError> {
        if joint >= NJ {
            return Err(SimError::bad(
                "EnvironmentConfig",
                "joint",
                format!("{joint} >= {NJ}"),
            ));
        }
        let (_, n) = self.plane(model)?;
        let fr = model.link_frames(q);
        let c = fr[NJ - 1].point(&model.tool.center);
        let a = fr[joint].rotation * model.joints[joint].axis;
        Ok(n.dot(&a.cross(&(c - fr[joint].origin))))
    }

    /// `K_en` at the touching joint and the touch pose of a [`Placement::Touch`], N·m/rad.
    pub fn touch_stiffness(&self, model: &ArmModel) -> Result<Option<f64>, SimError> {
        match self.placement {
            Placement::Touch { joint, pose } => self.joint_stiffness(model, joint, &pose),
            Placement::Plane { .. } => Err(SimError::bad(
                "EnvironmentConfig",
                "placement",
                "touch_stiffness needs a Touch placement; use joint_stiffness",
            )),
        }
    }
}

/// One contact evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactState {
    /// Force on the tool tip, N, world frame (along the plate normal, never pulling).
    pub force: Vector3<f64>,
    /// Penetration of the sphere below the (moving) plate surface, m (negative: apart).
    pub penetration: f64,
    /// Plate displacement along its normal, m (negative: pushed in).
    pub plate_deflection: f64,
    /// Permanent yielded depth, m.
    pub yielded: f64,
}

/// A plate's state.
#[derive(Clone, Debug, PartialEq)]
pub struct Plate {
    /// Its mechanics.
    pub params: SurfaceParams,
    /// A point on the undeformed surface at rest, m.
    pub point: Vector3<f64>,
    /// Unit outward normal.
    pub normal: Vector3<f64>,
    /// Displacement along the normal, m.
    pub u: f64,
    /// Its rate, m/s.
    pub u_dot: f64,
    /// Yielded depth, m.
    pub yielded: f64,
}

impl Plate {
    /// A plate at rest, from a configuration (`None` for free space).
    pub fn from_config(
        cfg: &EnvironmentConfig,
        model: &ArmModel,
    ) -> Result<Option<Self>, SimError> {
        let Some(p) = cfg.surface.params() else {
            return Ok(None);
        };
        p.validate()?;
        let (point, normal) = cfg.plane(model)?;
        Ok(Some(Plate {
            params: p,
            point,
            normal,
            u: 0.0,
            u_dot: 0.0,
            yielded: 0.0,
        }))
    }

    /// Back to rest, undeformed.
    pub fn reset(&mut self) {
        self.u = 0.0;
        self.u_dot = 0.0;
        self.yielded = 0.0;
    }

    /// Contact force magnitude (N, ≥ 0) for a penetration `delta` (m) and its rate
    /// `delta_dot` (m/s); updates the yielded depth when `commit`.
    fn normal_force(&mut self, delta: f64, delta_dot: f64, commit: bool) -> f64 {
        let p = &self.params;
        let mut y = self.yielded;
        let mut e = delta - y;
        if e <= 0.0 {
            return 0.0;
        }
        if let Some(fy) = p.yield_force {
            if p.contact_stiffness * e > fy + p.hardening_stiffness * y {
                y = (p.contact_stiffness * delta - fy)
                    / (p.contact_stiffness + p.hardening_stiffness);
                e = delta - y;
            }
        }
        if commit {
            self.yielded = y;
        }
        (p.contact_stiffness * e + p.contact_damping * delta_dot).max(0.0)
    }

    /// One explicit step of `dt` (s) for a tip sphere at centre `c` (m) moving at `v` (m/s),
    /// radius `r` (m): evaluates the contact with the current states, then advances the
    /// plate (semi-implicit Euler). Returns the contact (force on the tip) used for the step.
    pub fn step(&mut self, c: &Vector3<f64>, v: &Vector3<f64>, r: f64, dt: f64) -> ContactState {
        let n = self.normal;
        let delta = r - (c - self.point).dot(&n) + self.u;
        let delta_dot = -v.dot(&n) + self.u_dot;
        let f = self.normal_force(delta, delta_dot, true);
        let out = ContactState {
            force: f * n,
            penetration: delta,
            plate_deflection: self.u,
            yielded: self.yielded,
        };
        let p = &self.params;
        let acc = (-p.mount_stiffness * self.u - p.mount_damping * self.u_dot - f) / p.plate_mass;
        self.u_dot += dt * acc;
        self.u += dt * self.u_dot;
        out
    }

    /// Static state under a constant normal force `force` (N) pressed on a fresh plate:
    /// `(plate deflection u, elastic indentation e, yielded depth y)`, m, from the springs.
    pub fn static_response(&self, force: f64) -> (f64, f64, f64) {
        let p = &self.params;
        let u = -force / p.mount_stiffness;
        let y = match p.yield_force {
            Some(fy) if force > fy => (force - fy) / p.hardening_stiffness.max(1e-300),
            _ => 0.0,
        };
        (u, force / p.contact_stiffness, y)
    }
}
