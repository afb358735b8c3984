//! `cgp demo`: a short headless simulation. Five primitives fall onto a table; the
//! demo steps the physics, checks that everything came to rest on the table, prints the
//! throughput and renders the agent view to a PNG.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use cgp_env::render::{OffscreenCamera, View};
use cgp_env::{BodyId, Sim};
use clap::Args;

/// The demo scene, compiled into the binary so the demo runs from anywhere.
const DEMO_MJCF: &str = include_str!("../assets/scenes/demo_drop.xml");
/// The falling bodies of the demo scene.
const OBJECTS: [&str; 5] = ["box", "ball", "capsule", "cylinder", "egg"];
/// Height of the table top's upper face in the demo scene, in metres.
const TABLE_TOP_Z_M: f64 = 0.75;
/// A body whose linear speed is below this is at rest.
const REST_SPEED_M_PER_S: f64 = 0.01;

/// Arguments of `cgp demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Simulated time to run, in seconds.
    #[arg(long, default_value_t = 2.0)]
    pub duration_secs: f64,
    /// Where to write the rendered agent view.
    #[arg(long, default_value = "out/demo.png")]
    pub png: PathBuf,
    /// Rendered image width in pixels (at most 320).
    #[arg(long, default_value_t = 320)]
    pub width: usize,
    /// Rendered image height in pixels (at most 240).
    #[arg(long, default_value_t = 240)]
    pub height: usize,
}

/// Runs the demo; exits non-zero if an object did not come to rest on the table.
///
/// # Errors
/// A bad argument, a divergence, a rendering failure or an unwritable PNG path.
pub fn run(args: &DemoArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.duration_secs.is_finite() && args.duration_secs > 0.0,
        "--duration-secs must be a positive number of seconds, got {}",
        args.duration_secs
    );
    let mut sim = Sim::from_xml_str(DEMO_MJCF).context("loading the demo scene")?;
    let bodies = OBJECTS.map(|name| sim.body_id(name));
    let bodies: Vec<BodyId> = bodies.into_iter().collect::<Result<_, _>>()?;
    // The camera first: an image size the offscreen buffer cannot hold fails before any
    // simulation.
    let camera = sim.camera_id("agentview")?;
    let mut cam = OffscreenCamera::new(&sim, View::Fixed(camera), args.width, args.height)?;
    let steps = (args.duration_secs / sim.timestep_secs()).round() as usize;
    let start = Instant::now();
    sim.step_n(steps).context("stepping the demo scene")?;
    let wall_secs = start.elapsed().as_secs_f64();
    println!(
        "simulated {:.2} s ({steps} steps of {} ms) in {:.1} ms: {:.0} steps/s",
        sim.time_secs(),
        sim.timestep_secs() * 1e3,
        wall_secs * 1e3,
        steps as f64 / wall_secs.max(1e-9)
    );
    let mut at_rest = 0;
    for (name, body) in OBJECTS.iter().zip(&bodies) {
        let z_m = sim.data().xpos()[body.index()][2];
        let speed = body_speed(&sim, *body);
        let resting = z_m > TABLE_TOP_Z_M && speed < REST_SPEED_M_PER_S;
        at_rest += usize::from(resting);
        println!(
            "  {name:<9} z = {z_m:.3} m, speed = {speed:.4} m/s{}",
            if resting {
                ""
            } else {
                "  (not at rest on the table)"
            }
        );
    }
    println!("{at_rest}/{} objects at rest on the table", OBJECTS.len());
    cam.render(&mut sim)?;
    if let Some(dir) = args.png.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    cam.save_png(&args.png)?;
    println!(
        "wrote {} ({}x{})",
        args.png.display(),
        args.width,
        args.height
    );
    Ok(if at_rest == OBJECTS.len() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Linear speed of a free body's centre, from its free joint's qvel.
fn body_speed(sim: &Sim, body: BodyId) -> f64 {
    let model = sim.model();
    let dof = model.body_dofadr()[body.index()];
    let Ok(dof) = usize::try_from(dof) else {
        return 0.0;
    };
    let qvel = sim.data().qvel();
    qvel.get(dof..dof + 3)
        .map_or(0.0, |v| v.iter().map(|x| x * x).sum::<f64>().sqrt())
}
