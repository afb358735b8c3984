//! `cgp replay`: a stored demo episode as a rerun recording — both cameras, the tactile
//! signal (DG-5F taxels placed on the hand from the stored state and coloured by force,
//! plus the normal force per taxel as a bar chart; or the four Digit360 images), and the
//! target a_t against the actual state x_t (the gap is the compliance under contact).
//!
//! Entity paths as in [`crate::viz`], plus `compare/ee_pos/<axis>/{actual,target}`,
//! `compare/hand/<joint>/{actual,target}`, `compare/ee_rot_err_deg`, `world/ee/{actual,
//! target}` and `tactile/normal_force_n`.

use std::ops::Range;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use cgp_data::Dataset;
use cgp_env::RobotSim;
use cgp_env::observation::CAMERAS;
use cgp_env::robot::{RobotSpec, robot_spec};
use cgp_env::rotation::quat_from_wxyz;
use cgp_env::spaces::StateView;
use cgp_env::tactile::TaxelArray;
use clap::Args;
use nalgebra::{Isometry3, Translation3, Vector3};
use rerun::RecordingStream;

use crate::viz;

/// Arguments of `cgp replay`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("output").required(true).multiple(true).args(["rrd", "gif", "mp4"])))]
pub struct ReplayArgs {
    /// The dataset folder written by `cgp collect`.
    #[arg(long)]
    pub data: PathBuf,
    /// Episode index (0-based).
    #[arg(long)]
    pub episode: usize,
    /// Output .rrd path (a rerun recording).
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// Output animated GIF: agent view, wrist view and the tactile panel side by side.
    #[arg(long)]
    pub gif: Option<PathBuf>,
    /// Output H.264 MP4 of the same frames (padded to even sides with black).
    #[arg(long)]
    pub mp4: Option<PathBuf>,
}

/// The columns of one episode.
struct Columns {
    steps: usize,
    state: Vec<f32>,
    target: Vec<f32>,
    time: Vec<f64>,
    tactile: cgp_data::ArrayData,
    images: Vec<Vec<u8>>,
    height: usize,
    width: usize,
}

/// Writes the recording.
///
/// # Errors
/// A missing or corrupt dataset (naming the array), an episode out of range, an
/// unknown robot, or an unwritable output.
pub fn run(args: &ReplayArgs) -> anyhow::Result<ExitCode> {
    let ds =
        Dataset::open(&args.data).with_context(|| format!("opening {}", args.data.display()))?;
    let n = ds.num_episodes();
    if args.episode >= n {
        bail!(
            "--episode {} is out of range: {} holds {n} episodes (0..{n})",
            args.episode,
            args.data.display()
        );
    }
    let robot_name = ds
        .attrs()
        .get("robot")
        .and_then(|v| v.as_str())
        .unwrap_or_default()
        .to_owned();
    let robot = robot_spec(&robot_name)
        .map_err(|e| anyhow::anyhow!("{}: attribute robot: {e}", args.data.display()))?;
    let cols = read_columns(&ds, ds.episode_range(args.episode)?)?;
    if args.gif.is_some() || args.mp4.is_some() {
        let fps = ds
            .attrs()
            .get("rates")
            .and_then(|r| r.get("policy_hz"))
            .and_then(serde_json::Value::as_f64)
            .unwrap_or(crate::video::DEFAULT_FPS);
        let frames = crate::video::episode_frames(&crate::video::EpisodeView {
            steps: cols.steps,
            images: &cols.images,
            height: cols.height,
            width: cols.width,
            tactile: &cols.tactile,
            outcome: None,
        })?;
        let kb = |p: &std::path::Path| std::fs::metadata(p).map_or(0.0, |m| m.len() as f64 / 1e3);
        if let Some(gif) = &args.gif {
            let n = crate::video::write_gif(gif, &frames, fps)?;
            println!(
                "wrote {} ({n} frames at {fps} Hz, {:.0} kB)",
                gif.display(),
                kb(gif)
            );
        }
        if let Some(mp4) = &args.mp4 {
            let even: Vec<_> = frames.iter().map(crate::video::Panel::even).collect();
            let n = crate::mp4::write_mp4(mp4, &even, fps)?;
            println!(
                "wrote {} ({n} frames at {fps} Hz, H.264, {:.0} kB)",
                mp4.display(),
                kb(mp4)
            );
        }
    }
    let Some(rrd) = &args.rrd else {
        return Ok(ExitCode::SUCCESS);
    };
    if let Some(dir) = rrd.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let rec = rerun::RecordingStreamBuilder::new("cgp_replay")
        .save(rrd)
        .with_context(|| format!("writing {}", rrd.display()))?;
    let summary = format!(
        "dataset {}\nepisode {} of {n}\n{}",
        args.data.display(),
        args.episode,
        serde_json::to_string_pretty(ds.attrs())?
    );
    rec.log_static("info", &rerun::TextDocument::new(summary))?;
    let mut hand = TaxelHand::new(robot, &cols)?;
    for t in 0..cols.steps {
        log_step(&rec, robot, &cols, t, hand.as_mut())?;
    }
    rec.flush_blocking().context("flushing the recording")?;
    println!(
        "wrote {} ({} steps, {:.1} s of episode {} of {})",
        rrd.display(),
        cols.steps,
        cols.time.last().copied().unwrap_or(0.0),
        args.episode,
        args.data.display()
    );
    println!(
        "open it with the matching viewer: pip install rerun-sdk==0.36.0 && rerun {}",
        rrd.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn read_columns(ds: &Dataset, range: Range<usize>) -> anyhow::Result<Columns> {
    let mut keys = vec![
        cgp_data::STATE,
        cgp_data::TARGET,
        cgp_data::TIME,
        cgp_data::TACTILE,
    ];
    let image_keys: Vec<String> = CAMERAS.iter().map(|c| cgp_data::camera_key(c)).collect();
    keys.extend(image_keys.iter().map(String::as_str));
    ds.require(&keys)?;
    let f32s = |key: &str| -> anyhow::Result<Vec<f32>> {
        ds.read_rows(key, range.clone())?
            .as_f32()
            .map(<[f32]>::to_vec)
            .with_context(|| format!("data/{key} is not float32"))
    };
    let info = ds.array_info(&image_keys[0])?;
    let (height, width) = match info.shape.as_slice() {
        [_, h, w, 3] => (*h, *w),
        other => bail!(
            "data/{} has shape {other:?}, expected [N, H, W, 3]",
            image_keys[0]
        ),
    };
    let mut images = Vec::new();
    for key in &image_keys {
        let data = ds.read_rows(key, range.clone())?;
        images.push(
            data.as_u8()
                .map(<[u8]>::to_vec)
                .with_context(|| format!("data/{key} is not uint8"))?,
        );
    }
    let time = ds
        .read_rows(cgp_data::TIME, range.clone())?
        .as_f64()
        .map(<[f64]>::to_vec)
        .context("data/time is not float64")?;
    Ok(Columns {
        steps: range.len(),
        state: f32s(cgp_data::STATE)?,
        target: f32s(cgp_data::TARGET)?,
        time,
        tactile: ds.read_rows(cgp_data::TACTILE, range)?,
        images,
        height,
        width,
    })
}

/// Places the DG-5F taxels on the hand for a stored state: a scratch simulation at the
/// stored hand joints gives the taxels in the end-effector frame, which the stored
/// end-effector pose puts in the world.
struct TaxelHand {
    env: RobotSim,
    array: TaxelArray,
}

impl TaxelHand {
    fn new(robot: &'static RobotSpec, cols: &Columns) -> anyhow::Result<Option<Self>> {
        if cols.tactile.as_f32().is_none() {
            return Ok(None);
        }
        let env = RobotSim::load(robot.name)?;
        let array = TaxelArray::dg5f(env.sim())?;
        Ok(Some(Self { env, array }))
    }

    /// Taxel positions and world forces at step `t`.
    fn place(
        &mut self,
        state: StateView<'_>,
        forces: &[f32],
    ) -> anyhow::Result<(Vec<Vector3<f64>>, Vec<Vector3<f64>>)> {
        let arm = self.env.robot().home_arm().to_vec();
        self.env.set_joint_positions(&arm, state.hand_qpos)?;
        let (p0, q0) = self.env.robot().ee_pose(self.env.sim());
        let scratch = Isometry3::from_parts(Translation3::from(p0), q0);
        let stored = Isometry3::from_parts(
            Translation3::from(Vector3::from(state.ee_pos)),
            quat_from_wxyz(&state.ee_quat_wxyz),
        );
        let world_from_scratch = stored * scratch.inverse();
        let frames = self.array.layout().world_frames(self.env.sim());
        let mut points = Vec::with_capacity(frames.len());
        let mut world_forces = Vec::with_capacity(frames.len());
        for (f, u) in frames.iter().zip(forces.chunks_exact(3)) {
            points.push(world_from_scratch * nalgebra::Point3::from(f[0]));
            let local = f[1] * f64::from(u[0]) + f[2] * f64::from(u[1]) + f[3] * f64::from(u[2]);
            world_forces.push(world_from_scratch.rotation * local);
        }
        Ok((points.into_iter().map(|p| p.coords).collect(), world_forces))
    }
}

fn log_step(
    rec: &RecordingStream,
    robot: &'static RobotSpec,
    cols: &Columns,
    t: usize,
    hand: Option<&mut TaxelHand>,
) -> anyhow::Result<()> {
    viz::set_time(rec, cols.time[t]);
    let (sl, tl) = (robot.state_layout(), robot.target_layout());
    let (sd, ad) = (sl.dim(), tl.dim());
    let state: Vec<f64> = cols.state[t * sd..(t + 1) * sd]
        .iter()
        .map(|&v| f64::from(v))
        .collect();
    let target: Vec<f64> = cols.target[t * ad..(t + 1) * ad]
        .iter()
        .map(|&v| f64::from(v))
        .collect();
    let frame = cols.height * cols.width * 3;
    for (name, images) in CAMERAS.iter().zip(&cols.images) {
        rec.log(
            format!("cameras/{name}"),
            &rerun::Image::from_rgb24(
                images[t * frame..(t + 1) * frame].to_vec(),
                [cols.width as u32, cols.height as u32],
            ),
        )?;
    }
    match (&cols.tactile, hand) {
        (cgp_data::ArrayData::F32(all), Some(hand)) => {
            let per = all.len() / cols.steps.max(1);
            let forces = &all[t * per..(t + 1) * per];
            let view = sl
                .state_view(&state)
                .context("a stored state does not fit the robot's layout")?;
            let (points, world) = hand.place(view, forces)?;
            viz::log_taxel_forces(rec, &points, &world)?;
            let normal: Vec<f32> = forces.chunks_exact(3).map(|u| u[0]).collect();
            rec.log("tactile/normal_force_n", &rerun::BarChart::new(normal))?;
        }
        (cgp_data::ArrayData::U8(all), _) => {
            let per = all.len() / cols.steps.max(1);
            viz::log_digit360(rec, &all[t * per..(t + 1) * per])?;
        }
        _ => {}
    }
    viz::log_vector(rec, "state", &sl, &state)?;
    viz::log_vector(rec, "target", &tl, &target)?;
    match (sl.state_view(&state), tl.target_view(&target)) {
        (Some(x), Some(a)) => viz::log_target_vs_state(rec, robot.hand_joints, x, a)?,
        _ => bail!("a stored state or target does not fit the robot's layout"),
    }
    Ok(())
}
