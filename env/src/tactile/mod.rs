//! Tactile sensing. The whole-hand taxel array ([`TaxelArray`]) synthesises, at every
//! control step, a 3-component force per taxel (normal, shear-x, shear-y, N, in each
//! taxel's frame) from MuJoCo's contacts on the sensorised geoms; the simulated Digit360
//! fingertips ([`digit360`]) render RGB tactile images.
//!
//! **Physics gives the magnitude, geometry the spread.** Each contact's force on a
//! sensorised geom (`mj_contactForce`, rotated to world) goes to the taxels of the skin
//! that covers the contact's location ([`spread`]): weighted by how deep each taxel sits
//! inside the touching shape's surface inflated by the skin thickness, with the touching
//! surface found by MuJoCo's own ray queries for every geom type, meshes and flex
//! included ([`query`]). The weights of each contact sum to one, so a region's taxels sum
//! exactly to the force of its sensed contacts.
//!
//! **Only skin senses.** The skin covers the inner surfaces of the fingers and the palm
//! (the 748 taxels of [`dg5f`]). A contact off every patch of its geom (the back or the
//! side of a finger, the back of the palm) registers nothing; its force is reported in
//! [`TactileDiagnostics::unsensed_force_n`], and a contact on a hand geom with no skin at
//! all (knuckle housings, the wrist) in [`TactileDiagnostics::bare_force_n`].
//!
//! **Sign convention.** The normal component is compressive-positive (`−f·n` for the force
//! `f` on the hand and the outward normal `n`) and never negative ([`spread`] shows why);
//! shear is `f·t1`, `f·t2`, with `t1` along the finger towards the tip. No contact gives
//! exact zeros. The optional noise model ([`NoiseConfig`], off by default) adds zero-mean
//! Gaussian noise to every component.

pub mod account;
pub mod audit;
pub mod dg5f;
pub mod digit360;
mod exposure;
pub mod layout;
mod patches;
pub mod query;
mod sdf;
pub mod spread;

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use dg5f::{DG5F_TAXELS, dg5f_regions};
pub use digit360::{DIGIT360_FINGERS, Digit360Array, Digit360Config, Digit360Error};
pub use layout::{LayoutError, Patch, Region, RegionSpec, Taxel, TaxelLayout};

use crate::sim::Sim;
use layout::geom_pose;
use query::Surface;
use spread::{ContactOnSkin, Spread, WorldTaxel};

/// Where the contact force on the hand went in the last [`TaxelArray::compute`]. The
/// sensed, unsensed and bare sums hold the contacts between the robot and an object, and
/// `surroundings_force_n` those with the static surroundings (the table:
/// [`account::is_surroundings_geom`]), each contact once; a contact between two robot
/// geoms (a finger on a finger) goes to `self_force_n` instead, once per side. The taxels
/// feel every one of them.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct TactileDiagnostics {
    /// Sum of the force magnitudes of the contacts on the skin, N.
    pub sensed_force_n: f64,
    /// Sum of the force magnitudes of contacts on sensorised geoms but off their skin, N.
    pub unsensed_force_n: f64,
    /// Sum of the force magnitudes of contacts on hand geoms that carry no skin, N.
    pub bare_force_n: f64,
    /// Sum of the force magnitudes of contacts between the robot and the static
    /// surroundings, on the skin or not, N.
    pub surroundings_force_n: f64,
    /// Sum of the force magnitudes of contacts between two robot geoms, per side, N.
    pub self_force_n: f64,
    /// Contacts on the skin.
    pub sensed_contacts: usize,
    /// Contacts on sensorised geoms but off their skin.
    pub unsensed_contacts: usize,
    /// Sensed contacts whose other shape has no ray query (spread by distance only).
    pub unmodelled_contacts: usize,
}

/// One contact on a sensorised geom, as the array read it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ContactReading {
    /// Index into `mjData.contact`.
    pub contact: usize,
    /// The region of the sensorised side.
    pub region: usize,
    /// The force on the sensorised geom, N, world frame.
    pub force_world_n: [f64; 3],
    /// Whether it landed on the skin.
    pub sensed: bool,
}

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
    /// Whether each geom id belongs to the hand (same kinematic tree as the skin).
    hand_geom: Vec<bool>,
    diagnostics: TactileDiagnostics,
    readings: Vec<ContactReading>,
    /// Per region: world taxels of this step (filled on first use).
    world_taxels: Vec<Vec<WorldTaxel>>,
    /// Gap of each taxel to each (region, other surface) pair met this step (`NaN`: not
    /// yet cast), so contacts of one pair share their ray casts.
    gap_pairs: Vec<((usize, Surface), Vec<f64>)>,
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
        let model = sim.model();
        let ngeom = model.ffi().ngeom as usize;
        let mut region_of_geom = vec![None; ngeom];
        for (r, region) in layout.regions.iter().enumerate() {
            region_of_geom[region.geom.index()] = Some(r);
        }
        let roots: Vec<i32> = layout
            .regions
            .iter()
            .map(|r| model.body_rootid()[model.geom_bodyid()[r.geom.index()] as usize])
            .collect();
        let hand_geom = (0..ngeom)
            .map(|g| {
                let body = model.geom_bodyid()[g] as usize;
                body != 0 && roots.contains(&model.body_rootid()[body])
            })
            .collect();
        let n = layout.len();
        let n_regions = layout.regions.len();
        let rng = config
            .noise
            .as_ref()
            .map(|noise| ChaCha8Rng::seed_from_u64(noise.seed));
        Ok(Self {
            layout,
            region_of_geom,
            hand_geom,
            diagnostics: TactileDiagnostics::default(),
            readings: Vec::new(),
            world_taxels: vec![Vec::new(); n_regions],
            gap_pairs: Vec::new(),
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

    /// Whether geom `g` belongs to the hand (the kinematic tree that carries the skin).
    pub fn is_hand_geom(&self, g: usize) -> bool {
        self.hand_geom.get(g).copied().unwrap_or(false)
    }

    /// Whether a contact at `p` (world) with outward normal `n` on geom `g` lies on the
    /// skin, by the coverage rule of [`spread`] (taken at friction 1, i.e. 45°) with the
    /// cover radius scaled by `margin` (1: the rule itself).
    pub fn on_skin(
        &self,
        sim: &Sim,
        g: usize,
        p: &Vector3<f64>,
        n: &Vector3<f64>,
        margin: f64,
    ) -> bool {
        let Some(region) = self.region_of_geom.get(g).copied().flatten() else {
            return false;
        };
        let r = &self.layout.regions[region];
        let (pg, rg) = geom_pose(sim.data().geom_xpos()[g], &sim.data().geom_xmat()[g]);
        self.layout.taxels[r.taxels.clone()].iter().any(|t| {
            (rg * Vector3::from(t.normal)).dot(n) >= std::f64::consts::FRAC_1_SQRT_2
                && (pg + rg * Vector3::from(t.pos) - p).norm() <= t.cover_radius_m * margin
        })
    }

    /// Where the contact force went in the last [`TaxelArray::compute`].
    pub fn diagnostics(&self) -> &TactileDiagnostics {
        &self.diagnostics
    }

    /// Every robot–non-robot contact of the last [`TaxelArray::compute`] with its column of
    /// [`account::TAXEL_ACCOUNT`]: the surroundings', else sensed or unsensed by its
    /// reading on a sensorised geom, else bare. Summed by column they are the
    /// [`TactileDiagnostics`] sums the account stores.
    pub fn accounted_contacts(&self, sim: &Sim) -> Vec<account::AccountedContact> {
        let mut out = Vec::new();
        for (i, c) in sim.data().contact().iter().enumerate() {
            let Some((g, touched)) = account::robot_side(c.geom, c.flex, |g| self.is_hand_geom(g))
            else {
                continue;
            };
            use account::taxel_column::{BARE, SENSED, SURROUNDINGS, UNSENSED};
            let column = if account::is_surroundings_touched(sim, touched) {
                SURROUNDINGS
            } else {
                match self.readings.iter().find(|r| r.contact == i) {
                    Some(r) if r.sensed => SENSED,
                    Some(_) => UNSENSED,
                    None => BARE,
                }
            };
            out.push(account::AccountedContact {
                contact: i,
                robot_geom: g,
                touched,
                column,
                force_n: contact_force_world(sim, i).norm(),
            });
        }
        out
    }

    /// Every contact on a sensorised geom in the last [`TaxelArray::compute`].
    pub fn readings(&self) -> &[ContactReading] {
        &self.readings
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
        self.world_taxels.iter_mut().for_each(Vec::clear);
        self.diagnostics = TactileDiagnostics::default();
        self.readings.clear();
        self.gap_pairs.clear();
        let data = sim.data();
        for (i, contact) in data.contact().iter().enumerate() {
            let sides = Surface::of_contact(contact.geom, contact.flex);
            let mut force = None;
            for s in 0..2 {
                let Some(Surface::Geom(geom)) = sides[s] else {
                    continue;
                };
                let Some(other) = sides[1 - s] else { continue };
                let region = self.region_of_geom.get(geom).copied().flatten();
                if region.is_none() && !self.hand_geom.get(geom).copied().unwrap_or(false) {
                    continue;
                }
                // The force on side 1 is +F along the frame normal (side 0 → side 1).
                let f1 = *force.get_or_insert_with(|| contact_force_world(sim, i));
                let on_geom = if s == 1 { f1 } else { -f1 };
                let self_contact = matches!(other, Surface::Geom(g) if self.hand_geom.get(g).copied().unwrap_or(false));
                let d = &mut self.diagnostics;
                // the account's column of this contact (none for a self-contact)
                let column = if self_contact {
                    d.self_force_n += on_geom.norm();
                    None
                } else if matches!(other, Surface::Geom(g) if account::is_surroundings_geom(sim, g))
                {
                    d.surroundings_force_n += on_geom.norm();
                    None
                } else {
                    Some(())
                };
                let Some(region) = region else {
                    if column.is_some() {
                        d.bare_force_n += on_geom.norm();
                    }
                    continue;
                };
                let n = Vector3::new(contact.frame[0], contact.frame[1], contact.frame[2]);
                let skin_contact = ContactOnSkin {
                    pos: Vector3::from(contact.pos),
                    normal: if s == 0 { n } else { -n },
                    mu: contact.friction[0],
                    other,
                };
                self.spread(sim, region, i, &skin_contact, on_geom, column.is_some());
            }
        }
        self.project(sim);
        self.add_noise();
        &self.output
    }

    /// Adds `force` (on the region's geom, world) to the region's taxels, and, for a
    /// hand–object contact (`with_object`), to the sensed or the unsensed total.
    fn spread(
        &mut self,
        sim: &Sim,
        region: usize,
        contact: usize,
        at: &ContactOnSkin,
        force: Vector3<f64>,
        with_object: bool,
    ) {
        let r = &self.layout.regions[region];
        if self.world_taxels[region].is_empty() {
            let g = r.geom.index();
            let (pg, rg) = geom_pose(sim.data().geom_xpos()[g], &sim.data().geom_xmat()[g]);
            self.world_taxels[region] = self.layout.taxels[r.taxels.clone()]
                .iter()
                .map(|t| WorldTaxel {
                    pos: pg + rg * Vector3::from(t.pos),
                    normal: rg * Vector3::from(t.normal),
                    cover_radius_m: t.cover_radius_m,
                })
                .collect();
        }
        let key = (region, at.other);
        let pair = match self.gap_pairs.iter().position(|(k, _)| *k == key) {
            Some(p) => p,
            None => {
                self.gap_pairs.push((key, vec![f64::NAN; r.taxels.len()]));
                self.gap_pairs.len() - 1
            }
        };
        let outcome = spread::weights(
            sim,
            &self.world_taxels[region],
            at,
            self.config.skin_m,
            &mut self.gap_pairs[pair].1,
            &mut self.weights,
        );
        let sensed = outcome != Spread::Unsensed;
        self.readings.push(ContactReading {
            contact,
            region,
            force_world_n: force.into(),
            sensed,
        });
        let d = &mut self.diagnostics;
        if !sensed {
            if with_object {
                d.unsensed_force_n += force.norm();
            }
            d.unsensed_contacts += 1;
            return;
        }
        if with_object {
            d.sensed_force_n += force.norm();
        }
        d.sensed_contacts += 1;
        if outcome == Spread::SensedWithoutGeometry {
            d.unmodelled_contacts += 1;
        }
        for (k, w) in self.weights.iter().enumerate() {
            if *w > 0.0 {
                self.world[r.taxels.start + k] += force * *w;
            }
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
