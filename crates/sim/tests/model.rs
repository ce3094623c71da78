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
    // tool_tip's frame: at the sphere centre, the forearm's axes (the fixed joints have rpy 0).
    assert_eq!(m.tool.link_name, "tool_tip");
    assert!((m.tool.link_pose.origin - m.tool.center).norm() < 1e-12);
    assert!((m.tool.link_pose.rotation - nalgebra::Matrix3::identity()).norm() < 1e-12);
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

/// The bundled URDF with `extra` inserted before `</robot>`.
fn with(extra: &str) -> String {
    BUNDLED_URDF.replace("</robot>", &format!("{extra}\n</robot>"))
}

#[test]
fn cycles_roots_and_unreachable_links_name_the_joint() {
    // Each case: extra URDF text, what the error must contain. Every case must return (the
    // loader used to walk a cycle of fixed joints without end, growing memory).
    let cases = [
        (
            // A joint whose parent is its own child.
            r#"<joint name="self_loop" type="fixed"><parent link="tool"/><child link="tool"/></joint>"#,
            vec!["joint \"self_loop\"", "own child"],
        ),
        (
            // A loop back into the chain: forearm would have two parents.
            r#"<joint name="back" type="fixed"><parent link="tool_tip"/><child link="forearm"/></joint>"#,
            vec!["joint \"back\"", "already the child of joint \"joint3\""],
        ),
        (
            // A cycle of two joints off the chain: a and b unreachable from the root.
            r#"<link name="a"/><link name="b"/>
               <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
               <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>"#,
            vec!["joint \"", "form a cycle", "not reachable from the root"],
        ),
        (
            // A second root with a joint under it.
            r#"<link name="stray"/><link name="stray_child"/>
               <joint name="stray_joint" type="fixed"><parent link="stray"/><child link="stray_child"/></joint>"#,
            vec!["several root links", "\"stray\"", "\"stray_joint\""],
        ),
        (
            // A link no joint mentions: also a root, not reachable.
            r#"<link name="floating"/>"#,
            vec!["several root links", "\"floating\""],
        ),
        (
            // A joint to a link that does not exist.
            r#"<joint name="dangling" type="fixed"><parent link="tool"/><child link="nowhere"/></joint>"#,
            vec!["joint \"dangling\"", "\"nowhere\" does not exist"],
        ),
        (
            r#"<link name="tool"/>"#,
            vec!["link \"tool\"", "defined twice"],
        ),
    ];
    for (extra, needles) in cases {
        let e = load(&with(extra), BUNDLED_DRIVE).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, SimError::BadValue { .. }), "{msg}");
        assert!(msg.starts_with("arm3.urdf: "), "{msg}");
        for n in needles {
            assert!(msg.contains(n), "{msg:?} should contain {n:?}");
        }
        assert_eq!(msg.lines().count(), 1, "{msg}");
        // The rows of docs/bad-input.md:
        // `cargo test --release -p softtouch-sim --test model cycles -- --nocapture`.
        println!(
            "| bundled URDF + `{}` | {msg} |",
            extra.split_whitespace().collect::<Vec<_>>().join(" ")
        );
    }
    // A cycle through the whole chain (the root link gets a parent): no root at all, the
    // cycle named joint by joint.
    let u = with(
        r#"<joint name="closing" type="fixed"><parent link="tool_tip"/><child link="base_link"/></joint>"#,
    );
    let msg = load(&u, BUNDLED_DRIVE).unwrap_err().to_string();
    println!(
        "| bundled URDF + a fixed joint `closing` from `tool_tip` back to `base_link` | {msg} |"
    );
    assert!(msg.contains("form a cycle"), "{msg}");
    for j in ["joint1", "joint2", "joint3", "tool_mount", "closing"] {
        assert!(
            msg.contains(&format!("{j} ->")) || msg.contains(&format!("-> {j}")),
            "{msg}"
        );
    }
}

#[test]
fn a_long_cycle_is_found_quickly() {
    // 20,000 fixed links hanging off the tool tip, the last one's joint closing onto the
    // first: the check walks each link once.
    let n = 20_000;
    let mut extra = String::new();
    for k in 0..n {
        extra.push_str(&format!("<link name=\"c{k}\"/>"));
    }
    extra.push_str(
        r#"<joint name="j0" type="fixed"><parent link="tool_tip"/><child link="c0"/></joint>"#,
    );
    for k in 1..n {
        extra.push_str(&format!(
            "<joint name=\"j{k}\" type=\"fixed\"><parent link=\"c{}\"/><child link=\"c{k}\"/></joint>",
            k - 1
        ));
    }
    // A loop back onto c0: it would have two parents.
    extra.push_str(&format!(
        "<joint name=\"back\" type=\"fixed\"><parent link=\"c{}\"/><child link=\"c0\"/></joint>",
        n - 1
    ));
    let t = std::time::Instant::now();
    let msg = load(&with(&extra), BUNDLED_DRIVE).unwrap_err().to_string();
    assert!(
        msg.contains("joint \"back\"") && msg.contains("closed loop"),
        "{msg}"
    );
    // A cycle of fixed joints that does not touch the chain (c0 <- c{n-1}, no joint from the
    // tool): every link of it is walked once.
    let detached = extra.replace(
        r#"<joint name="j0" type="fixed"><parent link="tool_tip"/><child link="c0"/></joint>"#,
        "",
    );
    let msg = load(&with(&detached), BUNDLED_DRIVE)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("form a cycle"), "{}", &msg[..200]);
    println!("two URDFs of {n} extra links checked in {:?}", t.elapsed());
    assert!(t.elapsed().as_secs_f64() < 5.0, "{:?}", t.elapsed());
}
