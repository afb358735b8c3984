//! `cgp sensors`: a robot's tactile sensing — the taxel layout with its regions, or the
//! Digit360 sensors — as a table or as JSON.

use std::process::ExitCode;

use cgp_env::RobotSim;
use cgp_env::observation::TactileSensor;
use clap::Args;
use serde_json::json;

/// Arguments of `cgp sensors`.
#[derive(Debug, Args)]
pub struct SensorsArgs {
    /// The robot.
    #[arg(long, default_value = "ur5e_dg5f")]
    pub robot: String,
    /// Print JSON (with every taxel's position, normal and frame for the array).
    #[arg(long)]
    pub json: bool,
    /// Also write a rerun view of the taxel layout (positions, normals, regions) at home.
    #[arg(long)]
    pub rrd: Option<std::path::PathBuf>,
}

/// Lists the robot's tactile sensors.
///
/// # Errors
/// An unknown robot or a sensor that cannot be built.
pub fn run(args: &SensorsArgs) -> anyhow::Result<ExitCode> {
    let env = RobotSim::load(&args.robot)?;
    let tactile = TactileSensor::for_robot(&env)?;
    if let (Some(path), TactileSensor::Array(array)) = (&args.rrd, &tactile) {
        let rec = rerun::RecordingStreamBuilder::new("cgp_taxel_layout").save(path)?;
        crate::viz::log_taxel_layout(&rec, env.sim(), array)?;
        rec.flush_blocking()?;
        eprintln!(
            "wrote {} (open with rerun-sdk 0.36.0: rerun {})",
            path.display(),
            path.display()
        );
    }
    let report = match &tactile {
        TactileSensor::Array(array) => {
            let layout = array.layout();
            let regions: Vec<_> = layout
                .regions
                .iter()
                .map(|r| json!({"name": r.name, "geom": r.geom_name, "taxels": r.taxels.len(), "first": r.taxels.start}))
                .collect();
            json!({
                "robot": args.robot, "kind": "taxel_array", "taxels": layout.len(), "shape": [layout.len(), 3],
                "components": ["normal_n", "shear_x_n", "shear_y_n"], "frame": "per taxel: normal (outward), t1 (towards the fingertip), t2 = normal x t1",
                "regions": regions, "layout": layout.taxels,
            })
        }
        TactileSensor::Digit360(array) => {
            let c = array.config();
            let list: Vec<_> = cgp_env::tactile::DIGIT360_FINGERS
                .iter()
                .map(|f| json!({"name": f, "gel_geom": format!("digit360_{f}_gel"), "lens_site": format!("digit360_{f}_lens"), "height": c.height, "width": c.width, "channels": 3}))
                .collect();
            json!({"robot": args.robot, "kind": "digit360", "sensors": list, "shape": [list.len(), c.height, c.width, 3], "config": c})
        }
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{} tactile sensing: {} {}",
        args.robot, report["kind"], report["shape"]
    );
    if let Some(regions) = report["regions"].as_array() {
        for r in regions {
            println!(
                "  {:<16} {:<20} {:>4} taxels",
                r["name"].as_str().unwrap_or(""),
                r["geom"].as_str().unwrap_or(""),
                r["taxels"]
            );
        }
    }
    if let Some(list) = report["sensors"].as_array() {
        for s in list {
            println!(
                "  {:<8} {}x{}x3 (gel {})",
                s["name"].as_str().unwrap_or(""),
                s["height"],
                s["width"],
                s["gel_geom"].as_str().unwrap_or("")
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
