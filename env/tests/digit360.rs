//! Simulated Digit360: the no-contact frame is the background, a press makes a blob
//! centred on the projected contact point, a deeper press a larger blob; deterministic.

mod common;

use cgp_env::RobotSim;
use cgp_env::robot::robot_spec;
use cgp_env::tactile::{DIGIT360_FINGERS, Digit360Array, Digit360Config};
use nalgebra::Vector3;

const PROBE_RADIUS_M: f64 = 0.006;
/// A pixel belongs to the blob when a channel differs from the background by more than this.
const BLOB_THRESHOLD: u8 = 6;

/// The Panda + Allegro scene with a probe 1 cm off the index dome, 35° off its axis.
/// Returns the env, the probe's start, and the press direction (into the gel, world).
fn press_scene() -> (RobotSim, Vector3<f64>, Vector3<f64>) {
    let spec = robot_spec("panda_allegro").expect("registered");
    let home = common::load(spec.name);
    let sim = home.sim();
    let lens = sim.site_id("digit360_index_lens").expect("lens");
    let o = Vector3::from(sim.data().site_xpos()[lens.index()]);
    let r = cgp_env::rotation::rotation_from_xmat(&sim.data().site_xmat()[lens.index()]);
    // The dome's hemisphere centre is 12.4 mm above the lens on the sensor axis.
    let centre = o + r * Vector3::new(0.0, 0.0, 0.0124);
    let a = 35f64.to_radians();
    let dir = r * Vector3::new(a.sin(), 0.0, a.cos());
    let start = centre + dir * (0.012 + PROBE_RADIUS_M + 0.01);
    let env = common::scene_with_probe(spec, start, PROBE_RADIUS_M);
    (env, start, -dir)
}

/// Presses `depth_m` past first touch and holds; returns the last index-sensor image,
/// the projected contact point and the array.
fn press(depth_m: f64) -> (Vec<u8>, (f64, f64), Digit360Array) {
    let (mut env, start, into) = press_scene();
    let mut array = Digit360Array::allegro(env.sim(), Digit360Config::default()).expect("sensors");
    let dt = env.sim().timestep_secs();
    let steps = (0.8 / dt) as usize;
    for k in 1..=steps {
        let travel = (0.01 + depth_m) * (k as f64 / (steps / 2) as f64).min(1.0);
        common::drive_probe(&mut env, start, start + into * travel);
    }
    let frame = array.render(env.sim()).to_vec();
    let gel = env
        .sim()
        .geom_id("digit360_index_gel")
        .expect("gel")
        .index() as i32;
    let contact = env
        .sim()
        .data()
        .contact()
        .iter()
        .find(|c| c.geom1 == gel || c.geom2 == gel)
        .map(|c| Vector3::from(c.pos))
        .expect("the probe touches the dome");
    let projected = array.project(env.sim(), 0, &contact).expect("in view");
    let n = array.config().width * array.config().height * 3;
    (frame[..n].to_vec(), projected, array)
}

/// Blob pixels (differing from the background) and their centroid, in pixel coordinates.
fn blob(image: &[u8], background: &[u8], width: usize) -> (usize, (f64, f64)) {
    let mut count = 0;
    let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
    for (k, (px, bg)) in image
        .chunks_exact(3)
        .zip(background.chunks_exact(3))
        .enumerate()
    {
        let diff = px
            .iter()
            .zip(bg)
            .map(|(a, b)| a.abs_diff(*b))
            .max()
            .unwrap_or(0);
        if diff > BLOB_THRESHOLD {
            count += 1;
            let w = f64::from(diff);
            sx += w * ((k % width) as f64 + 0.5);
            sy += w * ((k / width) as f64 + 0.5);
            sw += w;
        }
    }
    (
        count,
        if sw > 0.0 {
            (sx / sw, sy / sw)
        } else {
            (f64::NAN, f64::NAN)
        },
    )
}

#[test]
fn the_no_contact_frame_is_the_background() {
    let mut env = common::load("panda_allegro");
    common::run_secs(&mut env, 0.2);
    let mut array = Digit360Array::allegro(env.sim(), Digit360Config::default()).expect("sensors");
    let background = array.background().to_vec();
    assert_eq!(background.len(), 72 * 72 * 3);
    let frames = array.render(env.sim()).to_vec();
    assert_eq!(frames.len(), DIGIT360_FINGERS.len() * 72 * 72 * 3);
    for chunk in frames.chunks_exact(background.len()) {
        assert!(
            chunk == background.as_slice(),
            "a sensor without contact differs from the background"
        );
    }
}

#[test]
fn a_press_makes_a_blob_at_the_contact_and_deeper_is_larger() {
    let (shallow, projected, array) = press(0.002);
    let background = array.background().to_vec();
    let (n_shallow, centroid) = blob(&shallow, &background, 72);
    eprintln!(
        "shallow press: {n_shallow} px, centroid {centroid:?}, projected contact {projected:?}"
    );
    assert!(n_shallow > 5, "the press must show");
    let offset = ((centroid.0 - projected.0).powi(2) + (centroid.1 - projected.1).powi(2)).sqrt();
    assert!(
        offset <= 3.0,
        "blob centred {offset:.2} px from the projected contact point"
    );
    let (deep, _, _) = press(0.006);
    let (n_deep, _) = blob(&deep, &background, 72);
    eprintln!("deep press: {n_deep} px");
    assert!(
        n_deep > n_shallow,
        "a deeper press makes a larger blob ({n_deep} vs {n_shallow})"
    );
}

#[test]
fn frames_are_identical_across_runs_and_thread_counts() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| press(0.003).0)
    };
    let (a, b, c) = (run(1), run(2), run(1));
    assert!(a == b && a == c);
}

#[test]
fn bad_settings_name_the_field() {
    let env = common::load("panda_allegro");
    let err = Digit360Array::allegro(
        env.sim(),
        Digit360Config {
            fov_deg: 400.0,
            ..Digit360Config::default()
        },
    )
    .expect_err("bad fov");
    assert!(err.to_string().contains("fov_deg"), "{err}");
}
