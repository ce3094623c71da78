//! Loader checks: the bundled model's numbers and precise errors for bad files.

use softtouch_sim::model::{BUNDLED_DRIVE, BUNDLED_URDF};
use softtouch_sim::{ArmModel, SimError};

fn load(urdf: &str, drive: &str) -> Result<ArmModel, SimError> {
    ArmModel::from_strs(urdf, "arm3.urdf", drive, "arm3.drive.toml")
}

#[test]
fn bundled_model_loads_from_files_and_lumps_the_tool() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf");
    let m = ArmModel::load(format!("{dir}/arm3.urdf"), format!("{dir}/arm3.drive.toml")).unwrap();
    assert_eq!(m, ArmModel::bundled());
    let names: Vec<&str> = m.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["joint1", "joint2", "joint3"]);
    // Forearm 7 kg + tool 3 kg (+ massless tip) lumped; COM (7*0.18 + 3*0.44)/10.
    let f = &m.joints[2];
    assert!((f.mass - 10.0).abs() < 1e-12);
    assert!((f.com.x - 0.258).abs() < 1e-12);
    // The forearm's principal inertia (rod along z) turned onto x by the inertial rpy.
    assert!(f.inertia[(0, 0)] < f.inertia[(1, 1)]);
    assert!((m.tool.center - nalgebra::Vector3::new(0.52, 0.0, 0.0)).norm() < 1e-12);
    assert_eq!(m.tool.radius, 0.01);
    assert_eq!((f.damping, f.friction), (1.5, 3.0));
    for d in m.joint_drives() {
        let hz = d.resonance() / (2.0 * std::f64::consts::PI);
        assert!((10.0..30.0).contains(&hz), "{hz}");
    }
}

#[test]
fn missing_file_names_the_path() {
    let e = ArmModel::load("/nonexistent/arm.urdf", "x.toml").unwrap_err();
    assert!(
        matches!(&e, SimError::Io { path, .. } if path.ends_with("arm.urdf")),
        "{e}"
    );
}

#[test]
fn bad_values_name_file_and_field() {
    let d = BUNDLED_DRIVE.replace("stiffness = 8.0e3", "stiffness = -8.0e3");
    let e = load(BUNDLED_URDF, &d).unwrap_err();
    assert_eq!(
        e.to_string().split(':').take(2).collect::<Vec<_>>(),
        ["arm3.drive.toml", " joints.joint3.stiffness"],
        "{e}"
    );

    let d = BUNDLED_DRIVE.replace("[joints.joint2]", "[joints.joint9]");
    let e = load(BUNDLED_URDF, &d).unwrap_err();
    assert!(e.to_string().contains("joints.joint2"), "{e}");

    let d = BUNDLED_DRIVE.replace(
        "gear_ratio = 100.0          # harmonic drive ratio 100:1 (HD CSF/CSG-32",
        "gear_ratio = \"a\" # (",
    );
    let e = load(BUNDLED_URDF, &d).unwrap_err();
    assert!(
        matches!(e, SimError::Toml { .. }) && e.to_string().contains("gear_ratio"),
        "{e}"
    );

    let u = BUNDLED_URDF.replace("<mass value=\"12.0\"/>", "<mass value=\"-12.0\"/>");
    let e = load(&u, BUNDLED_DRIVE).unwrap_err();
    assert!(
        e.to_string().contains("upper_arm") && e.to_string().contains("mass"),
        "{e}"
    );

    let u = BUNDLED_URDF.replace(
        "<sphere radius=\"0.01\"/>",
        "<box size=\"0.01 0.01 0.01\"/>",
    );
    let e = load(&u, BUNDLED_DRIVE).unwrap_err();
    assert!(
        matches!(e, SimError::Missing { .. }) && e.to_string().contains("tool_tip"),
        "{e}"
    );

    let e = load("<robot", BUNDLED_DRIVE).unwrap_err();
    assert!(matches!(e, SimError::Urdf { .. }), "{e}");
}

#[test]
fn environment_presets_have_the_documented_stiffness() {
    use softtouch_sim::EnvironmentConfig;
    let m = ArmModel::bundled();
    let k = |e: EnvironmentConfig| e.touch_stiffness(&m).unwrap().unwrap();
    assert!((k(EnvironmentConfig::concrete()) - 5.07e4).abs() < 0.01 * 5.07e4);
    assert!((k(EnvironmentConfig::styrofoam()) - 1.06e3).abs() < 0.01 * 1.06e3);
    assert!((k(EnvironmentConfig::cardboard()) - 1.32e3).abs() < 0.01 * 1.32e3);
    assert!(EnvironmentConfig::none()
        .touch_stiffness(&m)
        .unwrap()
        .is_none());
}
