//! The taxel-array audit: a sphere probe pressed at every taxel and on the back and sides
//! of every hand geom (see [`super`]).

use mujoco_rs::mujoco_c::mj_contactForce;
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use super::fingertip::{self, FacePress};
use super::objects::{self, CUBE_HALF_M, CUBE_MASS_KG, ObjectPress};
use super::{AuditError, Slider, add_mesh_cube_slider, add_sphere_slider, parked, probe_scene};
use crate::ids::GeomId;
use crate::robot::{RobotSpec, TactileKind};
use crate::robot_sim::RobotSim;
use crate::sim::Sim;
use crate::tactile::TaxelArray;
use crate::tactile::sdf::Shape;

/// Probe radius, m.
pub const PROBE_RADIUS_M: f64 = 0.003;
/// Probe mass, kg.
const PROBE_MASS_KG: f64 = 0.01;
/// Force the probe presses with, N.
pub const PRESS_FORCE_N: f64 = 1.0;
/// Gap between the probe and the surface at the start, m.
const START_GAP_M: f64 = 0.002;
/// Steps of one press (0.12 s at the 2 ms step).
const PRESS_STEPS: usize = 60;
/// Lateral hold of the probe on its line: stiffness N/m, damping N·s/m; approach damping.
pub(super) const LATERAL_KP: f64 = 200.0;
pub(super) const LATERAL_KD: f64 = 2.8;
const APPROACH_KD: f64 = 1.0;
/// How many cover radii from the skin an off-skin press point lies, at least.
const OFF_SKIN_MARGIN: f64 = 2.0;
/// A taxel is lit when its normal reading exceeds this, N.
pub(super) const LIT_N: f64 = 1e-9;

/// One probe that pressed off the skin and still lit a taxel.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Leak {
    /// The geom pressed.
    pub geom: String,
    /// The press direction's outward normal, geom frame.
    pub side_geom_frame: [f64; 3],
    /// Largest force sensed during the press, N.
    pub sensed_n: f64,
}

/// What the taxel audit measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaxelAudit {
    /// The robot.
    pub robot: &'static str,
    /// Taxels in the array.
    pub taxels: usize,
    /// The press force, N, and the probe radius, m.
    pub press_force_n: f64,
    /// Probe radius, m.
    pub probe_radius_m: f64,
    /// Taxels that no press on them lit: `(taxel, region)`.
    pub never_lit: Vec<(usize, String)>,
    /// The most negative normal reading over every step of every press, N (0 if none).
    pub min_normal_n: f64,
    /// The largest single-taxel normal reading, N.
    pub max_taxel_normal_n: f64,
    /// Worst relative error of a region's taxel sum against MuJoCo's contact forces.
    pub worst_conservation_rel: f64,
    /// Presses on the back and sides of hand geoms, and those not reachable at home.
    pub off_skin_presses: usize,
    /// Off-skin points skipped because another hand geom stands in the way.
    pub off_skin_unreachable: usize,
    /// Off-skin presses that lit a taxel (a neighbour's skin may be touched as well).
    pub off_skin_leaks: Vec<Leak>,
    /// Share of the probe force that went unsensed at the end of the off-skin presses.
    pub off_skin_unsensed_fraction: f64,
    /// Share of the probe force that went unsensed at the end of the on-skin presses.
    pub on_skin_unsensed_fraction: f64,
    /// The hand geoms pressed off their skin.
    pub off_skin_geoms: Vec<String>,
    /// A cube mesh and a flex grid pressed on the palm and a finger.
    pub object_presses: Vec<ObjectPress>,
    /// A flat plate pressed on each fingertip from the pad to the pole
    /// ([`super::fingertip`]).
    pub flat_faces: Vec<FacePress>,
}

struct Rig {
    env: RobotSim,
    array: TaxelArray,
    probe: Slider,
    probe_geom: usize,
}

/// Audits the taxel array of `robot`.
///
/// # Errors
/// [`AuditError`] if the robot has no taxel array or its scene cannot be built.
pub fn audit(robot: &'static RobotSpec) -> Result<TaxelAudit, AuditError> {
    if robot.tactile_kind != TactileKind::TaxelArray {
        return Err(AuditError::NoSensor {
            robot: robot.name,
            kind: "taxel array",
        });
    }
    let env = probe_scene(robot, |spec| {
        add_sphere_slider(
            spec,
            "audit_probe",
            PROBE_RADIUS_M,
            PROBE_MASS_KG,
            parked(0),
        );
        add_mesh_cube_slider(spec, "audit_cube", CUBE_HALF_M, CUBE_MASS_KG, parked(1));
    })?;
    let array = TaxelArray::dg5f(env.sim())?;
    let probe = Slider::find(env.sim(), "audit_probe")?;
    let probe_geom = env.sim().geom_id("audit_probe_geom")?.index();
    let mut rig = Rig {
        env,
        array,
        probe,
        probe_geom,
    };
    let mut report = TaxelAudit {
        robot: robot.name,
        taxels: rig.array.layout().len(),
        press_force_n: PRESS_FORCE_N,
        probe_radius_m: PROBE_RADIUS_M,
        never_lit: Vec::new(),
        min_normal_n: 0.0,
        max_taxel_normal_n: 0.0,
        worst_conservation_rel: 0.0,
        off_skin_presses: 0,
        off_skin_unreachable: 0,
        off_skin_leaks: Vec::new(),
        off_skin_unsensed_fraction: 0.0,
        on_skin_unsensed_fraction: 0.0,
        off_skin_geoms: Vec::new(),
        object_presses: Vec::new(),
        flat_faces: Vec::new(),
    };
    let frames = rig.array.layout().world_frames(rig.env.sim());
    let (mut unsensed, mut total) = (0.0, 0.0);
    for (k, [p, n, _, _]) in frames.iter().enumerate() {
        let press = rig.press(p, n, Some(k), &mut report)?;
        if !press.target_lit {
            let region = &rig.array.layout().regions[rig.array.layout().taxels[k].region];
            report.never_lit.push((k, region.name.to_owned()));
        }
        unsensed += press.final_unsensed_n;
        total += press.final_total_n;
    }
    report.on_skin_unsensed_fraction = unsensed / total.max(f64::MIN_POSITIVE);
    let (mut unsensed, mut total) = (0.0, 0.0);
    for (geom, p, n, side) in off_skin_points(&rig) {
        if !reachable(rig.env.sim(), geom, &p, &n, rig.probe_geom) {
            report.off_skin_unreachable += 1;
            continue;
        }
        report.off_skin_presses += 1;
        let name = rig
            .env
            .sim()
            .name_of::<GeomId>(geom)
            .unwrap_or("?")
            .to_owned();
        if !report.off_skin_geoms.contains(&name) {
            report.off_skin_geoms.push(name);
        }
        let press = rig.press(&p, &n, None, &mut report)?;
        if press.max_sensed_n > 0.0 {
            report.off_skin_leaks.push(Leak {
                geom: rig
                    .env
                    .sim()
                    .name_of::<GeomId>(geom)
                    .unwrap_or("?")
                    .to_owned(),
                side_geom_frame: side.into(),
                sensed_n: press.max_sensed_n,
            });
        }
        unsensed += press.final_unsensed_n;
        total += press.final_total_n;
    }
    report.off_skin_unsensed_fraction = unsensed / total.max(f64::MIN_POSITIVE);
    report.object_presses = objects::presses(robot, &mut rig.env, &mut rig.array)?;
    report.flat_faces = fingertip::flat_face(robot)?;
    Ok(report)
}

struct Press {
    target_lit: bool,
    max_sensed_n: f64,
    final_unsensed_n: f64,
    final_total_n: f64,
}

impl Rig {
    /// Presses the probe at `p` (world, at home) along `−n`, checking every step.
    fn press(
        &mut self,
        p: &Vector3<f64>,
        n: &Vector3<f64>,
        target: Option<usize>,
        report: &mut TaxelAudit,
    ) -> Result<Press, AuditError> {
        self.env.reset_home();
        let start = p + n * (PROBE_RADIUS_M + START_GAP_M);
        self.probe.place(self.env.sim_mut(), &start);
        self.env.sim_mut().forward();
        let mut out = Press {
            target_lit: false,
            max_sensed_n: 0.0,
            final_unsensed_n: 0.0,
            final_total_n: 0.0,
        };
        for _ in 0..PRESS_STEPS {
            let (pos, vel) = self.probe.state(self.env.sim());
            let off = start - pos;
            let lateral = off - n * off.dot(n);
            let v_n = vel.dot(n);
            let force = -n * PRESS_FORCE_N + lateral * LATERAL_KP
                - (vel - n * v_n) * LATERAL_KD
                - n * (APPROACH_KD * v_n);
            self.probe.push(self.env.sim_mut(), &force);
            self.env.step()?;
            let forces = self.array.compute(self.env.sim()).to_vec();
            for f in &forces {
                report.min_normal_n = report.min_normal_n.min(f[0]);
                report.max_taxel_normal_n = report.max_taxel_normal_n.max(f[0]);
            }
            if let Some(k) = target {
                out.target_lit |= forces[k][0] > LIT_N;
            }
            report.worst_conservation_rel = report
                .worst_conservation_rel
                .max(conservation_error(self.env.sim(), &self.array));
            let d = self.array.diagnostics();
            out.max_sensed_n = out.max_sensed_n.max(d.sensed_force_n);
            out.final_unsensed_n = d.unsensed_force_n + d.bare_force_n;
            out.final_total_n = d.sensed_force_n + out.final_unsensed_n;
        }
        self.probe.park(self.env.sim_mut());
        Ok(out)
    }
}

/// MuJoCo's force of contact `i` on its second side, world frame, computed here from
/// `mj_contactForce` and the contact frame (independently of the array's own helper).
pub fn mujoco_contact_force(sim: &Sim, i: usize) -> Vector3<f64> {
    let mut local = [0.0f64; 6];
    // SAFETY: `i` indexes a live contact of this data; `local` holds the 6 values written.
    unsafe {
        mj_contactForce(sim.model().ffi(), sim.data().ffi(), i as i32, &mut local);
    }
    let frame = Matrix3::from_row_slice(&sim.data().contact()[i].frame);
    frame.transpose() * Vector3::new(local[0], local[1], local[2])
}

/// The worst relative error, over the regions, of the taxels' sum against the sum of
/// MuJoCo's forces of the contacts the array sensed on that region (relative to the sum of
/// their magnitudes); also checks the unsensed total.
pub fn conservation_error(sim: &Sim, array: &TaxelArray) -> f64 {
    let layout = array.layout();
    let mut expected = vec![Vector3::zeros(); layout.regions.len()];
    let mut scale = vec![0.0; layout.regions.len()];
    let mut unsensed = 0.0;
    for reading in array.readings() {
        let c = &sim.data().contact()[reading.contact];
        let f2 = mujoco_contact_force(sim, reading.contact);
        let geom = layout.regions[reading.region].geom.index() as i32;
        let on_geom = if c.geom[1] == geom { f2 } else { -f2 };
        if reading.sensed {
            expected[reading.region] += on_geom;
            scale[reading.region] += on_geom.norm();
        } else {
            unsensed += on_geom.norm();
        }
    }
    let mut worst: f64 = 0.0;
    for (r, region) in layout.regions.iter().enumerate() {
        let ours: Vector3<f64> = array.world_forces()[region.taxels.clone()].iter().sum();
        let err = (ours - expected[r]).norm();
        if scale[r] > 0.0 {
            worst = worst.max(err / scale[r]);
        } else if err > 0.0 {
            worst = f64::INFINITY; // force on a region that sensed nothing
        }
    }
    let d = array.diagnostics();
    if unsensed > 0.0 {
        worst = worst.max((d.unsensed_force_n - unsensed).abs() / unsensed);
    }
    worst
}

/// A press point off the skin: geom, point and outward normal (world), normal (geom frame).
type OffSkinPoint = (usize, Vector3<f64>, Vector3<f64>, Vector3<f64>);

/// Points on the back and sides of every hand geom, off its skin: `(geom, point, outward
/// normal, normal in the geom frame)`, world frame at home.
fn off_skin_points(rig: &Rig) -> Vec<OffSkinPoint> {
    let sim = rig.env.sim();
    let model = sim.model();
    let data = sim.data();
    let mut out = Vec::new();
    for g in 0..model.ffi().ngeom as usize {
        if !rig.array.is_hand_geom(g) {
            continue;
        }
        let Some(shape) = Shape::of(model.geom_type()[g], model.geom_size()[g]) else {
            continue;
        };
        let (pos, rot) =
            crate::tactile::layout::geom_pose(data.geom_xpos()[g], &data.geom_xmat()[g]);
        for (local_p, local_n) in shape.probe_points() {
            let (p, n) = (pos + rot * local_p, rot * local_n);
            // Off the skin by a clear margin: a probe deflects as it presses, and one
            // at the skin's edge may rightly end up on it.
            if rig.array.on_skin(sim, g, &p, &n, OFF_SKIN_MARGIN) {
                continue;
            }
            out.push((g, p, n, local_n));
        }
    }
    out
}

/// Whether the probe can reach `p` along `−n` without first meeting another hand geom.
fn reachable(sim: &Sim, geom: usize, p: &Vector3<f64>, n: &Vector3<f64>, probe: usize) -> bool {
    let model = sim.model();
    let data = sim.data();
    let centre = p + n * PROBE_RADIUS_M;
    (0..model.ffi().ngeom as usize)
        .filter(|&h| h != geom && h != probe)
        .filter(|&h| model.geom_contype()[h] != 0 || model.geom_conaffinity()[h] != 0)
        .filter(|&h| model.geom_bodyid()[h] != 0)
        .all(|h| {
            let Some(shape) = Shape::of(model.geom_type()[h], model.geom_size()[h]) else {
                return true;
            };
            let (pos, rot) =
                crate::tactile::layout::geom_pose(data.geom_xpos()[h], &data.geom_xmat()[h]);
            shape.distance(&(rot.inverse() * (centre - pos))) > PROBE_RADIUS_M + 0.0005
        })
}
