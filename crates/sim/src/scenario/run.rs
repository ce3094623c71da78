//! The run loop: [`Scenario`] steps the sim and the controller one control period at a time.

use nalgebra::SVector;
use softtouch_core::supervisor::{Controller, Measurement, Mode, Reference, StepOutput};
use softtouch_core::LinkChain;

use crate::controller::{perturbed_link_chain, with_payload};
use crate::environment::{PAPER_JOINT, PAPER_START_POSE, PAPER_TOUCH_ANGLE};
use crate::error::SimError;
use crate::identify::Identified;
use crate::impact::PassiveImpact;
use crate::metrics::{Metrics, StreamingMetrics, TouchEvents};
use crate::model::{ArmModel, NJ};
use crate::sensor::{SensorOptions, Sensors};
use crate::sim::{Sim, SimOptions};

use super::config::{Method, ScenarioConfig};
use super::faults::FaultInjector;
use super::impact_trace::ImpactRecorder;
use super::paper::APPROACH_RAMP;
use super::record::{Record, Records, ScenarioResult};
use crate::overrides::controller_error;

/// A scenario being run, step by step (so a caller can stream, show progress or stop).
pub struct Scenario {
    cfg: ScenarioConfig,
    sim: Sim,
    ctl: Controller<f64, NJ, LinkChain<f64, NJ>>,
    sensors: Sensors,
    start: [f64; NJ],
    k: usize,
    n: usize,
    records: Vec<Record>,
    keep: Records,
    last: Option<Record>,
    metrics: StreamingMetrics,
    last_out: Option<StepOutput<f64, NJ>>,
    faults: FaultInjector,
    floor: Option<f64>,
    switch: Option<(f64, u32)>,
    joint_names: [String; NJ],
    impact: ImpactRecorder,
}

impl Scenario {
    /// Builds the arm, the environment and the controller for `cfg` on `model`, keeping
    /// every record ([`Records::Keep`]).
    pub fn new(model: &ArmModel, cfg: &ScenarioConfig) -> Result<Self, SimError> {
        Self::with_records(model, cfg, Records::Keep)
    }

    /// As [`Scenario::new`], keeping the records or not (`keep`).
    pub fn with_records(
        model: &ArmModel,
        cfg: &ScenarioConfig,
        keep: Records,
    ) -> Result<Self, SimError> {
        Self::with_controller_model(model, cfg, keep, None)
    }

    /// As [`Scenario::with_records`], with the controller's model of the arm taken from an
    /// identified model file ([`Identified`]) instead of the URDF: its masses, centres of
    /// mass, inertias and Coulomb friction in the link chain, its viscous friction as the
    /// drives' `link_damping`. `cfg.model_error` still applies: `mass_scale` and
    /// `friction_scale` on top of that model, `payload_mass` on the simulated arm.
    pub fn with_controller_model(
        model: &ArmModel,
        cfg: &ScenarioConfig,
        keep: Records,
        identified: Option<&Identified>,
    ) -> Result<Self, SimError> {
        cfg.validate()?;
        let env = cfg.environment();
        let physics_model = with_payload(model, cfg.model_error.payload_mass);
        let opts = SimOptions {
            control_dt: cfg.control_dt,
            physics_dt: cfg.physics_dt,
            sensor: SensorOptions {
                encoder_counts: cfg.sensor.encoder_counts,
                current_noise_rms: cfg.sensor.current_noise_rms,
                delay_samples: cfg.sensor.delay_samples,
            },
            seed: cfg.seed,
            initial_pose: PAPER_START_POSE,
            gravity: true,
        };
        let mut sim = Sim::with_integrator(&physics_model, env, opts, cfg.links)?;
        sim.set_holding_brake(crate::brake::HoldingBrake::new(
            cfg.holding_brake,
            cfg.holding_brake_delay,
        ));
        let (chain, c) = match identified {
            None => (
                perturbed_link_chain(model, &cfg.model_error)?,
                cfg.controller_config(model)?,
            ),
            Some(id) => {
                let chain = id
                    .link_chain(model, "model")?
                    .perturbed(cfg.model_error.mass_scale, cfg.model_error.friction_scale)
                    .map_err(|e| SimError::bad("scenario", "model_error", e.to_string()))?;
                let mut c = cfg.controller_config(model)?;
                for (d, v) in c.drives.iter_mut().zip(id.viscous_friction()) {
                    d.link_damping = v;
                }
                (chain, c)
            }
        };
        let mut ctl = Controller::new(c, chain).map_err(|e| controller_error(e, &c, "scenario"))?;
        let cap = ctl.max_approach_speed(PAPER_JOINT);
        if cfg.approach_speed.abs() > cap {
            return Err(SimError::bad(
                "scenario",
                "approach_speed",
                format!(
                    "{} rad/s is faster than the transient-contact limit allows ({} N·m on a \
                     {:.0e} N·m/rad surface): at most {cap:.4} rad/s",
                    cfg.approach_speed,
                    c.limits.transient_torque[PAPER_JOINT],
                    c.limits.worst_case_stiffness[PAPER_JOINT]
                ),
            ));
        }
        let truth = sim.truth();
        let sensors = Sensors {
            motor_angle: truth.motor_angle,
            current: truth.current,
        };
        ctl.reset(&SVector::from(sensors.motor_angle));
        let blind = cfg.control_dt * (1 + cfg.sensor.delay_samples) as f64;
        let floor = PassiveImpact::new(&physics_model, &env)?
            .map(|p| p.floor(cfg.approach_speed, cfg.switch_threshold, blind));
        let n = cfg.steps();
        Ok(Scenario {
            cfg: cfg.clone(),
            sim,
            ctl,
            sensors,
            start: PAPER_START_POSE,
            k: 0,
            n,
            // Grown as needed: a long run must not reserve its whole length up front.
            records: Vec::with_capacity(if keep == Records::Keep {
                n.min(1 << 16)
            } else {
                0
            }),
            keep,
            last: None,
            metrics: StreamingMetrics::new(cfg.control_dt, cfg.force_ref),
            last_out: None,
            faults: FaultInjector::new(cfg.faults.clone(), cfg.sensor.encoder_counts, sensors),
            floor,
            switch: None,
            joint_names: std::array::from_fn(|i| model.joints[i].name.clone()),
            impact: ImpactRecorder::new(
                cfg.physics_dt,
                cfg.control_dt,
                (cfg.control_dt / cfg.physics_dt).round() as usize,
            ),
        })
    }

    /// Total number of control steps.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True for a zero-length scenario.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Steps done so far.
    pub fn done(&self) -> usize {
        self.k
    }

    /// The position reference at time `t` (s): the elbow ramps to the approach speed in
    /// 0.2 s; `position` stops `position_overtravel` past the planned touch angle.
    fn reference(&self, t: f64) -> Reference<f64, NJ> {
        let v = self.cfg.approach_speed;
        let ramp = APPROACH_RAMP;
        let (mut p, mut w) = if t < ramp {
            (v * t * t / (2.0 * ramp), v * t / ramp)
        } else {
            (v * (t - ramp / 2.0), v)
        };
        if self.cfg.method == Method::Position {
            let stop = PAPER_TOUCH_ANGLE - self.cfg.position_overtravel - self.start[PAPER_JOINT];
            if p < stop {
                p = stop;
                w = 0.0;
            }
        }
        let mut r = Reference {
            position: SVector::from(self.start),
            velocity: SVector::zeros(),
        };
        r.position[PAPER_JOINT] += p;
        r.velocity[PAPER_JOINT] = w;
        r
    }

    /// Runs one control period. Returns `None` when the scenario is over.
    pub fn step(&mut self) -> Option<&Record> {
        if self.k >= self.n {
            return None;
        }
        let t = self.k as f64 * self.cfg.control_dt;
        let reference = self.reference(t);
        let (seen, missed) =
            self.faults
                .inject(self.sensors, t, self.cfg.control_dt, &mut self.sim);
        let meas = Measurement {
            motor_angle: SVector::from(seen.motor_angle),
            current: SVector::from(seen.current),
        };
        let out = match (missed, self.last_out) {
            (true, Some(previous)) => previous,
            _ => self.ctl.step(&meas, &reference),
        };
        self.last_out = Some(out);
        if self.switch.is_none()
            && out.fault.is_none()
            && out.joints[PAPER_JOINT].mode == Mode::Force
        {
            self.switch = Some((t, self.sim.contact_stats().separations));
        }
        let cmd: [f64; NJ] = out.current.into();
        if out.fault.is_some() {
            // The drive drops its holding brake when the controller faults.
            self.sim.drop_holding_brake();
        }
        let impact = &mut self.impact;
        self.sensors = self
            .sim
            .step_observed(cmd, |t, tau| impact.physics(t, tau[PAPER_JOINT]));
        let truth = self.sim.truth();
        let j = &out.joints[PAPER_JOINT];
        let f = truth.contact_force;
        let rec = Record {
            t: truth.time,
            link_angle: truth.link_angle,
            link_speed: truth.link_speed,
            motor_angle: truth.motor_angle,
            measured_motor_angle: seen.motor_angle,
            measured_current: seen.current,
            current_command: cmd,
            reference: reference.position.into(),
            est_link_angle: std::array::from_fn(|i| out.joints[i].estimate.link_angle),
            est_link_speed: std::array::from_fn(|i| out.joints[i].estimate.link_speed),
            est_external_torque: std::array::from_fn(|i| out.joints[i].external_torque),
            contact_torque: truth.contact_torque,
            mode: std::array::from_fn(|i| {
                if out.fault.is_some() {
                    Mode::Fault.code()
                } else {
                    out.joints[i].mode.code()
                }
            }),
            hold: std::array::from_fn(|i| match out.joints[i].hold {
                Some(h) if out.fault.is_none() => h.code(),
                _ => 0,
            }),
            fault: std::array::from_fn(|i| match out.fault {
                Some(f) if usize::from(f.joint()) == i => f.code(),
                _ => 0,
            }),
            w_int: j.force.w_int,
            w_ffb: j.force.w_ffb,
            w_pfb: j.force.w_pfb,
            brake: j.brake,
            speed_ref: j.speed_ref,
            contact_force: (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt(),
            plate_deflection: truth.plate_deflection,
            penetration: truth.penetration,
            yielded_depth: truth.yielded_depth,
        };
        let first_contact = self.sim.contact_stats().first_contact_time;
        self.metrics.push(
            rec.contact_torque[PAPER_JOINT],
            rec.est_external_torque[PAPER_JOINT],
            first_contact,
        );
        self.impact
            .control(rec.t, rec.est_external_torque[PAPER_JOINT]);
        if let Some(t0) = first_contact {
            self.impact.contact(t0);
        }
        self.k += 1;
        if self.keep == Records::Keep {
            self.records.push(rec);
        }
        self.last = Some(rec);
        self.last.as_ref()
    }

    /// Runs to the end.
    pub fn run_to_end(&mut self) {
        while self.step().is_some() {}
    }

    /// The records so far (empty with [`Records::Stream`]).
    pub fn records(&self) -> &[Record] {
        &self.records
    }

    /// The last record (with either [`Records`] mode).
    pub fn last_record(&self) -> Option<&Record> {
        self.last.as_ref()
    }

    /// The metrics of the periods run so far (computed as the run goes, so in either
    /// [`Records`] mode).
    pub fn metrics(&self) -> Metrics {
        self.metrics.metrics(self.floor, &self.touch_events())
    }

    /// The touching joint's contact events at the physics rate, and the switch.
    fn touch_events(&self) -> TouchEvents {
        let stats = self.sim.contact_stats();
        TouchEvents {
            peak_contact_torque: stats.peak_contact_torque[PAPER_JOINT],
            first_contact_s: stats.first_contact_time,
            separations: stats.separations,
            separated_s: stats.separated_time,
            switch: self.switch,
        }
    }

    /// Finishes: the metrics of the periods run so far, and the records if kept.
    pub fn finish(self) -> ScenarioResult {
        let metrics = self.metrics();
        ScenarioResult {
            config: self.cfg,
            records: self.records,
            metrics,
            touch_joint: PAPER_JOINT,
            joint_names: self.joint_names,
            impact: self.impact.trace(),
        }
    }

    /// The metrics as [`crate::metrics::touch_metrics`] computes them from the kept
    /// records (`None` with [`Records::Stream`]); for tests of the streaming metrics.
    pub fn batch_metrics(&self) -> Option<Metrics> {
        if self.keep != Records::Keep {
            return None;
        }
        let contact: Vec<f64> = self
            .records
            .iter()
            .map(|r| r.contact_torque[PAPER_JOINT])
            .collect();
        let estimate: Vec<f64> = self
            .records
            .iter()
            .map(|r| r.est_external_torque[PAPER_JOINT])
            .collect();
        let events = self.touch_events();
        Some(crate::metrics::touch_metrics(
            &contact,
            &estimate,
            self.cfg.control_dt,
            self.cfg.force_ref,
            self.floor,
            &events,
        ))
    }
}

/// Runs `cfg` on `model` to the end.
pub fn run(model: &ArmModel, cfg: &ScenarioConfig) -> Result<ScenarioResult, SimError> {
    let mut s = Scenario::new(model, cfg)?;
    s.run_to_end();
    Ok(s.finish())
}

/// Runs `cfg` on `model` to the end with the controller's model from `identified`
/// ([`Scenario::with_controller_model`]).
pub fn run_with_controller_model(
    model: &ArmModel,
    cfg: &ScenarioConfig,
    identified: Option<&Identified>,
) -> Result<ScenarioResult, SimError> {
    let mut s = Scenario::with_controller_model(model, cfg, Records::Keep, identified)?;
    s.run_to_end();
    Ok(s.finish())
}
