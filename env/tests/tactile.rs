//! The DG-5F taxel array: layout, force conservation in a scripted press-and-slide,
//! locality, shear direction, zeros without contact, and determinism.

mod common;

use cgp_env::RobotSim;
use cgp_env::robot::robot_spec;
use cgp_env::tactile::audit::taxels::{conservation_error, mujoco_contact_force};
use cgp_env::tactile::{DG5F_TAXELS, TaxelArray};
use nalgebra::Vector3;

const PROBE_RADIUS_M: f64 = 0.008;

/// The DG-5F scene with a sphere probe 1 cm off the middle of the index proximal phalanx.
/// The probe is a dynamic body on three slide joints (so MuJoCo sees its velocity and
/// friction acts on real slip), driven along its path by a PD force. Returns the env,
/// the array, the probe's start, and the press point's normal and t1 (world).
fn press_scene() -> (
    RobotSim,
    TaxelArray,
    Vector3<f64>,
    Vector3<f64>,
    Vector3<f64>,
) {
    let spec = robot_spec("ur5e_dg5f").expect("registered");
    let home = common::load(spec.name);
    let array = TaxelArray::dg5f(home.sim()).expect("layout");
    let mid = array
        .layout()
        .central_taxel(home.sim(), "index_proximal")
        .expect("region");
    let frames = array.layout().world_frames(home.sim());
    let [p, n, t1, _] = frames[mid];
    let start = p + n * (PROBE_RADIUS_M + 0.01);
    let env = common::scene_with_probe(spec, start, PROBE_RADIUS_M);
    let array = TaxelArray::dg5f(env.sim()).expect("layout");
    (env, array, start, n, t1)
}

/// Press 2 mm deep over 0.5 s, hold 0.3 s, slide 4 mm along the finger over 0.3 s
/// (`slide` = +1 distally, −1 proximally). Calls `check` after every step with the phase
/// (0 press, 1 hold, 2 slide) and the progress through it.
fn press_and_slide(
    slide: f64,
    mut check: impl FnMut(&RobotSim, &TaxelArray, usize, f64),
) -> Vec<Vec<[f64; 3]>> {
    let (mut env, mut array, start, n, t1) = press_scene();
    let dt = env.sim().timestep_secs();
    let travel = 0.01 + 0.002;
    let mut frames = Vec::new();
    let phases = [(0.5, 0usize), (0.3, 1), (0.3, 2)];
    let mut pos = start;
    for (secs, phase) in phases {
        let steps = (secs / dt).round() as usize;
        for k in 1..=steps {
            let a = k as f64 / steps as f64;
            pos = match phase {
                0 => start - n * (travel * a),
                1 => pos,
                _ => start - n * travel + t1 * (slide * 0.004 * a),
            };
            common::drive_probe(&mut env, start, pos);
            array.compute(env.sim());
            check(&env, &array, phase, a);
            frames.push(array.forces().to_vec());
        }
    }
    frames
}

#[test]
fn the_layout_has_748_taxels_on_the_geom_surfaces() {
    let env = common::load("ur5e_dg5f");
    let array = TaxelArray::dg5f(env.sim()).expect("layout");
    let layout = array.layout();
    assert_eq!(layout.len(), DG5F_TAXELS);
    assert_eq!(layout.regions.len(), 23);
    for t in &layout.taxels {
        let n = Vector3::from(t.normal);
        let t1 = Vector3::from(t.t1);
        assert!((n.norm() - 1.0).abs() < 1e-9 && (t1.norm() - 1.0).abs() < 1e-9);
        assert!(n.dot(&t1).abs() < 1e-9, "tangent frames are orthonormal");
    }
    // Deterministic: generated twice, identical.
    assert_eq!(
        TaxelArray::dg5f(env.sim()).expect("layout").layout(),
        layout
    );
}

#[test]
fn no_contact_gives_all_zeros() {
    let mut env = common::load("ur5e_dg5f");
    common::run_secs(&mut env, 0.5);
    let mut array = TaxelArray::dg5f(env.sim()).expect("layout");
    assert!(array.compute(env.sim()).iter().flatten().all(|&v| v == 0.0));
}

#[test]
fn taxel_forces_sum_to_mujocos_contact_force_per_geom() {
    let mut checked = 0;
    let mut worst_rel: f64 = 0.0;
    let mut worst_total: f64 = 0.0;
    press_and_slide(1.0, |env, array, _, _| {
        worst_rel = worst_rel.max(conservation_error(env.sim(), array));
        // Sensed + unsensed is everything MuJoCo puts on the sensorised geoms.
        let d = array.diagnostics();
        let mujoco: f64 = array
            .layout()
            .regions
            .iter()
            .flat_map(|r| {
                let g = r.geom.index() as i32;
                env.sim()
                    .data()
                    .contact()
                    .iter()
                    .enumerate()
                    .filter(move |(_, c)| c.geom1 == g || c.geom2 == g)
                    .map(|(i, _)| mujoco_contact_force(env.sim(), i).norm())
                    .collect::<Vec<_>>()
            })
            .sum();
        if mujoco > 1e-6 {
            checked += 1;
            let ours = d.sensed_force_n + d.unsensed_force_n;
            worst_total = worst_total.max((ours - mujoco).abs() / mujoco);
        }
    });
    eprintln!(
        "conservation: {checked} steps in contact, worst relative error per region {worst_rel:.2e}, of the total {worst_total:.2e}"
    );
    assert!(
        checked > 300,
        "the probe must be in contact for most of the run ({checked})"
    );
    assert!(worst_rel <= 1e-9, "worst relative error {worst_rel}");
    assert!(
        worst_total <= 1e-9,
        "sensed + unsensed off by {worst_total}"
    );
}

#[test]
fn a_press_lights_only_that_phalanx_peaking_nearest_the_contact_and_shear_follows_the_slide() {
    for slide in [1.0, -1.0] {
        let (mut pressed, mut slid) = (0, 0);
        press_and_slide(slide, |env, array, phase, progress| {
            let layout = array.layout();
            let region = layout
                .regions
                .iter()
                .find(|r| r.name == "index_proximal")
                .expect("region");
            let forces = array.forces();
            let lit: Vec<usize> = (0..layout.len())
                .filter(|&k| forces[k] != [0.0; 3])
                .collect();
            if lit.is_empty() {
                return;
            }
            assert!(
                lit.iter().all(|k| region.taxels.contains(k)),
                "only the pressed phalanx lights: {lit:?}"
            );
            if phase == 1 {
                pressed += 1;
                let g = region.geom.index() as i32;
                let contact = env
                    .sim()
                    .data()
                    .contact()
                    .iter()
                    .find(|c| c.geom1 == g || c.geom2 == g)
                    .expect("contact");
                let frames = layout.world_frames(env.sim());
                let dist = |k: usize| (frames[k][0] - Vector3::from(contact.pos)).norm();
                let nearest = region
                    .taxels
                    .clone()
                    .min_by(|&a, &b| dist(a).total_cmp(&dist(b)))
                    .expect("taxels");
                let peak = region
                    .taxels
                    .clone()
                    .max_by(|&a, &b| forces[a][0].total_cmp(&forces[b][0]))
                    .expect("taxels");
                assert_eq!(peak, nearest, "peak at the taxel nearest the contact");
                assert!(forces[peak][0] > 0.0, "compressive normal is positive");
            }
            if phase == 2 && progress > 0.5 {
                slid += 1;
                // Every lit taxel is dragged along the slide: shear-x (t1, towards the tip)
                // has the slide's sign.
                for &k in &lit {
                    assert!(
                        forces[k][1] * slide > 0.0,
                        "slide {slide} at {progress:.2}: taxel {k} shear-x {} of {:?}",
                        forces[k][1],
                        lit.iter().map(|&k| forces[k]).collect::<Vec<_>>()
                    );
                }
            }
        });
        assert!(
            pressed > 100 && slid > 50,
            "slide {slide}: {pressed} pressed, {slid} sliding steps"
        );
    }
}

#[test]
fn outputs_are_identical_across_runs_and_thread_counts() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| press_and_slide(1.0, |_, _, _, _| {}))
    };
    let one = run(1);
    let two = run(2);
    assert!(one == two, "taxel forces differ between 1 and 2 threads");
    assert!(one.iter().flatten().flatten().any(|&v| v != 0.0));
}

#[test]
fn the_noise_model_is_off_by_default_and_seeded_when_on() {
    use cgp_env::tactile::{NoiseConfig, TactileConfig, dg5f_regions};
    let env = common::load("ur5e_dg5f");
    assert_eq!(TactileConfig::default().noise, None);
    let noisy = TactileConfig {
        noise: Some(NoiseConfig {
            std_n: 0.01,
            relative: 0.05,
            seed: 3,
        }),
        ..TactileConfig::default()
    };
    let mut a = TaxelArray::new(env.sim(), &dg5f_regions(), noisy.clone()).expect("layout");
    let mut b = TaxelArray::new(env.sim(), &dg5f_regions(), noisy).expect("layout");
    let fa = a.compute(env.sim()).to_vec();
    assert_eq!(fa, b.compute(env.sim()).to_vec(), "same seed, same noise");
    let sd = (fa.iter().flatten().map(|v| v * v).sum::<f64>() / (3.0 * fa.len() as f64)).sqrt();
    assert!((sd - 0.01).abs() < 0.001, "noise floor std {sd}");
    a.reset_noise(4);
    assert_ne!(
        fa,
        a.compute(env.sim()).to_vec(),
        "another seed, other noise"
    );
}
