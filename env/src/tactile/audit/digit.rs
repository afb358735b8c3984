//! The Digit360 audit: objects pressed on each dome at a known force (see [`super`]).

use nalgebra::Vector3;
use serde::Serialize;

use super::{
    AuditError, FlexNodes, Slider, add_flex_grid, add_mesh_cube_slider, add_sphere_slider, parked,
    probe_scene,
};
use crate::robot::{RobotSpec, TactileKind};
use crate::robot_sim::RobotSim;
use crate::rotation::rotation_from_xmat;
use crate::tactile::{DIGIT360_FINGERS, Digit360Array, Digit360Config};

/// Radius of the pressing spheres, m.
const SPHERE_RADIUS_M: f64 = 0.01;
/// The light and the heavy object, kg.
pub const MASSES_KG: [f64; 2] = [0.02, 2.0];
/// The press forces, N.
pub const FORCES_N: [f64; 2] = [0.5, 2.0];
/// Press duration, steps (0.6 s at the 2 ms step), and the approach damping, N·s/m per kg^½.
const PRESS_STEPS: usize = 300;
const DAMPING_PER_SQRT_KG: f64 = 6.0;
/// Half-size of the mesh test object (a cube given by its 8 vertices), m.
const MESH_HALF_M: f64 = 0.008;
/// Pixels that must differ from the background for an object to count as imaged.
const MIN_IMAGE_PX: usize = 10;

/// One object pressed on one sensor at one force.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DigitPress {
    /// The sensor.
    pub sensor: &'static str,
    /// What pressed: `sphere_20g`, `sphere_2000g`, `mesh`, `flex`.
    pub object: String,
    /// Applied force, N.
    pub force_n: f64,
    /// Normal force the sensor read at the end, N.
    pub read_normal_n: f64,
    /// Deepest gel indentation, m.
    pub max_depth_m: f64,
    /// Pixels that differ from the background.
    pub image_px: usize,
    /// Objects drawn without geometry (point loads).
    pub unmodelled: usize,
}

/// What the Digit360 audit measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DigitAudit {
    /// The robot.
    pub robot: &'static str,
    /// Every press.
    pub presses: Vec<DigitPress>,
    /// Worst relative depth difference between the 20 g and the 2 kg sphere at one force.
    pub worst_mass_depth_rel: f64,
    /// Whether every mesh and flex press made an image.
    pub mesh_imaged: bool,
    /// Whether every flex press made an image.
    pub flex_imaged: bool,
    /// Pixels that differ between a static 1 N press and the same press under a 0.3 N
    /// tangential load that friction holds, on the index sensor.
    pub sheared_vs_static_px: usize,
    /// Pixels that differ between the static press and one dragged across the gel at
    /// 5 cm/s (sliding: the friction is at its cone).
    pub sliding_vs_static_px: usize,
}

/// Normal and tangential loads of the shear check, N.
const SHEAR_NORMAL_N: f64 = 1.0;
const SHEAR_HELD_N: f64 = 0.6;
/// Drag speed of the sliding check, m/s (2.5 mm over the shear steps), and the stiffness
/// of the drag, N/m (a 1 mm lag pulls with 4 N, past the friction cone).
const SHEAR_DRAG_M_PER_S: f64 = 0.05;
const SHEAR_DRAG_KP: f64 = 4000.0;
/// Steps at the end of a press during which the tangential load acts (50 ms): long
/// enough to load the contact, short enough that a slide stays on the dome.
const SHEAR_STEPS: usize = 25;

/// Audits the Digit360 sensors of `robot`.
///
/// # Errors
/// [`AuditError`] if the robot has no Digit360 or a scene cannot be built.
pub fn audit(robot: &'static RobotSpec) -> Result<DigitAudit, AuditError> {
    if robot.tactile_kind != TactileKind::Digit360 {
        return Err(AuditError::NoSensor {
            robot: robot.name,
            kind: "Digit360",
        });
    }
    let mut presses = Vec::new();
    let home = probe_scene(robot, |_| {})?;
    for (s, sensor) in DIGIT360_FINGERS.iter().enumerate() {
        let (apex, axis) = dome(&home, sensor)?;
        let mut rigid = probe_scene(robot, |spec| {
            for (k, &mass) in MASSES_KG.iter().enumerate() {
                add_sphere_slider(
                    spec,
                    &format!("audit_sphere{k}"),
                    SPHERE_RADIUS_M,
                    mass,
                    parked(k),
                );
            }
            add_mesh_cube_slider(
                spec,
                "audit_mesh",
                MESH_HALF_M,
                0.02,
                parked(MASSES_KG.len()),
            );
        })?;
        let mut array = Digit360Array::allegro(rigid.sim(), Digit360Config::default())?;
        for &force in &FORCES_N {
            for (k, &mass) in MASSES_KG.iter().enumerate() {
                let slider = Slider::find(rigid.sim(), &format!("audit_sphere{k}"))?;
                let start = apex + axis * (SPHERE_RADIUS_M + 0.001);
                let object = format!("sphere_{}g", (mass * 1e3).round());
                presses.push(press_slider(
                    &mut rigid, &mut array, s, slider, start, axis, force, mass, object, None,
                )?);
            }
            let slider = Slider::find(rigid.sim(), "audit_mesh")?;
            let start = apex + axis * (MESH_HALF_M + 0.001);
            presses.push(press_slider(
                &mut rigid,
                &mut array,
                s,
                slider,
                start,
                axis,
                force,
                0.02,
                "mesh".into(),
                None,
            )?);
        }
        let centre = apex + axis * (0.012 + 0.001);
        let mut soft = probe_scene(robot, |spec| add_flex_grid(spec, "audit_flex", &centre))?;
        let mut array = Digit360Array::allegro(soft.sim(), Digit360Config::default())?;
        presses.push(press_flex(&mut soft, &mut array, s, axis, FORCES_N[1])?);
    }
    let (sheared_vs_static_px, sliding_vs_static_px) = shear_check(robot)?;
    let mut worst: f64 = 0.0;
    let [light, heavy] = MASSES_KG.map(|m| format!("sphere_{}g", (m * 1e3).round()));
    for a in presses.iter().filter(|p| p.object == light) {
        for b in presses
            .iter()
            .filter(|p| p.object == heavy && p.sensor == a.sensor && p.force_n == a.force_n)
        {
            let (da, db) = (a.max_depth_m, b.max_depth_m);
            worst = worst.max((da - db).abs() / da.max(db).max(f64::MIN_POSITIVE));
        }
    }
    let imaged = |kind: &str| {
        presses
            .iter()
            .filter(|p| p.object == kind)
            .all(|p| p.image_px >= MIN_IMAGE_PX && p.unmodelled == 0)
    };
    Ok(DigitAudit {
        robot: robot.name,
        worst_mass_depth_rel: worst,
        mesh_imaged: imaged("mesh"),
        flex_imaged: imaged("flex"),
        presses,
        sheared_vs_static_px,
        sliding_vs_static_px,
    })
}

/// The index sensor's frame under a static press, a held shear and a slide: how many
/// pixels the shear and the slide change.
fn shear_check(robot: &'static RobotSpec) -> Result<(usize, usize), AuditError> {
    let mut env = probe_scene(robot, |spec| {
        add_sphere_slider(
            spec,
            "audit_sphere",
            SPHERE_RADIUS_M,
            MASSES_KG[0],
            parked(0),
        );
    })?;
    let (apex, axis) = dome(&env, DIGIT360_FINGERS[0])?;
    let mut array = Digit360Array::allegro(env.sim(), Digit360Config::default())?;
    let slider = Slider::find(env.sim(), "audit_sphere")?;
    let side = axis
        .cross(&Vector3::z())
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::x);
    let start = apex + axis * (SPHERE_RADIUS_M + 0.001);
    let n = array.background().len();
    let mut frame = |t: Option<Shear>| -> Result<Vec<u8>, AuditError> {
        press_slider(
            &mut env,
            &mut array,
            0,
            slider,
            start,
            axis,
            SHEAR_NORMAL_N,
            MASSES_KG[0],
            String::new(),
            t,
        )?;
        Ok(array.render(env.sim())[..n].to_vec())
    };
    let still = frame(None)?;
    let held = frame(Some(Shear::Held(side * SHEAR_HELD_N)))?;
    let sliding = frame(Some(Shear::Dragged(side * SHEAR_DRAG_M_PER_S)))?;
    let differ = |a: &[u8], b: &[u8]| {
        a.chunks_exact(3)
            .zip(b.chunks_exact(3))
            .filter(|(x, y)| x.iter().zip(*y).any(|(p, q)| p.abs_diff(*q) > 6))
            .count()
    };
    Ok((differ(&still, &held), differ(&still, &sliding)))
}

/// The dome's apex (world) and its outward axis at home.
fn dome(env: &RobotSim, sensor: &str) -> Result<(Vector3<f64>, Vector3<f64>), AuditError> {
    let sim = env.sim();
    let gel = sim.geom_id(&format!("digit360_{sensor}_gel"))?.index();
    let size = sim.model().geom_size()[gel];
    let r = rotation_from_xmat(&sim.data().geom_xmat()[gel]);
    let axis = r * Vector3::z();
    Ok((
        Vector3::from(sim.data().geom_xpos()[gel]) + axis * (size[0] + size[1]),
        axis,
    ))
}

/// A tangential load at the end of a press.
#[derive(Debug, Clone, Copy)]
enum Shear {
    /// A constant force (world, N) that friction holds.
    Held(Vector3<f64>),
    /// The lateral hold's target moves at this velocity (world, m/s), dragging the object.
    Dragged(Vector3<f64>),
}

/// Presses the slider's object from `start` along `−axis` with `force_n` (held on its
/// line by a lateral spring) and reads sensor `sensor`; with `shear`, the last
/// [`SHEAR_STEPS`] apply that tangential load instead of the lateral hold.
#[allow(clippy::too_many_arguments)]
fn press_slider(
    env: &mut RobotSim,
    array: &mut Digit360Array,
    sensor: usize,
    slider: Slider,
    start: Vector3<f64>,
    axis: Vector3<f64>,
    force_n: f64,
    mass_kg: f64,
    object: String,
    shear: Option<Shear>,
) -> Result<DigitPress, AuditError> {
    env.reset_home();
    slider.place(env.sim_mut(), &start);
    env.sim_mut().forward();
    let damping = DAMPING_PER_SQRT_KG * mass_kg.sqrt();
    let (kp, dt) = (200.0 * mass_kg / 0.01, env.sim().timestep_secs());
    for step in 0..PRESS_STEPS {
        let (pos, vel) = slider.state(env.sim());
        let shearing = step >= PRESS_STEPS - SHEAR_STEPS;
        let v_n = axis * vel.dot(&axis);
        let target = match shear {
            Some(Shear::Dragged(v)) if shearing => {
                start + v * ((step + SHEAR_STEPS + 1 - PRESS_STEPS) as f64 * dt)
            }
            _ => start,
        };
        let off = target - pos;
        let lateral = off - axis * off.dot(&axis);
        let f = match shear {
            Some(Shear::Held(t)) if shearing => -axis * force_n + t - v_n * damping,
            Some(Shear::Dragged(_)) if shearing => {
                -axis * force_n + lateral * SHEAR_DRAG_KP - v_n * damping
            }
            _ => -axis * force_n + lateral * kp - vel * damping,
        };
        slider.push(env.sim_mut(), &f);
        env.step()?;
    }
    let out = reading(env, array, sensor, &object, force_n);
    slider.park(env.sim_mut());
    Ok(out)
}

fn press_flex(
    env: &mut RobotSim,
    array: &mut Digit360Array,
    sensor: usize,
    axis: Vector3<f64>,
    force_n: f64,
) -> Result<DigitPress, AuditError> {
    let nodes = FlexNodes::of_first_flex(env.sim());
    for _ in 0..PRESS_STEPS {
        nodes.push(env.sim_mut(), &(-axis * force_n));
        env.step()?;
    }
    Ok(reading(env, array, sensor, "flex", force_n))
}

fn reading(
    env: &RobotSim,
    array: &mut Digit360Array,
    sensor: usize,
    object: &str,
    force_n: f64,
) -> DigitPress {
    let frames = array.render(env.sim()).to_vec();
    let n = array.background().len();
    let frame = &frames[sensor * n..(sensor + 1) * n];
    let image_px = frame
        .chunks_exact(3)
        .zip(array.background().chunks_exact(3))
        .filter(|(a, b)| a.iter().zip(*b).any(|(x, y)| x.abs_diff(*y) > 6))
        .count();
    let r = &array.readings()[sensor];
    DigitPress {
        sensor: DIGIT360_FINGERS[sensor],
        object: object.to_owned(),
        force_n,
        read_normal_n: r.normal_force_n,
        max_depth_m: r.max_depth_m,
        image_px,
        unmodelled: r.unmodelled,
    }
}
