//! Sim parameter and constraint-force accessors: a joint's dry friction (set, read back,
//! obeyed by the solver, bad values named) and an equality constraint's solved force.

use cgp_env::{EqualityId, JointId, Sim, SimError};

/// A slide (carrying a 1 kg block against gravity through a joint equality to a second,
/// light slide that hangs from a stop) and a hinged wheel with a ball joint beside it.
const COUPLED: &str = r#"
<mujoco model="coupled">
  <option timestep="0.002" gravity="0 0 -10"/>
  <worldbody>
    <body name="block" pos="0 0 1">
      <joint name="lift" type="slide" axis="0 0 1"/>
      <geom type="box" size="0.05 0.05 0.05" mass="1" contype="0" conaffinity="0"/>
    </body>
    <body name="anchor" pos="1 0 1">
      <joint name="anchor" type="slide" axis="0 0 1" range="0 1" limited="true"/>
      <geom type="sphere" size="0.01" mass="0.01" contype="0" conaffinity="0"/>
    </body>
    <body name="wheel" pos="2 0 1">
      <joint name="wheel" type="hinge" axis="0 0 1" frictionloss="0.5"
             solimpfriction="0.99 0.999 0.001" solreffriction="0.004 1"/>
      <geom type="cylinder" size="0.1 0.01" mass="1" contype="0" conaffinity="0"/>
    </body>
    <body name="knob" pos="3 0 1">
      <joint name="knob" type="ball"/>
      <geom type="sphere" size="0.02" mass="0.1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <equality>
    <joint name="couple" joint1="lift" joint2="anchor" polycoef="0 1 0 0 0"/>
  </equality>
</mujoco>
"#;

#[test]
fn joint_friction_is_set_obeyed_and_bad_values_are_named() {
    let mut sim = Sim::from_xml_str(COUPLED).expect("loads");
    let wheel = sim.joint_id("wheel").expect("wheel");
    assert_eq!(sim.joint_frictionloss(wheel), 0.5);
    let dof = usize::try_from(sim.model().jnt_dofadr()[wheel.index()]).expect("dof");
    // 0.3 N·m applied: held by 0.5 N·m of friction, turned once it is 0.1 N·m
    sim.data_mut().qfrc_applied_mut()[dof] = 0.3;
    sim.step_n(100).expect("steps");
    let held_rad = sim.data().qpos()[sim.model().jnt_qposadr()[wheel.index()] as usize];
    sim.set_joint_frictionloss(wheel, 0.1).expect("valid");
    assert_eq!(sim.joint_frictionloss(wheel), 0.1);
    sim.step_n(100).expect("steps");
    let turned_rad = sim.data().qpos()[sim.model().jnt_qposadr()[wheel.index()] as usize];
    assert!(held_rad.abs() < 1e-3, "held {held_rad} rad");
    assert!(turned_rad > 0.05, "turned {turned_rad} rad");

    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let err = sim
            .set_joint_frictionloss(wheel, bad)
            .expect_err("bad value");
        assert!(
            matches!(&err, SimError::BadFrictionLoss { joint, .. } if joint == "wheel"),
            "{err}"
        );
        assert!(err.to_string().contains("wheel"), "{err}");
    }
    let knob: JointId = sim.joint_id("knob").expect("knob");
    let err = sim
        .set_joint_frictionloss(knob, 0.1)
        .expect_err("ball joint");
    assert!(err.to_string().contains("\"knob\""), "{err}");
    assert_eq!(
        sim.joint_frictionloss(wheel),
        0.1,
        "a rejected value changes nothing"
    );
}

#[test]
fn an_equality_force_is_the_load_it_carries_and_none_mid_step() {
    let mut sim = Sim::from_xml_str(COUPLED).expect("loads");
    let couple: EqualityId = sim.id("couple").expect("couple");
    sim.step_n(500).expect("settles");
    // the coupling holds the 1 kg block up (the light anchor rests on its stop)
    let force_n = sim.equality_force(couple).expect("active");
    assert!((force_n - 10.0).abs() < 0.1, "{force_n} N");
    sim.step1().expect("step1");
    assert_eq!(sim.equality_force(couple), None, "rows not yet solved");
    sim.step2().expect("step2");
    assert!(sim.equality_force(couple).is_some());
    sim.data_mut().eq_active_mut()[couple.index()] = false;
    sim.step().expect("step");
    assert_eq!(sim.equality_force(couple), None, "inactive");
}
