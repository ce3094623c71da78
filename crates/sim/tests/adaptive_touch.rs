//! Behaviour of the adaptive law on the simulated arm (issue 11): cases a grid cell does not
//! cover. `cargo test --release -p softtouch-sim --test adaptive_touch`.

use softtouch_core::supervisor::Mode;
use softtouch_sim::controller::ModelError;
use softtouch_sim::{run, ArmModel, EnvName, Method, ScenarioConfig};

/// With the controller's link masses 30 % heavy and no online bias, the free-space
/// estimate reads about 7 N·m of push during the approach: past the onset level (3 N·m),
/// so the onset is marked long before the contact. The switch's stiffness secant from
/// there alone came out at the 10 N·m/rad floor on concrete, and the loop designed on it
/// flung the link off the surface (speed hold, 100 % steady error). The touch must stay in
/// contact and in force mode; its force is then off by the model's error (about 33 %),
/// which is the estimate's, not the law's.
#[test]
fn a_biased_estimate_does_not_destabilise_the_touch_on_concrete() {
    let cfg = ScenarioConfig {
        env: EnvName::Concrete,
        method: Method::Adaptive,
        duration: 4.5,
        model_error: ModelError {
            mass_scale: 1.3,
            ..Default::default()
        },
        ..Default::default()
    };
    let r = run(&ArmModel::bundled(), &cfg).unwrap();
    let m = &r.metrics;
    assert_eq!(m.separations_after_switch, Some(0), "{m:?}");
    let last = r.records.last().unwrap();
    assert_eq!(Mode::from_code(last.mode[2]), Some(Mode::Force), "{m:?}");
    let err = m.steady_err_ratio.unwrap();
    assert!(err > 0.2 && err < 0.45, "{m:?}");
}
