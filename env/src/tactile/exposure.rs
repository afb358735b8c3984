//! Where a hand's skin is exposed: a point on a geom's surface is **shielded** when it
//! lies inside another geom of the same hand that can never collide with this one (same
//! or welded body, a parent or child body under MuJoCo's parent filter, an explicitly
//! excluded pair, or contype/conaffinity bits that never match). Such a geom keeps every
//! object off the point, so a taxel there could never be lit: the review found 64 of the
//! 168 palm taxels under the thumb's and the little finger's metacarpal blocks.
//!
//! [`Exposure`] finds the shielding geoms of a geom once and samples the joints that move
//! them relative to it: the current (home) pose, each joint alone at 9 points over its
//! range, and 16 seeded random poses over all of them together. A point is exposed when
//! it stays at least [`CLEARANCE_M`] outside every shielding geom in every sample.

use mujoco_rs::mujoco_c::mj_kinematics;
use mujoco_rs::prelude::{MjData, MjModel, MjtJoint};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::layout::geom_pose;
use super::sdf::Shape;
use crate::sim::Sim;

/// How far outside every shielding geom an exposed point stays, m.
pub(crate) const CLEARANCE_M: f64 = 0.0005;
/// Radius of the smallest fingertip-like probe that must reach an exposed point at home
/// without meeting another hand geom first, m.
pub(crate) const TOUCH_RADIUS_M: f64 = 0.003;
/// Samples per joint over its range.
const PER_JOINT: usize = 9;
/// Random joint-space samples.
const RANDOM_POSES: usize = 16;

/// Every other collidable geom of the hand at home, in the region geom's frame: what a
/// probe must get past to touch a point.
#[derive(Debug, Clone)]
pub(crate) struct Neighbours {
    shapes: Vec<(Shape, Vector3<f64>, UnitQuaternion<f64>)>,
}

impl Neighbours {
    /// The hand's other primitive geoms around `geom` at the current pose.
    pub(crate) fn of_geom(sim: &Sim, geom: usize) -> Self {
        let model = sim.model();
        let data = sim.data();
        let root = |g: usize| model.body_rootid()[model.geom_bodyid()[g] as usize];
        let (pg, rg) = geom_pose(data.geom_xpos()[geom], &data.geom_xmat()[geom]);
        let inv = rg.inverse();
        let shapes = (0..model.ffi().ngeom as usize)
            .filter(|&h| h != geom && model.geom_bodyid()[h] != 0 && root(h) == root(geom))
            .filter(|&h| model.geom_contype()[h] != 0 || model.geom_conaffinity()[h] != 0)
            .filter_map(|h| {
                let shape = Shape::of(model.geom_type()[h], model.geom_size()[h])?;
                let (ph, rh) = geom_pose(data.geom_xpos()[h], &data.geom_xmat()[h]);
                Some((shape, inv * (ph - pg), inv * rh))
            })
            .collect();
        Self { shapes }
    }

    /// Whether a sphere of [`TOUCH_RADIUS_M`] resting on `p` (outward normal `n`, region
    /// geom frame) clears every neighbour.
    pub(crate) fn touchable(&self, p: &Vector3<f64>, n: &Vector3<f64>) -> bool {
        let centre = p + n * TOUCH_RADIUS_M;
        self.shapes.iter().all(|(shape, pos, rot)| {
            shape.distance(&(rot.inverse() * (centre - pos))) >= TOUCH_RADIUS_M + CLEARANCE_M
        })
    }
}

/// A geom of the hand that can shield the region's geom, and its shape.
#[derive(Debug, Clone, Copy)]
struct Shield {
    geom: usize,
    shape: Shape,
}

/// The shielding geoms of one geom, posed relative to it in every sampled configuration.
#[derive(Debug, Clone)]
pub(crate) struct Exposure {
    /// Per sample, per shield: the shield's pose in the region geom's frame.
    poses: Vec<Vec<(Vector3<f64>, UnitQuaternion<f64>)>>,
    shields: Vec<Shield>,
}

/// A shielding geom whose shape has no analytic distance (a mesh in the hand).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct UnsupportedShield {
    pub geom: usize,
}

impl Exposure {
    /// The shields of `geom` and their poses over the joint samples.
    pub(crate) fn of_geom(sim: &Sim, geom: usize) -> Result<Self, UnsupportedShield> {
        let model = sim.model();
        let mut shields = Vec::new();
        for h in 0..model.ffi().ngeom as usize {
            if h == geom || !can_shield(model, geom, h) {
                continue;
            }
            let shape = Shape::of(model.geom_type()[h], model.geom_size()[h])
                .ok_or(UnsupportedShield { geom: h })?;
            shields.push(Shield { geom: h, shape });
        }
        let joints = moving_joints(model, geom, &shields);
        let mut data = MjData::try_new(model).map_err(|_| UnsupportedShield { geom })?;
        let home: Vec<f64> = sim.data().qpos().to_vec();
        let mut samples = vec![home.clone()];
        for &j in &joints {
            let (adr, [lo, hi]) = (model.jnt_qposadr()[j] as usize, model.jnt_range()[j]);
            for i in 0..PER_JOINT {
                let mut q = home.clone();
                q[adr] = lo + (hi - lo) * i as f64 / (PER_JOINT - 1) as f64;
                samples.push(q);
            }
        }
        if !joints.is_empty() {
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            for _ in 0..RANDOM_POSES {
                let mut q = home.clone();
                for &j in &joints {
                    let [lo, hi] = model.jnt_range()[j];
                    q[model.jnt_qposadr()[j] as usize] = lo + (hi - lo) * rng.random::<f64>();
                }
                samples.push(q);
            }
        }
        let poses = samples
            .iter()
            .map(|q| {
                data.qpos_mut().copy_from_slice(q);
                // SAFETY: `data` was made for `model` and qpos has nq values.
                unsafe { mj_kinematics(model.ffi(), data.ffi_mut()) };
                let (pg, rg) = geom_pose(data.geom_xpos()[geom], &data.geom_xmat()[geom]);
                let inv = rg.inverse();
                shields
                    .iter()
                    .map(|s| {
                        let (ph, rh) =
                            geom_pose(data.geom_xpos()[s.geom], &data.geom_xmat()[s.geom]);
                        (inv * (ph - pg), inv * rh)
                    })
                    .collect()
            })
            .collect();
        Ok(Self { poses, shields })
    }

    /// The smallest signed distance, m, from `p` (region geom frame) to any shield over
    /// all samples, and that shield's geom (`+∞` and `None` without shields).
    pub(crate) fn clearance(&self, p: &Vector3<f64>) -> (f64, Option<usize>) {
        let mut min = (f64::INFINITY, None);
        for sample in &self.poses {
            for (s, (pos, rot)) in self.shields.iter().zip(sample) {
                let d = s.shape.distance(&(rot.inverse() * (p - pos)));
                if d < min.0 {
                    min = (d, Some(s.geom));
                }
            }
        }
        min
    }

    /// Whether `p` (region geom frame) is exposed.
    pub(crate) fn exposed(&self, p: &Vector3<f64>) -> bool {
        self.clearance(p).0 >= CLEARANCE_M
    }
}

/// Whether geom `h` can shield geom `g`: it collides with something, is in the same
/// kinematic tree, and MuJoCo never lets it collide with `g`.
fn can_shield(model: &MjModel, g: usize, h: usize) -> bool {
    let (ct, ca) = (model.geom_contype(), model.geom_conaffinity());
    if ct[h] == 0 && ca[h] == 0 {
        return false; // visual only: it stops nothing
    }
    let (bg, bh) = (
        model.geom_bodyid()[g] as usize,
        model.geom_bodyid()[h] as usize,
    );
    if model.body_rootid()[bg] != model.body_rootid()[bh] {
        return false;
    }
    let weld = model.body_weldid();
    let parent = model.body_parentid();
    let (wg, wh) = (weld[bg] as usize, weld[bh] as usize);
    let filter_parent = model.ffi().opt.disableflags
        & mujoco_rs::prelude::MjtDisableBit::mjDSBL_FILTERPARENT as i32
        == 0;
    let weld_parent = |w: usize| weld[parent[w] as usize] as usize;
    let filtered = wg == wh
        || (filter_parent
            && wg != 0
            && wh != 0
            && (wg == weld_parent(wh) || wh == weld_parent(wg)));
    let excluded = model.exclude_signature().iter().any(|&sig| {
        let (a, b) = ((sig >> 16) as usize, (sig & 0xffff) as usize);
        let pair = |x: usize, y: usize| (a == x && b == y) || (a == y && b == x);
        pair(bg, bh) || pair(wg, wh)
    });
    let bits_never_meet = ct[g] & ca[h] == 0 && ct[h] & ca[g] == 0;
    filtered || excluded || bits_never_meet
}

/// The hinge and slide joints on the paths from `g`'s body and each shield's body up to
/// their common ancestor: the joints that move a shield relative to `g`.
fn moving_joints(model: &MjModel, g: usize, shields: &[Shield]) -> Vec<usize> {
    let parent = model.body_parentid();
    let chain = |mut b: usize| {
        let mut out = vec![b];
        while b != 0 {
            b = parent[b] as usize;
            out.push(b);
        }
        out
    };
    let from_g = chain(model.geom_bodyid()[g] as usize);
    let mut bodies = Vec::new();
    for s in shields {
        let from_h = chain(model.geom_bodyid()[s.geom] as usize);
        let common = from_h
            .iter()
            .find(|b| from_g.contains(b))
            .copied()
            .unwrap_or(0);
        for path in [&from_g, &from_h] {
            bodies.extend(path.iter().take_while(|&&b| b != common).copied());
        }
    }
    bodies.sort_unstable();
    bodies.dedup();
    let mut joints: Vec<usize> = (0..model.ffi().njnt as usize)
        .filter(|&j| {
            bodies.contains(&(model.jnt_bodyid()[j] as usize))
                && matches!(
                    model.jnt_type()[j],
                    MjtJoint::mjJNT_HINGE | MjtJoint::mjJNT_SLIDE
                )
                && model.jnt_limited()[j]
        })
        .collect();
    joints.sort_unstable();
    joints
}

/// `count` points spread evenly over `candidates`: farthest-point seeding from the
/// candidate nearest the centroid, then Lloyd iterations that move each point to the
/// candidate nearest the centroid of its Voronoi cell. Deterministic.
pub(crate) fn spread_evenly(candidates: &[Vector3<f64>], count: usize) -> Vec<usize> {
    if candidates.len() <= count {
        return (0..candidates.len()).collect();
    }
    let centroid = candidates.iter().sum::<Vector3<f64>>() / candidates.len() as f64;
    let nearest_to = |c: &Vector3<f64>| {
        (0..candidates.len())
            .min_by(|&a, &b| {
                (candidates[a] - c)
                    .norm_squared()
                    .total_cmp(&(candidates[b] - c).norm_squared())
            })
            .unwrap_or(0)
    };
    let mut chosen = vec![nearest_to(&centroid)];
    let mut dist: Vec<f64> = candidates
        .iter()
        .map(|p| (p - candidates[chosen[0]]).norm_squared())
        .collect();
    while chosen.len() < count {
        let next = (0..candidates.len())
            .max_by(|&a, &b| dist[a].total_cmp(&dist[b]))
            .unwrap_or(0);
        chosen.push(next);
        for (d, p) in dist.iter_mut().zip(candidates) {
            *d = d.min((p - candidates[next]).norm_squared());
        }
    }
    for _ in 0..12 {
        let mut sums = vec![(Vector3::zeros(), 0usize); count];
        for p in candidates {
            let cell = (0..count)
                .min_by(|&a, &b| {
                    (candidates[chosen[a]] - p)
                        .norm_squared()
                        .total_cmp(&(candidates[chosen[b]] - p).norm_squared())
                })
                .unwrap_or(0);
            sums[cell].0 += p;
            sums[cell].1 += 1;
        }
        let moved: Vec<usize> = sums
            .iter()
            .zip(&chosen)
            .map(|((sum, n), &old)| {
                if *n == 0 {
                    old
                } else {
                    nearest_to(&(sum / *n as f64))
                }
            })
            .collect();
        if moved == chosen {
            break;
        }
        chosen = moved;
    }
    chosen.sort_unstable();
    chosen.dedup();
    // Two cells that settled on one candidate: refill farthest-first.
    while chosen.len() < count {
        let next = (0..candidates.len())
            .filter(|i| !chosen.contains(i))
            .max_by(|&a, &b| {
                let d = |i: usize| {
                    chosen
                        .iter()
                        .map(|&c| (candidates[c] - candidates[i]).norm_squared())
                        .fold(f64::INFINITY, f64::min)
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap_or(0);
        chosen.push(next);
        chosen.sort_unstable();
    }
    chosen
}
