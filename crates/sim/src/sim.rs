//! The simulation: links (rapier), rotors, current loops, environment, sensors.
//!
//! One [`Sim::step`] is one control period (`control_dt`, default 1 ms) of
//! `control_dt / physics_dt` physics steps with the current command held. Each physics step:
//!
//! 1. the current loops advance with the held command ([`crate::actuator`]);
//! 2. with the states at the start of the step, the torsion `θ_S = θ_M/R_g − θ_L`, the spring
//!    torque `τ_S = K_S θ_S + D_S (ω_M/R_g − ω_L)`, the link friction `D_L ω_L + F_c tanh(ω_L/ω_s)`
//!    and the contact force are computed;
//! 3. the rotors advance (semi-implicit Euler, motor damping implicit):
//!    `J_M ω̇_M = K_T I − D_M ω_M − τ_S/R_g`, plus the holding brake's clamp once it has
//!    engaged after a fault ([`crate::brake`], implicit too);
//! 4. the joint torques `τ_S − D_L ω_L − f(ω_L)` and the contact force go to rapier, which
//!    advances the links (gravity, inertia coupling; semi-implicit) and the plate advances.
//!
//! The whole is a symplectic-Euler scheme in which the torsional spring is explicit, so the
//! undamped resonance is kept (not numerically damped as rapier's implicit joint springs
//! would).
//!
//! The links advance in rapier by default ([`LinkIntegrator::Rapier`], the reference); as an
//! option ([`LinkIntegrator::Reduced`], [`Sim::with_integrator`]) in joint coordinates with the
//! core's CRBA and RNEA (`reduced`), several times faster per step and checked against
//! rapier in `tests/reduced.rs`.

use nalgebra::Vector3;

use crate::actuator::CurrentLoop;
use crate::arm::{gravity_probe, Arm};
use crate::brake::HoldingBrake;
use crate::environment::{ContactState, EnvironmentConfig, Plate};
use crate::error::SimError;
use crate::model::{ArmModel, NJ};
use crate::reduced::ReducedArm;
use crate::sensor::{SensorModel, SensorOptions, Sensors};

/// Default physics step, s: the coarsest step that passes the convergence test
/// (`tests/physics.rs`, contact torque peak and final value within 2 % at half the step).
pub const DEFAULT_PHYSICS_DT: f64 = 5e-4;

/// Simulation options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    /// Control period, s (default 1e-3: 1 kHz). Must be a whole multiple of `physics_dt`.
    pub control_dt: f64,
    /// Physics step, s (default [`DEFAULT_PHYSICS_DT`]).
    pub physics_dt: f64,
    /// Sensor model.
    pub sensor: SensorOptions,
    /// Seed of the sensor noise generator.
    pub seed: u64,
    /// Initial link angles, rad. The sim starts at rest in static equilibrium: rotor angles
    /// set so that the springs hold the links against gravity, currents at the holding value.
    pub initial_pose: [f64; NJ],
    /// Gravity on (default `true`, the model's gravity vector) or off.
    pub gravity: bool,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            control_dt: 1e-3,
            physics_dt: DEFAULT_PHYSICS_DT,
            sensor: SensorOptions::default(),
            seed: 0,
            initial_pose: crate::environment::PAPER_START_POSE,
            gravity: true,
        }
    }
}

/// The true state after a step (what no controller sees).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundTruth {
    /// Simulated time, s.
    pub time: f64,
    /// `θ_L`: link angles, rad.
    pub link_angle: [f64; NJ],
    /// `ω_L`: link speeds, rad/s.
    pub link_speed: [f64; NJ],
    /// `θ_M`: motor shaft angles, rad (motor side).
    pub motor_angle: [f64; NJ],
    /// `ω_M`: motor shaft speeds, rad/s.
    pub motor_speed: [f64; NJ],
    /// `θ_S = θ_M/R_g − θ_L`: torsion, rad (link side).
    pub torsion: [f64; NJ],
    /// `τ_S = K_S θ_S + D_S dθ_S/dt`: spring torque, N·m (link side).
    pub spring_torque: [f64; NJ],
    /// Actual motor currents, A.
    pub current: [f64; NJ],
    /// Contact force on the tool tip, N, world frame.
    pub contact_force: [f64; 3],
    /// `τ_ext`: contact load torque per joint, N·m: `−Jᵀ F` (negative when the arm pushes
    /// into the surface in a joint's negative direction, the paper's `F_ref = −20 N·m` sign).
    pub contact_torque: [f64; NJ],
    /// Penetration of the tip into the plate, m (negative: apart; 0 with no plate).
    pub penetration: f64,
    /// Plate displacement along its normal, m (negative: pushed in).
    pub plate_deflection: f64,
    /// Permanently crushed depth, m.
    pub yielded_depth: f64,
    /// Contact statistics at the physics rate since the sim was built.
    pub contact_stats: ContactStats,
}

/// What happened to the contact at the physics rate (every physics step, not only at the
/// control samples), accumulated since the sim was built ([`Sim::set_pose`] does not reset
/// it). "In contact" means the penalty contact reports a non-zero force.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactStats {
    /// Running maximum of `|τ_ext|` per joint over every physics step, N·m.
    pub peak_contact_torque: [f64; NJ],
    /// Time of the first physics step with a contact force, s: the time of the state at
    /// which the force was evaluated (at most one physics step after the geometric touch).
    pub first_contact_time: Option<f64>,
    /// Contact-to-no-contact transitions after first contact (a separation of any
    /// duration, even one physics step, counts once).
    pub separations: u32,
    /// Total time without contact force after first contact, s.
    pub separated_time: f64,
}

/// What advances the links (the rigid-body part; rotors, springs, friction, current loops
/// and the plate are the sim's own in both cases).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LinkIntegrator {
    /// rapier3d-f64's reduced-coordinate multibody (`arm`): the default and the
    /// reference.
    #[default]
    Rapier,
    /// The core's CRBA/RNEA in joint coordinates, semi-implicit Euler (`reduced`):
    /// an option, cross-checked against rapier (`tests/reduced.rs`).
    Reduced,
}

/// The links, in one integrator or the other (same interface).
enum Links {
    Rapier(Box<Arm>),
    Reduced(Box<ReducedArm>),
}

impl Links {
    fn state(&self) -> ([f64; NJ], [f64; NJ]) {
        match self {
            Links::Rapier(a) => a.state(),
            Links::Reduced(a) => (a.q(), a.qd()),
        }
    }
    fn set_state(&mut self, q: &[f64; NJ], qd: &[f64; NJ]) {
        match self {
            Links::Rapier(a) => a.set_state(q, qd),
            Links::Reduced(a) => a.set_state(q, qd),
        }
    }
    fn tip_position(&self) -> Vector3<f64> {
        match self {
            Links::Rapier(a) => a.tip_position(),
            Links::Reduced(a) => a.tip_position(),
        }
    }
    fn joint_axes(&self) -> ([Vector3<f64>; NJ], [Vector3<f64>; NJ]) {
        match self {
            Links::Rapier(a) => a.joint_axes(),
            Links::Reduced(a) => a.joint_axes(),
        }
    }
    fn add_tip_force(&mut self, f: &Vector3<f64>, tip: &Vector3<f64>) {
        match self {
            Links::Rapier(a) => a.add_tip_force(f, tip),
            Links::Reduced(a) => a.add_tip_force(f, tip),
        }
    }
    fn add_joint_torques(&mut self, tau: &[f64; NJ]) {
        match self {
            Links::Rapier(a) => a.add_joint_torques(tau),
            Links::Reduced(a) => a.add_joint_torques(tau),
        }
    }
    fn step(&mut self) {
        match self {
            Links::Rapier(a) => a.step(),
            Links::Reduced(a) => a.step(),
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Rotor {
    angle: f64,
    speed: f64,
}

/// A running simulation.
pub struct Sim {
    model: ArmModel,
    opts: SimOptions,
    gravity: Vector3<f64>,
    arm: Links,
    rotors: [Rotor; NJ],
    loops: [CurrentLoop; NJ],
    plate: Option<Plate>,
    sensors: SensorModel,
    substeps: usize,
    time: f64,
    contact: ContactState,
    contact_torque: [f64; NJ],
    stats: ContactStats,
    in_contact: bool,
    brake: HoldingBrake,
}

impl Sim {
    /// Builds a simulation of `model` in environment `env`, the links in rapier.
    pub fn new(
        model: &ArmModel,
        env: EnvironmentConfig,
        opts: SimOptions,
    ) -> Result<Self, SimError> {
        Self::with_integrator(model, env, opts, LinkIntegrator::Rapier)
    }

    /// As [`Sim::new`], the links advanced by `links`.
    pub fn with_integrator(
        model: &ArmModel,
        env: EnvironmentConfig,
        opts: SimOptions,
        links: LinkIntegrator,
    ) -> Result<Self, SimError> {
        let f = "SimOptions";
        crate::error::positive(f, "control_dt", opts.control_dt)?;
        crate::error::positive(f, "physics_dt", opts.physics_dt)?;
        let ratio = opts.control_dt / opts.physics_dt;
        let substeps = ratio.round();
        if substeps < 1.0 || (ratio - substeps).abs() > 1e-6 * ratio {
            return Err(SimError::bad(
                f,
                "physics_dt",
                format!(
                    "control_dt {} must be a whole multiple of physics_dt {}",
                    opts.control_dt, opts.physics_dt
                ),
            ));
        }
        if !(opts.sensor.current_noise_rms.is_finite() && opts.sensor.current_noise_rms >= 0.0) {
            return Err(SimError::bad(
                f,
                "sensor.current_noise_rms",
                "must be finite and >= 0",
            ));
        }
        for (i, q) in opts.initial_pose.iter().enumerate() {
            crate::error::finite(f, &format!("initial_pose[{i}]"), *q)?;
        }
        let gravity = if opts.gravity {
            model.gravity
        } else {
            Vector3::zeros()
        };
        let plate = Plate::from_config(&env, model)?;
        if let Some(p) = &plate {
            // The plate is integrated explicitly: its own frequency must be resolved.
            let sp = &p.params;
            let w = ((sp.contact_stiffness + sp.mount_stiffness) / sp.plate_mass).sqrt();
            if w * opts.physics_dt > 1.0 {
                return Err(SimError::bad(
                    f,
                    "physics_dt",
                    format!(
                        "{} s is too coarse for this surface (plate frequency {w:.0} rad/s): use at most {:.1e} s",
                        opts.physics_dt,
                        1.0 / w
                    ),
                ));
            }
        }
        let (dt, q0) = (opts.physics_dt, &opts.initial_pose);
        let arm = match links {
            LinkIntegrator::Rapier => Links::Rapier(Box::new(Arm::new(model, dt, gravity, q0))),
            LinkIntegrator::Reduced => {
                Links::Reduced(Box::new(ReducedArm::new(model, dt, gravity, q0)?))
            }
        };
        let loops = std::array::from_fn(|i| {
            let d = &model.joints[i].drive;
            CurrentLoop::new(d.current_bandwidth, d.current_limit, 0.0)
        });
        let mut sim = Sim {
            model: model.clone(),
            opts,
            gravity,
            arm,
            rotors: [Rotor {
                angle: 0.0,
                speed: 0.0,
            }; NJ],
            loops,
            plate,
            sensors: SensorModel::new(opts.sensor, opts.seed),
            substeps: substeps as usize,
            time: 0.0,
            contact: ContactState::default(),
            contact_torque: [0.0; NJ],
            stats: ContactStats::default(),
            in_contact: false,
            brake: HoldingBrake::default(),
        };
        sim.set_pose(&opts.initial_pose);
        Ok(sim)
    }

    /// Puts the arm at rest in static equilibrium at link angles `q` (rad): rotor angles
    /// `θ_M = R_g (q + c(q)/K_S)`, currents at the holding value `c(q)/(R_g K_T)` (clamped
    /// to the limit), plate undeformed and at rest. Time and the sensor stream continue.
    pub fn set_pose(&mut self, q: &[f64; NJ]) {
        let c = self.gravity_load(q);
        self.arm.set_state(q, &[0.0; NJ]);
        for i in 0..NJ {
            let d = &self.model.joints[i].drive;
            self.rotors[i] = Rotor {
                angle: d.gear_ratio * (q[i] + c[i] / d.stiffness),
                speed: 0.0,
            };
            self.loops[i].current = (c[i] / (d.gear_ratio * d.torque_constant))
                .clamp(-d.current_limit, d.current_limit);
        }
        if let Some(p) = &mut self.plate {
            p.reset();
        }
        self.contact = ContactState::default();
        self.contact_torque = [0.0; NJ];
        let (m, i) = (self.motor_angles(), self.currents());
        self.sensors.prime(&m, &i);
    }

    /// `c(q)`, N·m: probed on a rapier multibody ([`gravity_probe`]) for the rapier links,
    /// the core's RNEA for the reduced ones (each the exact rest of its own integrator).
    fn gravity_load(&self, q: &[f64; NJ]) -> [f64; NJ] {
        match &self.arm {
            Links::Rapier(_) => gravity_probe(&self.model, self.gravity, q),
            Links::Reduced(a) => a.gravity_load(q),
        }
    }

    /// Which integrator advances the links.
    pub fn integrator(&self) -> LinkIntegrator {
        match self.arm {
            Links::Rapier(_) => LinkIntegrator::Rapier,
            Links::Reduced(_) => LinkIntegrator::Reduced,
        }
    }

    fn motor_angles(&self) -> [f64; NJ] {
        std::array::from_fn(|i| self.rotors[i].angle)
    }
    fn currents(&self) -> [f64; NJ] {
        std::array::from_fn(|i| self.loops[i].current)
    }

    /// The holding currents at the present link angles (A): what keeps the arm still
    /// against gravity: `c(q) / (R_g K_T)` with `c(q)` probed on the rapier multibody
    /// (motor damping does not act at rest).
    pub fn holding_current(&self) -> [f64; NJ] {
        let q = self.arm.state().0;
        let c = self.gravity_load(&q);
        std::array::from_fn(|i| {
            let d = &self.model.joints[i].drive;
            c[i] / (d.gear_ratio * d.torque_constant)
        })
    }

    /// Sets the holding brakes' parameters ([`HoldingBrake`]; default: enabled, 20 ms).
    pub fn set_holding_brake(&mut self, brake: HoldingBrake) {
        self.brake = brake;
    }

    /// The holding brakes (state: dropped, engaged).
    pub fn holding_brake(&self) -> &HoldingBrake {
        &self.brake
    }

    /// Drops the holding brakes now (a controller fault): they clamp the rotors
    /// [`HoldingBrake::engage_delay`] later.
    pub fn drop_holding_brake(&mut self) {
        self.brake.drop_at(self.time);
    }

    /// The model being simulated.
    pub fn model(&self) -> &ArmModel {
        &self.model
    }

    /// The options the sim was built with.
    pub fn options(&self) -> &SimOptions {
        &self.opts
    }

    /// The plate (`None` in free space).
    pub fn plate(&self) -> Option<&Plate> {
        self.plate.as_ref()
    }

    /// Advances one control period with the current commands `current_command` (A, held;
    /// saturated by the current loops) and returns the measurements due now (delayed by
    /// [`SensorOptions::delay_samples`] periods).
    pub fn step(&mut self, current_command: [f64; NJ]) -> Sensors {
        self.step_observed(current_command, |_, _| {})
    }

    /// As [`Sim::step`], calling `each(t, τ_ext)` after every physics step: `t` the time of
    /// the state the contact was evaluated at (s, as [`ContactStats::first_contact_time`]),
    /// `τ_ext` the contact torques applied during the step (N·m, [`GroundTruth::contact_torque`]).
    pub fn step_observed(
        &mut self,
        current_command: [f64; NJ],
        mut each: impl FnMut(f64, &[f64; NJ]),
    ) -> Sensors {
        let dt = self.opts.physics_dt;
        for _ in 0..self.substeps {
            let t = self.time;
            self.physics_step(&current_command, dt);
            each(t, &self.contact_torque);
        }
        let (m, i) = (self.motor_angles(), self.currents());
        self.sensors.measure(&m, &i)
    }

    fn physics_step(&mut self, cmd: &[f64; NJ], dt: f64) {
        let (q, qd) = self.arm.state();
        let mut link_tau = [0.0; NJ];
        self.brake.update(self.time, self.motor_angles());
        for i in 0..NJ {
            let j = &self.model.joints[i];
            let d = &j.drive;
            let current = self.loops[i].step(cmd[i], dt);
            let r = &mut self.rotors[i];
            let tau_s = d.stiffness * (r.angle / d.gear_ratio - q[i])
                + d.torsion_damping * (r.speed / d.gear_ratio - qd[i]);
            let friction =
                j.damping * qd[i] + j.friction * (qd[i] / self.model.coulomb_speed).tanh();
            link_tau[i] = tau_s - friction;
            let jm = d.rotor_inertia;
            r.speed = self.brake.rotor_step(
                i,
                (r.angle, r.speed),
                jm,
                d.motor_damping,
                d.torque_constant * current - tau_s / d.gear_ratio,
                dt,
            );
            r.angle += dt * r.speed;
        }
        if let Some(plate) = &mut self.plate {
            // Tip position, joint origins and axes once per step, for the tip velocity
            // (`Σ q̇_i a_i × (c − o_i)`), the contact torque and the force's point.
            let c = self.arm.tip_position();
            let (o, a) = self.arm.joint_axes();
            let v: Vector3<f64> = (0..NJ).map(|i| qd[i] * a[i].cross(&(c - o[i]))).sum();
            let cs = plate.step(&c, &v, self.model.tool.radius, dt);
            self.contact_torque = std::array::from_fn(|i| -a[i].dot(&(c - o[i]).cross(&cs.force)));
            if cs.force != Vector3::zeros() {
                self.arm.add_tip_force(&cs.force, &c);
            }
            self.contact = cs;
        }
        self.track_contact(dt);
        self.arm.add_joint_torques(&link_tau);
        self.arm.step();
        self.time += dt;
    }

    /// Updates [`ContactStats`] with the contact of the physics step starting at `self.time`
    /// (a removed surface or free space is no contact).
    fn track_contact(&mut self, dt: f64) {
        let in_contact = self.plate.is_some() && self.contact.force != Vector3::zeros();
        let st = &mut self.stats;
        for (p, c) in st.peak_contact_torque.iter_mut().zip(&self.contact_torque) {
            *p = p.max(c.abs());
        }
        if in_contact {
            st.first_contact_time.get_or_insert(self.time);
        } else if st.first_contact_time.is_some() {
            if self.in_contact {
                st.separations += 1;
            }
            st.separated_time += dt;
        }
        self.in_contact = in_contact;
    }

    /// The contact statistics so far (also in [`GroundTruth::contact_stats`]).
    pub fn contact_stats(&self) -> &ContactStats {
        &self.stats
    }

    /// The true state at the end of the last step (contact quantities are those applied
    /// during the last physics step).
    pub fn truth(&self) -> GroundTruth {
        let (q, qd) = self.arm.state();
        let mut t = GroundTruth {
            time: self.time,
            link_angle: q,
            link_speed: qd,
            motor_angle: self.motor_angles(),
            motor_speed: std::array::from_fn(|i| self.rotors[i].speed),
            torsion: [0.0; NJ],
            spring_torque: [0.0; NJ],
            current: self.currents(),
            contact_force: [
                self.contact.force.x,
                self.contact.force.y,
                self.contact.force.z,
            ],
            contact_torque: self.contact_torque,
            penetration: self.contact.penetration,
            plate_deflection: self.plate.as_ref().map_or(0.0, |p| p.u),
            yielded_depth: self.plate.as_ref().map_or(0.0, |p| p.yielded),
            contact_stats: self.stats,
        };
        for i in 0..NJ {
            let d = &self.model.joints[i].drive;
            let r = self.rotors[i];
            t.torsion[i] = r.angle / d.gear_ratio - q[i];
            t.spring_torque[i] =
                d.stiffness * t.torsion[i] + d.torsion_damping * (r.speed / d.gear_ratio - qd[i]);
        }
        t
    }

    /// Takes the surface away (the plate vanishes; contact forces drop to zero).
    pub fn remove_surface(&mut self) {
        self.plate = None;
        self.contact = ContactState::default();
        self.contact_torque = [0.0; NJ];
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }
}
