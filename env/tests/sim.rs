//! Sim layer tests: loading (file and string), stepping, keyframes, the errors for bad
//! input, and divergence detection. Every model is an inline MJCF string.

use std::io::Write;

use cgp_env::{BodyId, JointId, Sim, SimError};

const BALL_ON_PLANE: &str = r#"
<mujoco model="ball_on_plane">
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="ball" pos="0 0 0.5">
      <freejoint name="ball_free"/>
      <geom name="ball_geom" type="sphere" size="0.05" mass="0.1"/>
      <site name="ball_site"/>
    </body>
    <body name="arm" pos="1 0 0.5">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.2"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="hinge_motor" joint="hinge" gear="1"/>
  </actuator>
  <keyframe>
    <key name="raised" qpos="0 0 1.0 1 0 0 0 0.5"/>
  </keyframe>
</mujoco>
"#;

#[test]
fn inline_mjcf_loads_and_steps_under_gravity() {
    let mut sim = Sim::from_xml_str(BALL_ON_PLANE).expect("valid model");
    assert_eq!(sim.source_name(), "<string>");
    let ball = sim.body_id("ball").expect("ball exists");
    let z0 = sim.data().xpos()[ball.index()][2];
    assert!((z0 - 0.5).abs() < 1e-12, "ball starts at 0.5 m, got {z0}");
    sim.step_n(100).expect("stable");
    assert!(
        (sim.time_secs() - 0.2).abs() < 1e-9,
        "time {}",
        sim.time_secs()
    );
    let z = sim.data().xpos()[ball.index()][2];
    // Free fall for 0.2 s: 0.5 - g t^2 / 2 = 0.3038 m (semi-implicit Euler lands within a few mm).
    assert!((z - 0.3038).abs() < 5e-3, "ball fell to {z}");
    sim.step_n(1000).expect("stable");
    let z_rest = sim.data().xpos()[ball.index()][2];
    assert!(
        (z_rest - 0.05).abs() < 2e-3,
        "ball rests on the plane at its radius, got {z_rest}"
    );
}

#[test]
fn resets_to_defaults_and_to_a_keyframe() {
    let mut sim = Sim::from_xml_str(BALL_ON_PLANE).expect("valid model");
    sim.step_n(50).expect("stable");
    let key = sim.keyframe_id("raised").expect("keyframe exists");
    sim.reset_to_keyframe(key).expect("in range");
    let ball = sim.body_id("ball").expect("ball exists");
    assert_eq!(sim.time_secs(), 0.0);
    assert!((sim.data().xpos()[ball.index()][2] - 1.0).abs() < 1e-12);
    let hinge = sim.joint_id("hinge").expect("hinge exists");
    let adr = sim.model().jnt_qposadr()[hinge.index()] as usize;
    assert_eq!(sim.data().qpos()[adr], 0.5);
    sim.reset();
    assert!((sim.data().xpos()[ball.index()][2] - 0.5).abs() < 1e-12);
    let err = sim
        .reset_to_keyframe(cgp_env::KeyframeId::from(7))
        .expect_err("only one keyframe");
    assert_eq!(err, SimError::KeyframeOutOfRange { index: 7, nkey: 1 });
}

#[test]
fn loads_from_a_file_and_names_a_missing_path() {
    let dir = std::env::temp_dir().join(format!("cgp-sim-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("ball.xml");
    std::fs::File::create(&path)
        .and_then(|mut f| f.write_all(BALL_ON_PLANE.as_bytes()))
        .expect("write");
    let sim = Sim::from_file(&path).expect("valid file");
    assert_eq!(sim.source_name(), path.display().to_string());

    let missing = dir.join("no_such_model.xml");
    let err = Sim::from_file(&missing).expect_err("missing file");
    assert_eq!(
        err,
        SimError::MjcfNotFound {
            path: missing.clone()
        }
    );
    assert!(err.to_string().contains("no_such_model.xml"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn malformed_xml_reports_mujocos_message_and_line() {
    // Line 4 closes <worldbody> (opened on line 2) with the wrong tag; tinyxml2 reports
    // the line of the element it could not close.
    let xml = "<mujoco>\n  <worldbody>\n    <geom type=\"sphere\" size=\"0.1\"/>\n  </worldbodyy>\n</mujoco>\n";
    let err = Sim::from_xml_str(xml).expect_err("malformed XML");
    let SimError::MalformedMjcf {
        source_name,
        message,
    } = &err
    else {
        panic!("wrong error {err:?}")
    };
    assert_eq!(source_name, "<string>");
    assert!(
        message.contains("XML_ERROR_MISMATCHED_ELEMENT"),
        "MuJoCo's own text is kept: {message}"
    );
    assert!(
        message.contains("Line number=2"),
        "the line is named: {message}"
    );
    assert!(
        message.contains("XMLElement name=worldbody"),
        "the message is complete, not cut at 100 bytes: {message}"
    );

    // Valid XML, invalid MJCF: MuJoCo names the element and its line.
    let xml = "<mujoco>\n  <worldbody>\n    <geom type=\"sphere\" size=\"-1\" bogus=\"1\"/>\n  </worldbody>\n</mujoco>\n";
    let err = Sim::from_xml_str(xml).expect_err("unknown attribute");
    let msg = err.to_string();
    assert!(msg.contains("bogus") && msg.contains("line 3"), "{msg}");
}

#[test]
fn unknown_names_name_the_kind_and_the_name() {
    let sim = Sim::from_xml_str(BALL_ON_PLANE).expect("valid model");
    assert!(sim.site_id("ball_site").is_ok());
    assert!(sim.actuator_id("hinge_motor").is_ok());
    assert!(sim.geom_id("ball_geom").is_ok());
    let cases: [(SimError, &str, &str); 5] = [
        (
            sim.body_id("hand").expect_err("no such body"),
            "body",
            "hand",
        ),
        (
            sim.joint_id("elbow").expect_err("no such joint"),
            "joint",
            "elbow",
        ),
        (
            sim.site_id("fingertip").expect_err("no such site"),
            "site",
            "fingertip",
        ),
        (
            sim.actuator_id("wrist_motor")
                .expect_err("no such actuator"),
            "actuator",
            "wrist_motor",
        ),
        (
            sim.id::<BodyId>("ba\0ll").expect_err("NUL is never a name"),
            "body",
            "ba\0ll",
        ),
    ];
    for (err, kind, name) in cases {
        assert_eq!(
            err,
            SimError::UnknownName {
                kind,
                name: name.to_owned()
            }
        );
        assert!(err.to_string().contains(kind), "{err}");
    }
    // A joint id cannot be confused with a body id: the kinds are distinct types.
    let hinge: JointId = sim.joint_id("hinge").expect("exists");
    assert_eq!(sim.name_of::<JointId>(hinge.index()), Some("hinge"));
}

/// A hinge with an absurd spring stiffness, no damping and a coarse explicit-Euler step:
/// the oscillation grows by a large factor every step until MuJoCo flags the state.
const UNSTABLE: &str = r#"
<mujoco model="unstable">
  <option timestep="0.01" integrator="Euler" gravity="0 0 0"/>
  <worldbody>
    <body name="pendulum">
      <joint name="spring" type="hinge" axis="0 0 1" stiffness="1e9" ref="0"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" mass="0.01"/>
    </body>
  </worldbody>
  <keyframe><key qpos="0.1"/></keyframe>
</mujoco>
"#;

#[test]
fn divergence_is_a_typed_error_not_a_silent_reset() {
    let mut sim = Sim::from_xml_str(UNSTABLE).expect("valid model");
    sim.reset_to_keyframe(cgp_env::KeyframeId::from(0))
        .expect("keyframe 0");
    let err = (0..10_000)
        .find_map(|_| sim.step().err())
        .expect("the model must diverge");
    match &err {
        SimError::Warning {
            warning, dof_name, ..
        } => {
            assert!(["BADQACC", "BADQVEL", "BADQPOS"].contains(warning), "{err}");
            assert_eq!(dof_name.as_deref(), Some("spring"), "{err}");
        }
        SimError::NonFinite { field, .. } => assert!(["qpos", "qvel", "qacc"].contains(field)),
        other => panic!("unexpected error {other:?}"),
    }
    assert!(err.to_string().contains("diverged"), "{err}");
    assert_eq!(sim.divergence(), Some(&err));
    // The Sim refuses to carry on from the state MuJoCo silently reset.
    let again = sim.step().expect_err("still diverged");
    assert_eq!(again, SimError::StillDiverged(Box::new(err)));
    // A reset clears it.
    sim.reset();
    assert!(sim.divergence().is_none());
    sim.step().expect("steps again after reset");
}

#[test]
fn nan_control_is_reported_as_badctrl() {
    let mut sim = Sim::from_xml_str(BALL_ON_PLANE).expect("valid model");
    sim.data_mut().ctrl_mut()[0] = f64::NAN;
    let err = sim.step().expect_err("NaN ctrl");
    assert!(
        matches!(
            err,
            SimError::Warning {
                warning: "BADCTRL",
                ..
            }
        ),
        "{err:?}"
    );
}
