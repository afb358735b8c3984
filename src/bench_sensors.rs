//! `cgp bench sensors`: the cost of sensing, measured in contact.
//!
//! - tactile array: `TaxelArray::compute` per control step as a ratio to the control step
//!   (`mj_step` + controller) it follows, with the DG-5F pressed onto the table;
//! - the same in the scenes that touch meshes and flex: along the first egg and dish-wipe
//!   demonstration, the synthesis at every policy step against the control step;
//! - Digit360: frame time per sensor, with the Allegro's domes pressed onto the table and
//!   without contact;
//! - cameras: one RGB frame at the CPU default (90 × 160) and at the paper's sizes;
//! - the geometry queries both tactile sensors use: one MuJoCo ray cast against a finger
//!   capsule, a palm box, an egg shell fragment (mesh) and the dish-wipe sponge (flex).

use std::process::ExitCode;
use std::time::Instant;

use cgp_env::RobotSim;
use cgp_env::observation::CameraConfig;
use cgp_env::render::{OffscreenCamera, View};
use cgp_env::tactile::{Digit360Array, Digit360Config, TaxelArray};
use clap::Args;
use serde_json::json;

use crate::stats::median;

/// Arguments of `cgp bench sensors`.
#[derive(Debug, Args)]
pub struct SensorBenchArgs {
    /// Control steps (tactile array) or frames (Digit360, cameras) per repeat.
    #[arg(long, default_value_t = 500)]
    pub steps: usize,
    /// Repeats; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs the sensing benchmarks.
///
/// # Errors
/// A model, sensor or renderer that cannot be set up, or a divergence.
pub fn run(args: &SensorBenchArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.steps > 0 && args.repeats > 0,
        "--steps and --repeats must be positive"
    );
    let tactile = tactile_array(args)?;
    let in_tasks = tactile_in_tasks()?;
    let digit = digit360(args)?;
    let cameras = cameras(args)?;
    let rays = ray_queries(args)?;
    let report = json!({"tactile_array": tactile, "tactile_array_in_tasks": in_tasks, "digit360": digit, "cameras": cameras, "ray_queries": rays});
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "tactile array (DG-5F on the table, {} contacts, {} lit taxels): compute {:.2} us, control step {:.2} us, ratio {:.3}",
            tactile["contacts"],
            tactile["lit_taxels"],
            tactile["compute_us"].as_f64().unwrap_or(0.0),
            tactile["step_us"].as_f64().unwrap_or(0.0),
            tactile["ratio"].as_f64().unwrap_or(0.0)
        );
        println!(
            "digit360 (72x72): {:.3} ms per sensor in contact ({} domes touching), {:.3} ms without contact",
            digit["contact_ms_per_sensor"].as_f64().unwrap_or(0.0),
            digit["sensors_in_contact"],
            digit["free_ms_per_sensor"].as_f64().unwrap_or(0.0)
        );
        for t in in_tasks.as_array().into_iter().flatten() {
            println!(
                "tactile array in {} (demonstrator, {} policy steps in contact, up to {} sensed contacts): compute median {:.1} us, max {:.1} us, control step {:.2} us, worst ratio {:.3}",
                t["task"].as_str().unwrap_or(""),
                t["steps_in_contact"],
                t["max_sensed_contacts"],
                t["median_compute_us"].as_f64().unwrap_or(0.0),
                t["max_compute_us"].as_f64().unwrap_or(0.0),
                t["step_us"].as_f64().unwrap_or(0.0),
                t["worst_ratio"].as_f64().unwrap_or(0.0)
            );
        }
        for r in rays.as_array().into_iter().flatten() {
            println!(
                "ray query against a {} ({}): {:.0} ns per ray",
                r["surface"].as_str().unwrap_or(""),
                r["what"].as_str().unwrap_or(""),
                r["ns_per_ray"].as_f64().unwrap_or(0.0)
            );
        }
        for c in cameras.as_array().into_iter().flatten() {
            println!(
                "camera {} {}x{}: {:.3} ms per frame",
                c["camera"].as_str().unwrap_or(""),
                c["height"],
                c["width"],
                c["ms_per_frame"].as_f64().unwrap_or(0.0)
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Lowers the hand 0.2 m below home, onto the table, and lets it settle for 1.5 s.
fn press_on_table(env: &mut RobotSim) -> anyhow::Result<()> {
    env.reset_home();
    let mut target = env.controller().target().clone();
    target.ee_pos.z -= 0.2;
    env.set_target(target);
    for _ in 0..750 {
        env.step()?;
    }
    Ok(())
}

fn tactile_array(args: &SensorBenchArgs) -> anyhow::Result<serde_json::Value> {
    let mut env = RobotSim::load("ur5e_dg5f")?;
    press_on_table(&mut env)?;
    let mut array = TaxelArray::dg5f(env.sim())?;
    let (mut steps, mut computes) = (Vec::new(), Vec::new());
    for _ in 0..args.repeats {
        let (mut step_secs, mut compute_secs) = (0.0, 0.0);
        for _ in 0..args.steps {
            let t0 = Instant::now();
            env.step()?;
            let t1 = Instant::now();
            array.compute(env.sim());
            compute_secs += t1.elapsed().as_secs_f64();
            step_secs += (t1 - t0).as_secs_f64();
        }
        steps.push(step_secs / args.steps as f64);
        computes.push(compute_secs / args.steps as f64);
    }
    let (step, compute) = (median(&mut steps), median(&mut computes));
    let lit_taxels = array.forces().iter().filter(|f| **f != [0.0; 3]).count();
    Ok(
        json!({"step_us": step * 1e6, "compute_us": compute * 1e6, "ratio": compute / step, "contacts": env.sim().data().contact().len(), "lit_taxels": lit_taxels}),
    )
}

fn digit360(args: &SensorBenchArgs) -> anyhow::Result<serde_json::Value> {
    let mut env = RobotSim::load("panda_allegro")?;
    let mut array = Digit360Array::allegro(env.sim(), Digit360Config::default())?;
    let frames = args.steps.div_ceil(10).max(5);
    let time = |env: &RobotSim, array: &mut Digit360Array| {
        let mut samples: Vec<f64> = (0..args.repeats)
            .map(|_| {
                let t0 = Instant::now();
                for _ in 0..frames {
                    array.render(env.sim());
                }
                t0.elapsed().as_secs_f64() / frames as f64 / 4.0
            })
            .collect();
        median(&mut samples)
    };
    env.reset_home();
    let free = time(&env, &mut array);
    press_on_table(&mut env)?;
    let gels: Vec<i32> = cgp_env::tactile::DIGIT360_FINGERS
        .iter()
        .filter_map(|f| env.sim().geom_id(&format!("digit360_{f}_gel")).ok())
        .map(|g| g.index() as i32)
        .collect();
    let touching = gels
        .iter()
        .filter(|&&g| {
            env.sim()
                .data()
                .contact()
                .iter()
                .any(|c| c.geom1 == g || c.geom2 == g)
        })
        .count();
    let contact = time(&env, &mut array);
    Ok(
        json!({"contact_ms_per_sensor": contact * 1e3, "free_ms_per_sensor": free * 1e3, "sensors_in_contact": touching}),
    )
}

fn cameras(args: &SensorBenchArgs) -> anyhow::Result<serde_json::Value> {
    let mut env = RobotSim::load("ur5e_dg5f")?;
    env.reset_home();
    let frames = args.steps.div_ceil(10).max(5);
    let mut rows = Vec::new();
    for (label, size) in [
        ("default", CameraConfig::default()),
        ("paper_sim", CameraConfig::PAPER_SIM),
        ("paper_real", CameraConfig::PAPER_REAL),
    ] {
        let id = env.sim().camera_id("agentview")?;
        let mut cam = OffscreenCamera::new(env.sim(), View::Fixed(id), size.width, size.height)?;
        cam.render(env.sim_mut())?;
        let mut samples = Vec::new();
        for _ in 0..args.repeats {
            let t0 = Instant::now();
            for _ in 0..frames {
                cam.render(env.sim_mut())?;
            }
            samples.push(t0.elapsed().as_secs_f64() / frames as f64);
        }
        rows.push(json!({"camera": label, "height": size.height, "width": size.width, "ms_per_frame": median(&mut samples) * 1e3}));
    }
    Ok(json!(rows))
}

/// Time per ray cast of `cgp_env::tactile::query::ray` against one surface of each kind:
/// rays from 64 points on a 3 cm sphere around the surface's centre, aimed at it.
fn ray_queries(args: &SensorBenchArgs) -> anyhow::Result<serde_json::Value> {
    use cgp_env::tactile::query::{Surface, ray};
    use nalgebra::Vector3;
    let scene = |name: &str| -> anyhow::Result<cgp_env::Sim> {
        Ok(cgp_env::Sim::from_file(
            cgp_env::robot::assets_dir().join(name),
        )?)
    };
    let egg = scene("scenes/egg.xml")?;
    let dish = scene("scenes/dish_wipe.xml")?;
    let cases: Vec<(&str, &str, &cgp_env::Sim, Surface)> = vec![
        (
            "capsule",
            "rl_dg_2_2_col",
            &egg,
            Surface::Geom(egg.geom_id("rl_dg_2_2_col")?.index()),
        ),
        (
            "box",
            "rl_dg_palm_col_a",
            &egg,
            Surface::Geom(egg.geom_id("rl_dg_palm_col_a")?.index()),
        ),
        (
            "mesh",
            "egg_frag_0_geom",
            &egg,
            Surface::Geom(egg.geom_id("egg_frag_0_geom")?.index()),
        ),
        ("flex", "sponge", &dish, Surface::Flex(0)),
    ];
    let mut rows = Vec::new();
    for (surface, what, sim, target) in cases {
        let centre = match target {
            Surface::Geom(g) => Vector3::from(sim.data().geom_xpos()[g]),
            Surface::Flex(f) => {
                let (adr, n) = (
                    sim.model().flex_vertadr()[f] as usize,
                    sim.model().flex_vertnum()[f] as usize,
                );
                (adr..adr + n)
                    .map(|v| Vector3::from(sim.data().flexvert_xpos()[v]))
                    .sum::<Vector3<f64>>()
                    / n as f64
            }
        };
        let origins: Vec<Vector3<f64>> = (0..64)
            .map(|i| {
                let (a, b) = (i as f64 * 2.399, (i as f64 + 0.5) / 64.0 * 2.0 - 1.0);
                let r = (1.0 - b * b).sqrt();
                centre + Vector3::new(r * a.cos(), r * a.sin(), b) * 0.03
            })
            .collect();
        let mut hits = 0;
        let mut samples = Vec::new();
        for _ in 0..args.repeats {
            let t0 = Instant::now();
            for _ in 0..args.steps.max(10) / 10 {
                for o in &origins {
                    let d = (centre - o).normalize();
                    hits += usize::from(matches!(
                        ray(sim, target, o, &d),
                        cgp_env::tactile::query::Hit::At(_)
                    ));
                }
            }
            samples.push(
                t0.elapsed().as_secs_f64() / (origins.len() * (args.steps.max(10) / 10)) as f64,
            );
        }
        anyhow::ensure!(
            hits > 0,
            "no ray hit the {surface} {what}: the benchmark measures nothing"
        );
        rows.push(
            json!({"surface": surface, "what": what, "ns_per_ray": median(&mut samples) * 1e9}),
        );
    }
    Ok(json!(rows))
}

/// Taxel synthesis along the first demonstration of the egg (mesh shell fragments) and
/// dish-wipe (flex sponge) tasks: timed after every policy step that has a sensed
/// contact, against the control step (one physics step with the controller) of that scene.
fn tactile_in_tasks() -> anyhow::Result<serde_json::Value> {
    use cgp_tasks::{Status, TaskEnv, TaskEnvOptions, episode_seed};
    /// Timed repeats of each synthesis (the median is kept).
    const REPEATS: usize = 5;
    let mut rows = Vec::new();
    for task in ["egg", "dish-wipe"] {
        let mut env = TaskEnv::new(task, &TaskEnvOptions::default())?;
        let seed = episode_seed(0, 0);
        env.reset(seed)?;
        let mut demo = env.demonstrator(seed);
        let mut array = TaxelArray::dg5f(env.env().sim())?;
        let per_policy = env.env().controller().steps_per_policy();
        let (mut computes, mut steps, mut max_contacts) = (Vec::new(), Vec::new(), 0);
        while *env.status() == Status::Running {
            let target = demo.act(env.env(), env.policy_steps());
            let t0 = Instant::now();
            env.step(target)?;
            steps.push(t0.elapsed().as_secs_f64() / per_policy as f64);
            array.compute(env.env().sim());
            if array.diagnostics().sensed_contacts == 0 {
                continue;
            }
            max_contacts = max_contacts.max(array.diagnostics().sensed_contacts);
            let mut samples: Vec<f64> = (0..REPEATS)
                .map(|_| {
                    let t = Instant::now();
                    array.compute(env.env().sim());
                    t.elapsed().as_secs_f64()
                })
                .collect();
            computes.push(median(&mut samples));
        }
        anyhow::ensure!(
            !computes.is_empty(),
            "the {task} demonstration never touched the skin"
        );
        let step = median(&mut steps);
        let max = computes.iter().copied().fold(0.0, f64::max);
        rows.push(json!({"task": task, "steps_in_contact": computes.len(), "max_sensed_contacts": max_contacts,
            "median_compute_us": median(&mut computes) * 1e6, "max_compute_us": max * 1e6,
            "step_us": step * 1e6, "worst_ratio": max / step}));
    }
    Ok(json!(rows))
}
