//! Tactile sensing. The whole-hand taxel array ([`TaxelArray`]) synthesises, at every
//! control step, a 3-component force per taxel (normal, shear-x, shear-y, N, in each
//! taxel's frame) from MuJoCo's contacts on the sensorised geoms; the simulated Digit360
//! fingertips ([`digit360`]) render RGB tactile images.
//!
//! **Physics gives the magnitude, geometry the spread.** For each contact on a
//! sensorised geom, the contact force that geom receives (`mj_contactForce`, rotated to
//! world) is split over the taxels of that geom with weights from the shape actually
//! touching it: a taxel's weight is how deep it sits inside the other shape's surface
//! inflated by the skin thickness, `max(0, skin − sdf_other(taxel))`, with analytic signed
//! distances for MuJoCo's primitives. For shapes without one (meshes, flex) the other
//! surface is approximated by its tangent plane at the contact, within a 5 mm radius.
//! When no taxel is within the skin (a contact between two taxels of a coarse grid), the
//! nearest taxel takes the whole force. The weights are normalised per contact, so the
//! taxel forces of each geom sum exactly to the contact force it receives.
//!
//! **Sign convention.** The normal component is compressive-positive (`−f·n` for the force
//! `f` on the hand and the outward normal `n`); shear is `f·t1`, `f·t2`, with `t1` along
//! the finger towards the tip. No contact gives exact zeros. The optional noise model
//! ([`NoiseConfig`], off by default) adds zero-mean Gaussian noise to every component.

pub mod dg5f;
pub mod digit360;
pub mod layout;
mod sdf;

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use dg5f::{DG5F_TAXELS, dg5f_regions};
pub use digit360::{DIGIT360_FINGERS, Digit360Array, Digit360Config, Digit360Error};
pub use layout::{LayoutError, Patch, Region, RegionSpec, Taxel, TaxelLayout};

use crate::sim::Sim;
use layout::geom_pose;
use sdf::Shape;

/// Radius of the tangent-plane fallback around the contact point, m.
const FALLBACK_RADIUS_M: f64 = 0.005;

/// Sensor noise, off unless configured.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NoiseConfig {
    /// Standard deviation of the additive noise floor, N.
    pub std_n: f64,
    /// Extra standard deviation proportional to each component's magnitude.
    pub relative: f64,
    /// Seed of the noise stream (use one per episode for reproducible rollouts).
    pub seed: u64,
}

/// Settings of the taxel array.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TactileConfig {
    /// Skin thickness, m: how far outside the other surface a taxel still feels it.
    pub skin_m: f64,
    /// Optional noise model.
    pub noise: Option<NoiseConfig>,
}

impl Default for TactileConfig {
    fn default() -> Self {
        Self {
            skin_m: 0.002,
            noise: None,
        }
    }
}

/// The taxel array of a hand, bound to one model.
#[derive(Debug, Clone)]
pub struct TaxelArray {
    layout: TaxelLayout,
    /// Region of each geom id, if sensorised.
    region_of_geom: Vec<Option<usize>>,
    config: TactileConfig,
    /// Force on the hand at each taxel, world frame.
    world: Vec<Vector3<f64>>,
    /// [normal, shear-x, shear-y] per taxel, N.
    output: Vec<[f64; 3]>,
    weights: Vec<f64>,
    rng: Option<ChaCha8Rng>,
}

impl TaxelArray {
    /// The array described by `specs` on `sim`'s model.
    ///
    /// # Errors
    /// [`LayoutError`] naming the region or geom that does not fit.
    pub fn new(
        sim: &Sim,
        specs: &[RegionSpec],
        config: TactileConfig,
    ) -> Result<Self, LayoutError> {
        let layout = TaxelLayout::generate(sim, specs)?;
        let mut region_of_geom = vec![None; sim.model().ffi().ngeom as usize];
        for (r, region) in layout.regions.iter().enumerate() {
            region_of_geom[region.geom.index()] = Some(r);
        }
        let n = layout.len();
        let rng = config
            .noise
            .as_ref()
            .map(|noise| ChaCha8Rng::seed_from_u64(noise.seed));
        Ok(Self {
            layout,
            region_of_geom,
            config,
            world: vec![Vector3::zeros(); n],
            output: vec![[0.0; 3]; n],
            weights: Vec::new(),
            rng,
        })
    }

    /// The 748-taxel DG-5F array with default settings.
    ///
    /// # Errors
    /// As [`TaxelArray::new`].
    pub fn dg5f(sim: &Sim) -> Result<Self, LayoutError> {
        Self::new(sim, &dg5f_regions(), TactileConfig::default())
    }

    /// The layout.
    pub fn layout(&self) -> &TaxelLayout {
        &self.layout
    }

    /// The last computed [normal, shear-x, shear-y] per taxel, N.
    pub fn forces(&self) -> &[[f64; 3]] {
        &self.output
    }

    /// The last computed force on the hand at each taxel, N, world frame.
    pub fn world_forces(&self) -> &[Vector3<f64>] {
        &self.world
    }

    /// Restarts the noise stream (call at episode reset).
    pub fn reset_noise(&mut self, seed: u64) {
        if let Some(noise) = &mut self.config.noise {
            noise.seed = seed;
            self.rng = Some(ChaCha8Rng::seed_from_u64(seed));
        }
    }

    /// Synthesises the taxel forces from the contacts of the current state. Call it after
    /// a step (the contact forces are those of the last constraint solve).
    pub fn compute(&mut self, sim: &Sim) -> &[[f64; 3]] {
        self.world.iter_mut().for_each(|f| *f = Vector3::zeros());
        let data = sim.data();
        for (i, contact) in data.contact().iter().enumerate() {
            let sides = [
                (contact.geom1, contact.geom2, -1.0),
                (contact.geom2, contact.geom1, 1.0),
            ];
            let mut force = None;
            for (geom, other, sign) in sides {
                let Some(region) = usize::try_from(geom)
                    .ok()
                    .and_then(|g| self.region_of_geom.get(g).copied().flatten())
                else {
                    continue;
                };
                let f = *force.get_or_insert_with(|| contact_force_world(sim, i));
                self.spread(sim, region, other, i, f * sign);
            }
        }
        self.project(sim);
        self.add_noise();
        &self.output
    }

    /// Splits `force` (on the region's geom, world) over the region's taxels.
    fn spread(
        &mut self,
        sim: &Sim,
        region: usize,
        other: i32,
        contact: usize,
        force: Vector3<f64>,
    ) {
        let data = sim.data();
        let model = sim.model();
        let c = &data.contact()[contact];
        let r = &self.layout.regions[region];
        let g = r.geom.index();
        let (pg, rg) = geom_pose(data.geom_xpos()[g], &data.geom_xmat()[g]);
        let taxels = &self.layout.taxels[r.taxels.clone()];
        let points: Vec<Vector3<f64>> = taxels
            .iter()
            .map(|t| pg + rg * Vector3::from(t.pos))
            .collect();
        let skin = self.config.skin_m;
        let shape = usize::try_from(other).ok().and_then(|o| {
            Shape::of(model.geom_type()[o], model.geom_size()[o])
                .map(|s| (s, geom_pose(data.geom_xpos()[o], &data.geom_xmat()[o])))
        });
        let contact_pos = Vector3::from(c.pos);
        self.weights.clear();
        match shape {
            Some((shape, (po, ro))) => {
                let inv = ro.inverse();
                self.weights.extend(
                    points
                        .iter()
                        .map(|x| (skin - shape.distance(&(inv * (x - po)))).max(0.0)),
                );
            }
            None => {
                // Tangent plane of the other surface at the contact, facing this geom.
                let n = Vector3::new(c.frame[0], c.frame[1], c.frame[2]);
                let outward = if c.geom1 == r.geom.index() as i32 {
                    -n
                } else {
                    n
                };
                self.weights.extend(points.iter().map(|x| {
                    let d = (x - contact_pos).dot(&outward);
                    let lateral2 = ((x - contact_pos) - outward * d).norm_squared();
                    (skin - d).max(0.0) * (1.0 - lateral2 / FALLBACK_RADIUS_M.powi(2)).max(0.0)
                }));
            }
        }
        let total: f64 = self.weights.iter().sum();
        if total > 0.0 {
            for (k, w) in self.weights.iter().enumerate() {
                self.world[r.taxels.start + k] += force * (w / total);
            }
        } else if let Some(nearest) = (0..points.len()).min_by(|&a, &b| {
            (points[a] - contact_pos)
                .norm_squared()
                .total_cmp(&(points[b] - contact_pos).norm_squared())
        }) {
            self.world[r.taxels.start + nearest] += force;
        }
    }

    /// World forces → [normal (compressive +), shear-x, shear-y] in each taxel's frame.
    fn project(&mut self, sim: &Sim) {
        let data = sim.data();
        for region in &self.layout.regions {
            let g = region.geom.index();
            let (_, rg) = geom_pose(data.geom_xpos()[g], &data.geom_xmat()[g]);
            for k in region.taxels.clone() {
                let f = self.world[k];
                if f == Vector3::zeros() {
                    self.output[k] = [0.0; 3];
                    continue;
                }
                let t = &self.layout.taxels[k];
                let (n, t1, t2) = (
                    rg * Vector3::from(t.normal),
                    rg * Vector3::from(t.t1),
                    rg * Vector3::from(t.t2),
                );
                self.output[k] = [-f.dot(&n), f.dot(&t1), f.dot(&t2)];
            }
        }
    }

    fn add_noise(&mut self) {
        let (Some(noise), Some(rng)) = (&self.config.noise, &mut self.rng) else {
            return;
        };
        for v in self.output.iter_mut().flatten() {
            let std = noise.std_n + noise.relative * v.abs();
            // Box–Muller.
            let (u1, u2): (f64, f64) = (rng.random::<f64>().max(f64::MIN_POSITIVE), rng.random());
            *v += std * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        }
    }
}

/// The force of contact `i` in world coordinates, as received by its `geom2`.
pub fn contact_force_world(sim: &Sim, i: usize) -> Vector3<f64> {
    let data = sim.data();
    let local = data.contact_force(i);
    let frame = data.contact()[i].frame;
    Vector3::from_fn(|r, _| (0..3).map(|k| frame[3 * k + r] * local[k]).sum::<f64>())
}

/// The total contact force geom `geom` receives, N, world frame.
pub fn geom_contact_force(sim: &Sim, geom: usize) -> Vector3<f64> {
    let mut total = Vector3::zeros();
    for (i, c) in sim.data().contact().iter().enumerate() {
        if c.geom2 == geom as i32 {
            total += contact_force_world(sim, i);
        }
        if c.geom1 == geom as i32 {
            total -= contact_force_world(sim, i);
        }
    }
    total
}
