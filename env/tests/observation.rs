//! Observations: shapes for every robot, the paper's camera sizes, and the T_o history.

mod common;

use cgp_env::observation::{CameraConfig, ObservationHistory, Sensors, Tactile};
use cgp_env::robot::ROBOTS;

#[test]
fn every_robot_observes_images_tactile_and_state_with_the_right_shapes() {
    for spec in &ROBOTS {
        let mut env = common::load(spec.name);
        let mut sensors = Sensors::new(&env, CameraConfig::default()).expect("sensors");
        let obs = sensors.observe(&mut env).expect("observation");
        assert_eq!(obs.images.len(), 2 * 90 * 160 * 3, "{}", spec.name);
        assert_eq!(obs.state.len(), spec.state_layout().dim());
        let tactile_len = spec.tactile_shape.iter().product::<usize>();
        match (&obs.tactile, spec.name) {
            (Tactile::Array(a), "ur5e_dg5f") => assert_eq!(a.len(), tactile_len),
            (Tactile::Images(i), "panda_allegro") => assert_eq!(i.len(), tactile_len),
            (other, name) => panic!("{name}: unexpected tactile kind {other:?}"),
        }
    }
}

#[test]
fn the_papers_camera_sizes_render() {
    let mut env = common::load("ur5e_dg5f");
    for size in [CameraConfig::PAPER_SIM, CameraConfig::PAPER_REAL] {
        let mut sensors = Sensors::new(&env, size).expect("sensors");
        let obs = sensors.observe(&mut env).expect("observation");
        assert_eq!(obs.images.len(), 2 * size.height * size.width * 3);
        let distinct: std::collections::BTreeSet<&[u8]> = obs.images.chunks_exact(3).collect();
        assert!(distinct.len() > 50, "{size:?}: a nearly uniform frame");
    }
}

#[test]
fn history_pads_with_the_first_observation_and_keeps_the_last_t_o() {
    let mut env = common::load("ur5e_dg5f");
    let mut sensors = Sensors::new(
        &env,
        CameraConfig {
            height: 24,
            width: 32,
        },
    )
    .expect("sensors");
    let mut history = ObservationHistory::new(2);
    assert!(history.is_empty());
    let mut times = Vec::new();
    for _ in 0..3 {
        env.step_policy().expect("stable");
        let obs = sensors.observe(&mut env).expect("observation");
        times.push(obs.time_secs);
        history.push(obs);
        assert_eq!(history.len(), 2);
    }
    let window: Vec<f64> = history.window().map(|o| o.time_secs).collect();
    assert_eq!(window, times[1..].to_vec());
    history.clear();
    history.push(sensors.observe(&mut env).expect("observation"));
    let window: Vec<f64> = history.window().map(|o| o.time_secs).collect();
    assert_eq!(
        window,
        vec![env.sim().time_secs(); 2],
        "padding repeats the first observation"
    );
}
