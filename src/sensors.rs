//! `cgp sensors`: a robot's tactile sensing — the taxel layout with its regions, or the
//! Digit360 sensors — as a table or as JSON; with `--audit`, physical probes pressed on
//! the model measure what the sensors really report (`cgp_env::tactile::audit`); with
//! `--where TASK`, where a task's demos put their contact force ([`crate::sensors_where`]).

use std::process::ExitCode;

use cgp_env::RobotSim;
use cgp_env::observation::TactileSensor;
use clap::Args;
use serde_json::json;

/// Arguments of `cgp sensors`.
#[derive(Debug, Args)]
pub struct SensorsArgs {
    /// The robot.
    #[arg(long, default_value = "ur5e_dg5f", value_parser = crate::choices::robot())]
    pub robot: String,
    /// Print JSON (with every taxel's position, normal and frame for the array).
    #[arg(long)]
    pub json: bool,
    /// Also write a rerun view of the taxel layout (positions, normals, regions) at home.
    #[arg(long)]
    pub rrd: Option<std::path::PathBuf>,
    /// Press probes on every taxel and on the back and sides of every hand geom (taxel
    /// array), or objects of 20 g and 2 kg, a mesh and a flex on every dome (Digit360),
    /// and report what the sensors read.
    #[arg(long)]
    pub audit: bool,
    /// Run this task's demonstrator and report where the robot's contact force went, by
    /// robot geom, what it touched and account column (the first `--episodes` collection
    /// attempts of `cgp collect --seed SEED`).
    #[arg(long = "where", value_name = "TASK", value_parser = crate::choices::task(),
          conflicts_with = "audit")]
    pub where_task: Option<String>,
    /// Demos for `--where`.
    #[arg(long, default_value_t = 5, requires = "where_task",
          value_parser = clap::value_parser!(u64).range(1..))]
    pub episodes: u64,
    /// Collection seed for `--where`.
    #[arg(long, default_value_t = 0, requires = "where_task")]
    pub seed: u64,
    /// Sites printed by `--where` (the largest first; JSON has them all).
    #[arg(long, default_value_t = 15, requires = "where_task")]
    pub top: usize,
}

/// Lists the robot's tactile sensors.
///
/// # Errors
/// An unknown robot or a sensor that cannot be built.
pub fn run(args: &SensorsArgs) -> anyhow::Result<ExitCode> {
    if args.audit {
        return audit(args);
    }
    if let Some(task) = &args.where_task {
        return crate::sensors_where::run(task, args);
    }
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

/// One line per fingertip: the share of a flat plate's force sensed at each angle.
fn print_flat_faces(presses: &[cgp_env::tactile::audit::fingertip::FacePress]) {
    let Some(first) = presses.first() else {
        return;
    };
    let angles: Vec<String> = presses
        .iter()
        .filter(|p| p.region == first.region)
        .map(|p| format!("{:>4.0}", p.angle_deg))
        .collect();
    println!(
        "  a flat plate on each fingertip, share sensed at (deg) {}",
        angles.join(" ")
    );
    let mut regions: Vec<&str> = presses.iter().map(|p| p.region).collect();
    regions.dedup();
    for region in regions {
        let shares: Vec<String> = presses
            .iter()
            .filter(|p| p.region == region)
            .map(|p| format!("{:>4.2}", p.sensed_fraction))
            .collect();
        println!("    {region:<12} {}", shares.join(" "));
    }
}

/// `cgp sensors --audit`.
fn audit(args: &SensorsArgs) -> anyhow::Result<ExitCode> {
    use cgp_env::robot::{TactileKind, robot_spec};
    use cgp_env::tactile::audit::{digit, taxels};
    let spec = robot_spec(&args.robot)?;
    match spec.tactile_kind {
        TactileKind::TaxelArray => {
            let report = taxels::audit(spec)?;
            if args.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
                return Ok(ExitCode::SUCCESS);
            }
            println!(
                "{} taxel audit: {} taxels, a {:.0} mm probe pressed at {} N on each and on {} points off the skin ({} not reachable)",
                report.robot,
                report.taxels,
                report.probe_radius_m * 2e3,
                report.press_force_n,
                report.off_skin_presses,
                report.off_skin_unreachable
            );
            println!("  taxels never lit:          {}", report.never_lit.len());
            for (k, region) in &report.never_lit {
                println!("    taxel {k} ({region})");
            }
            println!("  most negative normal:      {:.3e} N", report.min_normal_n);
            println!(
                "  largest taxel normal:      {:.3} N",
                report.max_taxel_normal_n
            );
            println!(
                "  worst conservation error:  {:.2e} (relative)",
                report.worst_conservation_rel
            );
            println!(
                "  unsensed fraction:         {:.4} on the skin, {:.4} off it ({} off-skin presses lit a taxel)",
                report.on_skin_unsensed_fraction,
                report.off_skin_unsensed_fraction,
                report.off_skin_leaks.len()
            );
            for p in &report.object_presses {
                println!(
                    "  {:<4} on {:<15} {:>3} taxels lit, {:.2} N sensed, {} without geometry",
                    p.object, p.region, p.lit_taxels, p.sensed_n, p.unmodelled_contacts
                );
            }
            print_flat_faces(&report.flat_faces);
        }
        TactileKind::Digit360 => {
            let report = digit::audit(spec)?;
            if args.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
                return Ok(ExitCode::SUCCESS);
            }
            println!(
                "{} Digit360 audit: objects pressed on each dome",
                report.robot
            );
            println!(
                "  {:<7} {:<13} {:>6} {:>9} {:>9} {:>7}",
                "sensor", "object", "force", "read (N)", "depth mm", "px"
            );
            for p in &report.presses {
                println!(
                    "  {:<7} {:<13} {:>6.1} {:>9.3} {:>9.3} {:>7}",
                    p.sensor,
                    p.object,
                    p.force_n,
                    p.read_normal_n,
                    p.max_depth_m * 1e3,
                    p.image_px
                );
            }
            println!(
                "  depth, 20 g vs 2 kg at the same force: worst {:.1} % apart",
                report.worst_mass_depth_rel * 100.0
            );
            println!(
                "  mesh images: {}, flex images: {}; shear changes {} px held, {} px sliding",
                report.mesh_imaged,
                report.flex_imaged,
                report.sheared_vs_static_px,
                report.sliding_vs_static_px
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
