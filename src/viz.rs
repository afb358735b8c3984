//! rerun helpers: taxels as 3D points on the hand coloured by force magnitude with force
//! arrows, Digit360 and camera images, robot state and targets as scalars.
//!
//! Every helper takes a [`rerun::RecordingStream`]; with `RecordingStream::disabled()`
//! they do nothing, so callers never branch on whether they record. Entity paths:
//! `world/hand/taxels`, `world/hand/taxel_forces`, `tactile/digit360/<finger>`,
//! `cameras/<name>`, `state/<field>/<i>`, `target/<field>/<i>`. Time is the `sim_time`
//! timeline, in seconds.

use cgp_env::Sim;
use cgp_env::observation::{CAMERAS, CameraConfig, Observation, Tactile};
use cgp_env::rotation::{quat_from_wxyz, rotation_from_rot6d};
use cgp_env::spaces::{Layout, StateView, TargetView};
use cgp_env::tactile::{DIGIT360_FINGERS, TaxelArray};
use nalgebra::{UnitQuaternion, Vector3};
use rerun::RecordingStream;

/// Force at which the taxel colour map saturates, N.
const FULL_SCALE_N: f64 = 1.0;
/// Length of a 1 N force arrow, m.
const ARROW_M_PER_N: f64 = 0.02;

/// Logs target a_t against state x_t: each end-effector axis and hand joint as an
/// `actual` / `target` scalar pair under `compare/`, the rotation gap in degrees, and both
/// end-effector positions as points under `world/ee/`.
///
/// # Errors
/// When the recording stream fails.
pub fn log_target_vs_state(
    rec: &RecordingStream,
    hand_joints: &[&str],
    state: StateView<'_>,
    target: TargetView<'_>,
) -> rerun::RecordingStreamResult<()> {
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        rec.log(
            format!("compare/ee_pos/{axis}/actual"),
            &rerun::Scalars::single(state.ee_pos[i]),
        )?;
        rec.log(
            format!("compare/ee_pos/{axis}/target"),
            &rerun::Scalars::single(target.ee_pos[i]),
        )?;
    }
    for ((name, x), a) in hand_joints
        .iter()
        .zip(state.hand_qpos)
        .zip(target.hand_qpos)
    {
        rec.log(
            format!("compare/hand/{name}/actual"),
            &rerun::Scalars::single(*x),
        )?;
        rec.log(
            format!("compare/hand/{name}/target"),
            &rerun::Scalars::single(*a),
        )?;
    }
    if let Ok(r) = rotation_from_rot6d(&target.ee_rot6d) {
        let actual = quat_from_wxyz(&state.ee_quat_wxyz);
        let err = UnitQuaternion::from_rotation_matrix(&r).angle_to(&actual);
        rec.log(
            "compare/ee_rot_err_deg",
            &rerun::Scalars::single(err.to_degrees()),
        )?;
    }
    let pt = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32];
    rec.log(
        "world/ee/actual",
        &rerun::Points3D::new([pt(state.ee_pos)])
            .with_radii([0.006_f32])
            .with_colors([color(ACTUAL_RGB)]),
    )?;
    rec.log(
        "world/ee/target",
        &rerun::Points3D::new([pt(target.ee_pos)])
            .with_radii([0.006_f32])
            .with_colors([color(TARGET_RGB)]),
    )
}

/// Colour of actual (measured) quantities, RGB.
pub const ACTUAL_RGB: [u8; 3] = [40, 200, 80];
/// Colour of targets and predictions, RGB.
pub const TARGET_RGB: [u8; 3] = [230, 160, 30];

/// An RGB triple as a rerun colour.
pub fn color([r, g, b]: [u8; 3]) -> rerun::Color {
    rerun::Color::from_rgb(r, g, b)
}

/// Sets the `sim_time` timeline.
pub fn set_time(rec: &RecordingStream, time_secs: f64) {
    rec.set_duration_secs("sim_time", time_secs);
}

/// Logs the taxels at their world positions, coloured by force magnitude (grey at rest,
/// blue → red as the force grows), and the force on each loaded taxel as an arrow.
///
/// # Errors
/// When the recording stream fails.
pub fn log_taxels(
    rec: &RecordingStream,
    sim: &Sim,
    array: &TaxelArray,
) -> rerun::RecordingStreamResult<()> {
    if !rec.is_enabled() {
        return Ok(());
    }
    let frames = array.layout().world_frames(sim);
    let points: Vec<Vector3<f64>> = frames.iter().map(|f| f[0]).collect();
    log_taxel_forces(rec, &points, array.world_forces())
}

/// Logs taxels at `points_world` (m) with forces `forces_world` (N): points coloured by
/// force magnitude and an arrow per loaded taxel.
///
/// # Errors
/// When the recording stream fails.
pub fn log_taxel_forces(
    rec: &RecordingStream,
    points_world: &[Vector3<f64>],
    forces_world: &[Vector3<f64>],
) -> rerun::RecordingStreamResult<()> {
    log_taxel_forces_at(rec, "world/hand", points_world, forces_world)
}

/// [`log_taxel_forces`] under `root` (`<root>/taxels`, `<root>/taxel_forces`).
///
/// # Errors
/// When the recording stream fails.
pub fn log_taxel_forces_at(
    rec: &RecordingStream,
    root: &str,
    points_world: &[Vector3<f64>],
    forces_world: &[Vector3<f64>],
) -> rerun::RecordingStreamResult<()> {
    let points: Vec<[f32; 3]> = points_world
        .iter()
        .map(|p| p.cast::<f32>().into())
        .collect();
    let colors: Vec<rerun::Color> = forces_world.iter().map(|f| force_color(f.norm())).collect();
    rec.log(
        format!("{root}/taxels"),
        &rerun::Points3D::new(points)
            .with_colors(colors)
            .with_radii([0.0012_f32]),
    )?;
    let (origins, vectors): (Vec<[f32; 3]>, Vec<[f32; 3]>) = points_world
        .iter()
        .zip(forces_world)
        .filter(|(_, f)| f.norm() > 0.0)
        .map(|(p, f)| -> ([f32; 3], [f32; 3]) {
            (
                p.cast::<f32>().into(),
                (f * ARROW_M_PER_N).cast::<f32>().into(),
            )
        })
        .unzip();
    rec.log(
        format!("{root}/taxel_forces"),
        &rerun::Arrows3D::from_vectors(vectors).with_origins(origins),
    )
}

/// Logs the taxel layout at the current pose: points coloured by region (a hue per
/// region), outward normals as 5 mm arrows, and the region names as labels on their
/// first taxel.
///
/// # Errors
/// When the recording stream fails.
pub fn log_taxel_layout(
    rec: &RecordingStream,
    sim: &Sim,
    array: &TaxelArray,
) -> rerun::RecordingStreamResult<()> {
    let layout = array.layout();
    let frames = layout.world_frames(sim);
    let n_regions = layout.regions.len().max(1);
    let colors: Vec<rerun::Color> = layout
        .taxels
        .iter()
        .map(|t| hue_color(t.region as f64 / n_regions as f64))
        .collect();
    let points: Vec<[f32; 3]> = frames.iter().map(|f| f[0].cast::<f32>().into()).collect();
    rec.log_static(
        "world/hand/taxel_layout",
        &rerun::Points3D::new(points.clone())
            .with_colors(colors)
            .with_radii([0.001_f32]),
    )?;
    let normals: Vec<[f32; 3]> = frames
        .iter()
        .map(|f| (f[1] * 0.005).cast::<f32>().into())
        .collect();
    rec.log_static(
        "world/hand/taxel_normals",
        &rerun::Arrows3D::from_vectors(normals).with_origins(points.clone()),
    )?;
    let (anchors, labels): (Vec<[f32; 3]>, Vec<String>) = layout
        .regions
        .iter()
        .map(|r| {
            (
                points[r.taxels.start],
                format!("{} ({})", r.name, r.taxels.len()),
            )
        })
        .unzip();
    rec.log_static(
        "world/hand/taxel_regions",
        &rerun::Points3D::new(anchors).with_labels(labels),
    )
}

/// A saturated colour around the hue circle, `h` in [0, 1).
fn hue_color(h: f64) -> rerun::Color {
    let f = |n: f64| {
        let k = (n + h * 6.0) % 6.0;
        (255.0 * (1.0 - (k.min(4.0 - k).clamp(0.0, 1.0)))) as u8
    };
    rerun::Color::from_rgb(f(5.0), f(3.0), f(1.0))
}

/// Logs an observation: camera images, tactile images (Digit360) and the state.
///
/// # Errors
/// When the recording stream fails.
pub fn log_observation(
    rec: &RecordingStream,
    obs: &Observation,
    state_layout: &Layout,
) -> rerun::RecordingStreamResult<()> {
    if !rec.is_enabled() {
        return Ok(());
    }
    let CameraConfig { height, width } = obs.camera;
    let frame = height * width * 3;
    for (name, image) in CAMERAS.iter().zip(obs.images.chunks_exact(frame)) {
        rec.log(
            format!("cameras/{name}"),
            &rerun::Image::from_rgb24(image.to_vec(), [width as u32, height as u32]),
        )?;
    }
    if let Tactile::Images(images) = &obs.tactile {
        log_digit360(rec, images)?;
    }
    log_vector(rec, "state", state_layout, &obs.state)
}

/// Logs the four Digit360 images (`4 × H × W × 3`, square frames).
///
/// # Errors
/// When the recording stream fails.
pub fn log_digit360(rec: &RecordingStream, images: &[u8]) -> rerun::RecordingStreamResult<()> {
    log_digit360_at(rec, "tactile/digit360", images)
}

/// [`log_digit360`] under `root` (`<root>/<finger>`).
///
/// # Errors
/// When the recording stream fails.
pub fn log_digit360_at(
    rec: &RecordingStream,
    root: &str,
    images: &[u8],
) -> rerun::RecordingStreamResult<()> {
    let per = images.len() / DIGIT360_FINGERS.len();
    let side = ((per / 3) as f64).sqrt().round() as u32;
    for (finger, image) in DIGIT360_FINGERS.iter().zip(images.chunks_exact(per.max(1))) {
        rec.log(
            format!("{root}/{finger}"),
            &rerun::Image::from_rgb24(image.to_vec(), [side, side]),
        )?;
    }
    Ok(())
}

/// Logs a flat state or target vector as one scalar series per entry.
///
/// # Errors
/// When the recording stream fails.
pub fn log_vector(
    rec: &RecordingStream,
    root: &str,
    layout: &Layout,
    values: &[f64],
) -> rerun::RecordingStreamResult<()> {
    if !rec.is_enabled() {
        return Ok(());
    }
    for field in layout.fields() {
        for (i, v) in values
            .get(field.range.clone())
            .unwrap_or(&[])
            .iter()
            .enumerate()
        {
            rec.log(
                format!("{root}/{}/{i}", field.name),
                &rerun::Scalars::single(*v),
            )?;
        }
    }
    Ok(())
}

/// Grey at zero, then blue → red up to [`FULL_SCALE_N`].
fn force_color(force_n: f64) -> rerun::Color {
    if force_n <= 0.0 {
        return rerun::Color::from_rgb(140, 140, 140);
    }
    let a = (force_n / FULL_SCALE_N).clamp(0.0, 1.0);
    rerun::Color::from_rgb(
        (40.0 + 215.0 * a) as u8,
        (80.0 * (1.0 - a)) as u8,
        (255.0 * (1.0 - a)) as u8,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use cgp_env::RobotSim;
    use cgp_env::observation::{CameraConfig, Sensors};

    #[test]
    fn helpers_are_no_ops_on_a_disabled_stream() {
        let rec = RecordingStream::disabled();
        let mut env = RobotSim::load("ur5e_dg5f").expect("robot");
        let mut sensors = Sensors::new(
            &env,
            CameraConfig {
                height: 18,
                width: 32,
            },
        )
        .expect("sensors");
        let obs = sensors.observe(&mut env).expect("observation");
        let array = TaxelArray::dg5f(env.sim()).expect("layout");
        let layout = env.robot().spec().state_layout();
        set_time(&rec, 0.1);
        assert!(log_taxels(&rec, env.sim(), &array).is_ok());
        assert!(log_taxel_layout(&rec, env.sim(), &array).is_ok());
        assert!(log_observation(&rec, &obs, &layout).is_ok());
        assert!(log_digit360(&rec, &[0u8; 4 * 72 * 72 * 3]).is_ok());
        assert!(log_vector(&rec, "state", &layout, &obs.state).is_ok());
    }
}
