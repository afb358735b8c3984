//! Objects pressed on the skin by the taxel audit: a cube mesh and a flex grid on the
//! palm and on a finger, to check that meshes and flex spread through the same geometry
//! queries as primitives (see [`super`]).

use serde::Serialize;

use super::taxels::{LATERAL_KD, LATERAL_KP, LIT_N, conservation_error};
use super::{AuditError, FlexNodes, Slider, add_flex_grid, probe_scene};
use crate::robot::RobotSpec;
use crate::robot_sim::RobotSim;
use crate::sim::Sim;
use crate::tactile::TaxelArray;

/// A mesh or flex object pressed on the skin.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectPress {
    /// `mesh` (a cube mesh) or `flex` (a trilinear flex grid).
    pub object: &'static str,
    /// The region pressed.
    pub region: &'static str,
    /// Taxels lit at the end of the press.
    pub lit_taxels: usize,
    /// Force sensed at the end, N.
    pub sensed_n: f64,
    /// Sensed contacts spread without the object's geometry.
    pub unmodelled_contacts: usize,
    /// Worst conservation error over the press.
    pub conservation_rel: f64,
}

/// Half-size and mass of the mesh cube, m and kg.
pub(super) const CUBE_HALF_M: f64 = 0.006;
pub(super) const CUBE_MASS_KG: f64 = 0.01;
/// Regions the mesh and the flex are pressed on (at the taxel nearest their centroid).
const OBJECT_REGIONS: [&str; 2] = ["palm", "index_proximal"];
/// Force of the object presses, N, and their length in steps.
const OBJECT_FORCE_N: f64 = 2.0;
const OBJECT_STEPS: usize = 150;

/// Presses the cube (already in `env`'s scene as `audit_cube`) and a flex grid (in a
/// scene of its own) on each of [`OBJECT_REGIONS`].
pub(super) fn presses(
    robot: &'static RobotSpec,
    env: &mut RobotSim,
    array: &mut TaxelArray,
) -> Result<Vec<ObjectPress>, AuditError> {
    let mut out = Vec::new();
    for region in OBJECT_REGIONS {
        let Some(k) = array.layout().central_taxel(env.sim(), region) else {
            continue;
        };
        let [p, n, _, _] = array.layout().world_frames(env.sim())[k];
        let cube = Slider::find(env.sim(), "audit_cube")?;
        env.reset_home();
        let start = p + n * (CUBE_HALF_M * 3f64.sqrt() + 0.001);
        cube.place(env.sim_mut(), &start);
        env.sim_mut().forward();
        let press = object_press(env, array, "mesh", region, |sim| {
            let (pos, v) = cube.state(sim);
            let off = start - pos;
            let lateral = off - n * off.dot(&n);
            cube.push(
                sim,
                &(-n * OBJECT_FORCE_N + lateral * LATERAL_KP - v * LATERAL_KD),
            );
        })?;
        cube.park(env.sim_mut());
        out.push(press);
        let mut soft = probe_scene(robot, |spec| {
            add_flex_grid(spec, "audit_flex", &(p + n * 0.0095));
        })?;
        let mut array = TaxelArray::dg5f(soft.sim())?;
        let nodes = FlexNodes::of_first_flex(soft.sim());
        out.push(object_press(
            &mut soft,
            &mut array,
            "flex",
            region,
            |sim| {
                nodes.push(sim, &(-n * OBJECT_FORCE_N));
            },
        )?);
    }
    Ok(out)
}

/// Steps `env` with `drive` applying the load, then reads the array.
fn object_press(
    env: &mut RobotSim,
    array: &mut TaxelArray,
    object: &'static str,
    region: &'static str,
    mut drive: impl FnMut(&mut Sim),
) -> Result<ObjectPress, AuditError> {
    let mut worst: f64 = 0.0;
    for _ in 0..OBJECT_STEPS {
        drive(env.sim_mut());
        env.step()?;
        array.compute(env.sim());
        worst = worst.max(conservation_error(env.sim(), array));
    }
    let d = array.diagnostics();
    Ok(ObjectPress {
        object,
        region,
        lit_taxels: array.forces().iter().filter(|f| f[0] > LIT_N).count(),
        sensed_n: d.sensed_force_n,
        unmodelled_contacts: d.unmodelled_contacts,
        conservation_rel: worst,
    })
}
