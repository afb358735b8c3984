//! The fingertip-on-a-flat-face case of the taxel audit (see [`super`]): a flat plate
//! pressed on each DG-5F fingertip, in the fingertip's palmar plane, at angles from the
//! pad to the pole.
//!
//! At angle θ the plate's face is tangent to the fingertip capsule's distal cap at the
//! point whose outward normal is `palmar · cos θ + distal axis · sin θ`: 15° presses the
//! pad, 90° the very end of the finger (the plate across it), as when a fingertip pushes
//! a box's face end-on. Past 90° the plate would meet the back of the finger, which stays
//! unsensed as on the real skin, so the case stops at the pole. At 0° the plate would lie
//! along the whole straight finger: it is no longer a fingertip press, and MuJoCo puts
//! most of its force at the proximal end of the distal phalanx, in the crease the skin
//! leaves bare for the joint (measured: 14–50 % sensed), so the case starts at 15°.
//!
//! The plate is pressed at [`FACE_FORCE_N`] along its normal, held laterally on its line,
//! with the hand at home under its controller and gravity off; after [`FACE_STEPS`]
//! steps the array's account gives the share of the plate's force on the hand that its
//! taxels sense (contacts of a finger on a finger are not part of it).

use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use super::taxels::{LATERAL_KD, LATERAL_KP};
use super::{AuditError, Slider, add_plate_slider, parked, probe_scene};
use crate::robot::{RobotSpec, TactileKind};
use crate::rotation::quat_from_wxyz;
use crate::tactile::layout::{Patch, geom_pose};
use crate::tactile::patches::PatchFrame;
use crate::tactile::{TaxelArray, dg5f_regions};

/// The angles of the case, degrees from the pad (0) to the pole (90).
pub const FACE_ANGLES_DEG: [f64; 6] = [15.0, 30.0, 45.0, 60.0, 75.0, 90.0];
/// Force the plate presses with, N.
pub const FACE_FORCE_N: f64 = 2.0;
/// Steps of one press (0.3 s at the 2 ms step).
pub const FACE_STEPS: usize = 150;
/// Half-extents of the plate, m: its face is 24 × 24 mm, wider than a fingertip.
const PLATE_HALF_M: [f64; 3] = [0.012, 0.012, 0.003];
/// Plate mass, kg.
const PLATE_MASS_KG: f64 = 0.02;
/// Gap between the plate and the fingertip at the start, m.
const START_GAP_M: f64 = 0.001;
/// Approach damping along the press line, N·s/m.
const APPROACH_KD: f64 = 1.0;

/// One plate press on one fingertip.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FacePress {
    /// The fingertip's region, e.g. `index_tip`.
    pub region: &'static str,
    /// Angle from the pad towards the pole, degrees.
    pub angle_deg: f64,
    /// Force the taxels sensed at the end of the press, N.
    pub sensed_n: f64,
    /// Force of every contact on the hand at the end of the press (sensed, unsensed and
    /// bare; finger-on-finger excluded), N.
    pub total_n: f64,
    /// `sensed_n / total_n` (0 if nothing touched).
    pub sensed_fraction: f64,
    /// Where the rest went at the end: each region's unsensed force, N, and `bare` for
    /// hand geoms without skin.
    pub unsensed_n_by_region: Vec<(&'static str, f64)>,
}

/// A press to make: the fingertip, the angle, the plate's start and its outward normal.
struct Case {
    region: &'static str,
    angle_deg: f64,
    /// The plate's centre at the start, world, m.
    start: Vector3<f64>,
    /// The fingertip's outward normal at the touch point, world: the plate is pushed
    /// along its opposite.
    normal: Vector3<f64>,
}

/// Presses a plate on every fingertip of `robot`'s taxel array at each of
/// [`FACE_ANGLES_DEG`].
///
/// # Errors
/// [`AuditError`] if the robot has no taxel array or its scene cannot be built.
pub fn flat_face(robot: &'static RobotSpec) -> Result<Vec<FacePress>, AuditError> {
    if robot.tactile_kind != TactileKind::TaxelArray {
        return Err(AuditError::NoSensor {
            robot: robot.name,
            kind: "taxel array",
        });
    }
    let cases = cases(robot)?;
    let mut env = probe_scene(robot, |spec| {
        for (k, case) in cases.iter().enumerate() {
            let turn = UnitQuaternion::rotation_between(&Vector3::z(), &case.normal)
                .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.0));
            let q = turn.quaternion();
            add_plate_slider(
                spec,
                &plate_name(k),
                PLATE_HALF_M,
                PLATE_MASS_KG,
                parked(k),
                [q.w, q.i, q.j, q.k],
            );
        }
    })?;
    let mut array = TaxelArray::dg5f(env.sim())?;
    let mut out = Vec::with_capacity(cases.len());
    for (k, case) in cases.iter().enumerate() {
        let plate = Slider::find(env.sim(), &plate_name(k))?;
        env.reset_home();
        plate.place(env.sim_mut(), &case.start);
        env.sim_mut().forward();
        let n = case.normal;
        for _ in 0..FACE_STEPS {
            let (pos, vel) = plate.state(env.sim());
            let off = case.start - pos;
            let lateral = off - n * off.dot(&n);
            let v_n = vel.dot(&n);
            let force = -n * FACE_FORCE_N + lateral * LATERAL_KP
                - (vel - n * v_n) * LATERAL_KD
                - n * (APPROACH_KD * v_n);
            plate.push(env.sim_mut(), &force);
            env.step()?;
            array.compute(env.sim());
        }
        let layout = array.layout();
        let mut unsensed: Vec<(&'static str, f64)> = Vec::new();
        let mut add = |name: &'static str, f: f64| match unsensed.iter_mut().find(|u| u.0 == name) {
            Some(u) => u.1 += f,
            None => unsensed.push((name, f)),
        };
        for r in array.readings().iter().filter(|r| !r.sensed) {
            add(
                layout.regions[r.region].name,
                Vector3::from(r.force_world_n).norm(),
            );
        }
        let d = array.diagnostics();
        if d.bare_force_n > 0.0 {
            add("bare", d.bare_force_n);
        }
        let total = d.sensed_force_n + d.unsensed_force_n + d.bare_force_n;
        out.push(FacePress {
            region: case.region,
            angle_deg: case.angle_deg,
            sensed_n: d.sensed_force_n,
            total_n: total,
            sensed_fraction: if total > 0.0 {
                d.sensed_force_n / total
            } else {
                0.0
            },
            unsensed_n_by_region: unsensed,
        });
        plate.park(env.sim_mut());
    }
    Ok(out)
}

fn plate_name(k: usize) -> String {
    format!("audit_plate_{k}")
}

/// The presses, from the fingertips' poses at home.
fn cases(robot: &'static RobotSpec) -> Result<Vec<Case>, AuditError> {
    let env = probe_scene(robot, |_| {})?;
    let (model, data) = (env.sim().model(), env.sim().data());
    let mut out = Vec::new();
    for spec in dg5f_regions() {
        let Patch::Capsule { .. } = spec.patch else {
            continue;
        };
        if !spec.name.ends_with("_tip") {
            continue;
        }
        let g = env.sim().geom_id(spec.geom)?.index();
        let body_from_geom = quat_from_wxyz(&model.geom_quat()[g]);
        let to_geom = |v: [f64; 3]| body_from_geom.inverse() * Vector3::from(v);
        let frame = PatchFrame::new(
            to_geom(spec.inner_dir_body),
            to_geom(spec.distal_dir_body),
            Vector3::z(),
        )
        .ok_or(crate::tactile::LayoutError::DegenerateFrame { region: spec.name })?;
        let [radius, half_len, _] = model.geom_size()[g];
        let (pos, rot) = geom_pose(data.geom_xpos()[g], &data.geom_xmat()[g]);
        for angle_deg in FACE_ANGLES_DEG {
            let a = angle_deg.to_radians();
            let normal_geom = frame.palmar() * a.cos() + frame.axis() * a.sin();
            let touch_geom = frame.axis() * half_len + normal_geom * radius;
            let normal = rot * normal_geom;
            let touch = pos + rot * touch_geom;
            out.push(Case {
                region: spec.name,
                angle_deg,
                start: touch + normal * (START_GAP_M + PLATE_HALF_M[2]),
                normal,
            });
        }
    }
    Ok(out)
}
