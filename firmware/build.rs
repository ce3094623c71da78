//! 1. Puts memory.x where the linker (cortex-m-rt's link.x) finds it.
//! 2. Designs the controllers on the host: runs the f64 observer and speed-loop designs
//!    (`ControllerConfig::designs`, the code `Controller::new` would run on the target)
//!    for the scenarios of `src/scenarios.rs`, and writes the f32 results, bit-exact, to
//!    `$OUT_DIR/designs.rs` (as `ControllerDesigns` constants), which the binaries
//!    `include!` and hand to `Controller::from_designs`. So the firmware links none of the f64 design code
//!    (matrix exponential, pole placement, libm `exp`: most of its flash), and the
//!    designs can never be stale: they are regenerated whenever the core (a
//!    build-dependency) or the scenarios change.
//! 3. Builds the 3-DOF arm on the host (`scenarios::arm_model`: f64 link validation,
//!    payload merge, `H_ii` and `c_i` at the start pose) and writes it as the constant
//!    `ARM3`, with the chain's per-link terms (`ChainParts::terms`), from which the
//!    firmware rebuilds the chain with `LinkChain::from_validated_parts`: no link
//!    validation, no derivation of the terms and no CRBA on the target.
//!
//! 4. Validates every configuration the binaries build, for both force-mode laws and both
//!    estimators (`validate_on_host`): `ControllerConfig::validate` and the whole
//!    `Controller::from_designs` with the generated designs, in f32 as on the target. The
//!    firmware builds its controllers with `Controller::from_validated_designs`, which is
//!    `from_designs` without `cfg.validate()` (`softtouch_firmware::controller`): that
//!    check is made here, on the same values (the firmware computes its configuration
//!    with the same `scenarios` functions and arguments, in f32, so the same bits), and a
//!    configuration it refuses fails the build.
//!
//! The force-mode law (`touch1` / `touch3`: I-PD, `*_adaptive`: the adaptive contact
//! loop) is not a design input: each scenario is designed once, and the designs of its
//! adaptive configuration are checked to be the same, bit for bit.
use std::fmt::Write as _;
use std::{env, fs, path::PathBuf};

use nalgebra::{Matrix3, Vector3};
use softtouch_core::dynamics::{Link, LinkTerms, ManipulatorModel};
use softtouch_core::observer::ObserverDesign;
use softtouch_core::speed_loop::SpeedLoopGains;
use softtouch_core::supervisor::{Controller, ControllerConfig, Estimator, ForceLaw};
use softtouch_core::JointDrive;

#[allow(dead_code)]
#[path = "src/scenarios.rs"]
mod scenarios;

/// `f32::from_bits(0x..)`, with the value as a comment: exact, and a valid const.
fn lit(x: f32) -> String {
    format!("f32::from_bits({:#010x}) /* {x:?} */", x.to_bits())
}

fn slice(xs: &[f32]) -> String {
    xs.iter().map(|&x| lit(x)).collect::<Vec<_>>().join(", ")
}

fn drive(d: &JointDrive<f32>) -> String {
    format!(
        "JointDrive {{ rotor_inertia: {}, motor_damping: {}, gear_ratio: {}, \
         torque_constant: {}, stiffness: {}, torsion_damping: {}, link_inertia: {}, \
         link_damping: {}, current_limit: {} }}",
        lit(d.rotor_inertia),
        lit(d.motor_damping),
        lit(d.gear_ratio),
        lit(d.torque_constant),
        lit(d.stiffness),
        lit(d.torsion_damping),
        lit(d.link_inertia),
        lit(d.link_damping),
        lit(d.current_limit),
    )
}

fn observer(o: &ObserverDesign<f32>) -> String {
    // nalgebra's ArrayStorage is column-major: [[T; rows]; columns].
    let cols: Vec<String> = (0..5)
        .map(|j| format!("[{}]", slice(o.a_d.column(j).as_slice())))
        .collect();
    format!(
        "ObserverDesign {{ a_d: SMatrix::from_array_storage(ArrayStorage([{}])), \
         b_d: SVector::from_array_storage(ArrayStorage([[{}]])), \
         gain: SVector::from_array_storage(ArrayStorage([[{}]])) }}",
        cols.join(", "),
        slice(o.b_d.as_slice()),
        slice(o.gain.as_slice()),
    )
}

fn gains(g: &SpeedLoopGains<f32>) -> String {
    format!(
        "SpeedLoopGains {{ k_p: {}, k_i: {}, k_torsion: {}, k_torsion_rate: {} }}",
        lit(g.k_p),
        lit(g.k_i),
        lit(g.k_torsion),
        lit(g.k_torsion_rate),
    )
}

fn vec3(v: &Vector3<f32>) -> String {
    format!(
        "SVector::from_array_storage(ArrayStorage([[{}]]))",
        slice(v.as_slice())
    )
}

fn mat3(m: &Matrix3<f32>) -> String {
    // Column-major, as above.
    let cols: Vec<String> = (0..3)
        .map(|j| format!("[{}]", slice(m.column(j).as_slice())))
        .collect();
    format!(
        "SMatrix::from_array_storage(ArrayStorage([{}]))",
        cols.join(", ")
    )
}

fn link(l: &Link<f32>) -> String {
    format!(
        "Link {{ origin_rotation: {}, origin_translation: {}, axis: {}, mass: {}, \
         com: {}, inertia: {}, coulomb: {} }}",
        mat3(&l.origin_rotation),
        vec3(&l.origin_translation),
        vec3(&l.axis),
        lit(l.mass),
        vec3(&l.com),
        mat3(&l.inertia),
        lit(l.coulomb),
    )
}

fn terms(t: &LinkTerms<f32>) -> String {
    format!(
        "LinkTerms {{ rot_const: {}, rot_cos: {}, rot_sin: {}, first_moment: {}, \
         inertia_origin: {}, form: {}, inertia_diagonal: {} }}",
        mat3(&t.rot_const),
        mat3(&t.rot_cos),
        mat3(&t.rot_sin),
        vec3(&t.first_moment),
        mat3(&t.inertia_origin),
        // the derived `Debug` of a variant (`PlaneY { negative: false }`) is its literal
        format!("RotationForm::{:?}", t.form),
        t.inertia_diagonal,
    )
}

/// The 3-DOF arm's model (validated chain with its terms, `H_ii`, `c_i`), as
/// `scenarios::ArmModel`.
fn emit_arm(out: &mut String, m: &scenarios::ArmModel) {
    let links: Vec<String> = m.chain.links.iter().map(link).collect();
    let terms: Vec<String> = m.chain.terms.iter().map(terms).collect();
    writeln!(
        out,
        "/// `scenarios::arm_model()`, computed on the host.\npub const ARM3: ArmModel = \
         ArmModel {{\n    chain: ChainParts {{\n        links: [\n            {}\n        ],\n        \
         terms: [\n            {}\n        ],\n        gravity: {},\n        coulomb_speed: {},\n    }},\n    link_inertia: [{}],\n    \
         gravity: [{}],\n}};\n",
        links.join(",\n            "),
        terms.join(",\n            "),
        vec3(&m.chain.gravity),
        lit(m.chain.coulomb_speed),
        slice(&m.link_inertia),
        slice(&m.gravity),
    )
    .unwrap();
}

fn emit<const N: usize>(out: &mut String, name: &str, cfg: &ControllerConfig<f32, N>) {
    let d = match cfg.designs() {
        Ok(d) => d,
        Err(e) => panic!("{name}: design failed: {e}"),
    };
    assert!(
        d.matches(cfg),
        "{name}: designs() recorded other design inputs"
    );
    let obs: Vec<String> = d.observers.iter().map(observer).collect();
    let sp: Vec<String> = d.speed_gains.iter().map(gains).collect();
    let drives: Vec<String> = d.drives.iter().map(drive).collect();
    writeln!(
        out,
        "/// Designs for `scenarios::{}()`.\npub const {}: ControllerDesigns<f32, {N}> = \
         ControllerDesigns {{\n    \
         dt: {},\n    observer_bandwidth: f64::from_bits({:#018x}),\n    \
         speed_bandwidth: f64::from_bits({:#018x}),\n    speed_state_feedback: {},\n    \
         drives: [{}],\n    observers: [{}],\n    speed_gains: [{}],\n    \
         momentum_bandwidth: {},\n    momentum_weight: {},\n    \
         speed_constants: [{}],\n    bias_time_constant: {},\n    bias_counts: ({}, {}),\n}};\n",
        name.to_lowercase(),
        name,
        lit(d.dt),
        d.observer_bandwidth.to_bits(),
        d.speed_bandwidth.to_bits(),
        d.speed_state_feedback,
        drives.join(",\n        "),
        obs.join(",\n        "),
        sp.join(",\n        "),
        lit(d.momentum_bandwidth),
        lit(d.momentum_weight),
        d.speed_constants
            .iter()
            .map(|&(c, l)| format!("({}, {})", lit(c), lit(l)))
            .collect::<Vec<_>>()
            .join(", "),
        lit(d.bias_time_constant),
        d.bias_counts.0,
        d.bias_counts.1,
    )
    .unwrap();
}

/// The check the firmware does not make on the target (it builds its controllers with
/// `Controller::from_validated_designs`): `cfg.validate()`, then the whole
/// `Controller::from_designs` (which validates `cfg` again, then builds every part with
/// its own checks) with `cfg`'s designs, as `emit` writes them. Panics (fails the build)
/// if either refuses.
fn validate_on_host<const N: usize, M: ManipulatorModel<f32, N>>(
    name: &str,
    cfg: &ControllerConfig<f32, N>,
    model: M,
) {
    if let Err(e) = cfg.validate() {
        panic!("{name}: the configuration is refused: {e}");
    }
    let d = cfg
        .designs()
        .unwrap_or_else(|e| panic!("{name}: design failed: {e}"));
    if let Err(e) = Controller::from_designs(*cfg, model, &d) {
        panic!("{name}: Controller::from_designs refuses the configuration: {e}");
    }
}

/// Asserts that `cfg`'s designs are the ones already in `code` as `name`.
fn same_design<const N: usize>(code: &str, name: &str, cfg: &ControllerConfig<f32, N>) {
    let mut one = String::new();
    emit(&mut one, name, cfg);
    assert!(
        code.contains(&one),
        "{name}: the designs depend on the force law"
    );
}

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x");
    // cortex-m-rt's `device` feature includes device.x; the firmware binds no interrupt
    // (`__INTERRUPTS` in src/lib.rs points every vector at `DefaultHandler`).
    fs::write(
        out.join("device.x"),
        "/* softtouch-firmware: no interrupt handlers */\n",
    )
    .expect("write device.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src/scenarios.rs");

    let mut code = String::from(
        "// Generated by build.rs from src/scenarios.rs (f64 design on the host, cast to f32).\n\
         // Do not edit.\n\
         use nalgebra::{ArrayStorage, SMatrix, SVector};\n\
         use softtouch_core::dynamics::{ChainParts, Link, LinkTerms, RotationForm};\n\
         use softtouch_core::observer::ObserverDesign;\n\
         use softtouch_core::speed_loop::SpeedLoopGains;\n\
         use softtouch_core::JointDrive;\n\
         use softtouch_core::supervisor::ControllerDesigns;\n\
         use softtouch_firmware::scenarios::ArmModel;\n\n",
    );
    // One design per scenario, for both force-mode laws: the law is not a design input,
    // which the second `emit` (with `ForceLaw::Adaptive`) checks, bit for bit.
    // The estimator is not one either (`touch*_momentum`).
    let t1 = |law, est| {
        scenarios::touch1(law, est).unwrap_or_else(|(what, e)| panic!("touch1 {what:?}: {e}"))
    };
    emit(
        &mut code,
        "TOUCH1",
        &t1(ForceLaw::IPd, Estimator::Reaction).cfg,
    );
    same_design(
        &code,
        "TOUCH1",
        &t1(ForceLaw::Adaptive, Estimator::Reaction).cfg,
    );
    same_design(&code, "TOUCH1", &t1(ForceLaw::IPd, Estimator::Momentum).cfg);
    let arm = scenarios::arm_model().unwrap_or_else(|(what, e)| panic!("arm {what:?}: {e}"));
    emit_arm(&mut code, &arm);
    let t3 = scenarios::touch3(&arm, ForceLaw::IPd, Estimator::Reaction);
    // The chain the firmware rebuilds is the validated one, bit for bit, and the terms
    // it carries are its links' (in f32, as the target would derive them).
    assert!(
        t3.chain.parts() == arm.chain,
        "from_validated_parts changed the chain"
    );
    for (l, t) in arm.chain.links.iter().zip(arm.chain.terms.iter()) {
        assert!(LinkTerms::of(l) == *t, "ARM3's terms are not its links'");
    }
    emit(&mut code, "TOUCH3", &t3.cfg);
    same_design(
        &code,
        "TOUCH3",
        &scenarios::touch3(&arm, ForceLaw::Adaptive, Estimator::Reaction).cfg,
    );
    same_design(
        &code,
        "TOUCH3",
        &scenarios::touch3(&arm, ForceLaw::IPd, Estimator::Momentum).cfg,
    );
    // Every configuration a binary builds (both laws, both estimators), validated here:
    // the firmware does not run `ControllerConfig::validate` (see `validate_on_host`).
    for law in [ForceLaw::IPd, ForceLaw::Adaptive] {
        for est in [Estimator::Reaction, Estimator::Momentum] {
            let t = t1(law, est);
            validate_on_host("TOUCH1", &t.cfg, t.model);
            let t = scenarios::touch3(&arm, law, est);
            validate_on_host("TOUCH3", &t.cfg, t.chain);
        }
    }
    fs::write(out.join("designs.rs"), code).expect("write designs.rs");
}
