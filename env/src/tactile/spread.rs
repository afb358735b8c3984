//! How one contact's force reaches the taxels: the skin-coverage rule and the spread.
//!
//! For a contact on a sensorised geom at point `p` with the geom's outward contact
//! normal `n` (towards the other shape), force `f` on the geom and friction coefficient
//! `μ`:
//!
//! ```text
//! facing(k)  ⇔  n_k · n ≥ cos θ_max,     θ_max = atan(1/μ)
//! on skin    ⇔  ∃ k facing with |x_k − p| ≤ ρ_k        (ρ_k: taxel k's cover radius)
//! w_k        = max(0, s − gap_k)   for facing k with |x_k − p| ≤ R       (geometry)
//!            = max(0, 1.5ρ_k − |x_k − p|)   for facing k, if every w_k above is 0
//! f_k       += f · w_k / Σ w
//! ```
//!
//! `gap_k` is the distance along the taxel's normal from the taxel to the other shape's
//! surface (negative where the shapes overlap), from MuJoCo's own ray queries
//! ([`super::query`]) for every geom type and for flex; `s` is the skin thickness and
//! `R` = [`SPREAD_RADIUS_M`] ([`FLEX_SPREAD_RADIUS_M`] against a flex).
//!
//! **Why these rules hold the guarantees.**
//! - *Coverage*: a contact off the skin (the back or the side of a finger, the back of
//!   the palm) finds no facing taxel within its ρ_k; its force goes to
//!   `unsensed_force_n`, never to a taxel.
//! - *Compressive normals*: MuJoCo's contact force lies in its friction cone,
//!   `|f_t| ≤ μ f_n`, so for a taxel at angle θ ≤ θ_max from the contact normal,
//!   `−f · n_k ≥ f_n (cos θ − μ sin θ) ≥ 0`. Every taxel reading is a sum of such terms.
//! - *Conservation*: the weights of each sensed contact sum to one, so a region's taxel
//!   forces sum to exactly the force of its sensed contacts (to rounding).

use nalgebra::Vector3;

use super::query::{Bound, Surface, normal_gap, supported};
use crate::sim::Sim;

/// How far from the contact point its force may spread over pressed taxels, m (a
/// fingertip-sized footprint; MuJoCo reports a flat face as a few corner contacts).
pub const SPREAD_RADIUS_M: f64 = 0.025;
/// The same against a flex, m. MuJoCo reports a flex contact per touching element, so
/// the contacts themselves sample the footprint; half the dish-wipe sponge's 2 cm
/// element spacing covers it (and limits the ray casts against the flex, which cost
/// 2.4 µs each against a primitive's 50 ns).
pub const FLEX_SPREAD_RADIUS_M: f64 = 0.012;
/// How far outside a taxel the gap ray starts, beyond the skin, m.
const RAY_REACH_EXTRA_M: f64 = 0.001;
/// Deepest overlap the gap ray looks for, m.
const RAY_INSIDE_M: f64 = 0.02;

/// A taxel in world coordinates.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WorldTaxel {
    pub pos: Vector3<f64>,
    pub normal: Vector3<f64>,
    /// Its cover radius ρ_k, m.
    pub cover_radius_m: f64,
}

/// One contact as seen from a sensorised geom.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactOnSkin {
    pub pos: Vector3<f64>,
    /// The geom's outward normal at the contact (towards the other side).
    pub normal: Vector3<f64>,
    /// Sliding friction coefficient of the contact.
    pub mu: f64,
    /// The other side.
    pub other: Surface,
}

/// The outcome of spreading one contact over a region.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Spread {
    /// On the skin: the weights are in the buffer and sum to one.
    Sensed,
    /// Off the skin.
    Unsensed,
    /// On the skin, but the other shape has no ray query: spread by distance alone.
    SensedWithoutGeometry,
}

/// Fills `weights` (one per region taxel, summing to one) for a contact, or says it is
/// off the skin. `gaps` caches the gap of each taxel to the contact's other surface
/// (`NaN` = not yet cast) across the contacts of one pair.
pub(crate) fn weights(
    sim: &Sim,
    taxels: &[WorldTaxel],
    contact: &ContactOnSkin,
    skin_m: f64,
    gaps: &mut [f64],
    weights: &mut Vec<f64>,
) -> Spread {
    let cos_max = contact.mu / (1.0 + contact.mu * contact.mu).sqrt();
    let facing = |t: &WorldTaxel| t.normal.dot(&contact.normal) >= cos_max;
    let distance: Vec<f64> = taxels
        .iter()
        .map(|t| (t.pos - contact.pos).norm())
        .collect();
    let on_skin = taxels
        .iter()
        .zip(&distance)
        .any(|(t, &d)| d <= t.cover_radius_m && facing(t));
    weights.clear();
    weights.resize(taxels.len(), 0.0);
    if !on_skin {
        return Spread::Unsensed;
    }
    let outcome = if supported(sim, contact.other) {
        Spread::Sensed
    } else {
        Spread::SensedWithoutGeometry
    };
    let bound = Bound::of(sim, contact.other, skin_m);
    let radius = match contact.other {
        Surface::Geom(_) => SPREAD_RADIUS_M,
        Surface::Flex(_) => FLEX_SPREAD_RADIUS_M,
    };
    for (k, t) in taxels.iter().enumerate() {
        if outcome != Spread::Sensed || distance[k] > radius || !facing(t) {
            continue;
        }
        if gaps[k].is_nan() && !bound.contains(&t.pos) {
            gaps[k] = f64::INFINITY; // farther than the skin from the surface
        }
        if gaps[k].is_nan() {
            gaps[k] = normal_gap(
                sim,
                contact.other,
                &t.pos,
                &t.normal,
                skin_m + RAY_REACH_EXTRA_M,
                RAY_INSIDE_M,
            )
            .ok()
            .flatten()
            .unwrap_or(f64::INFINITY);
        }
        weights[k] = (skin_m - gaps[k]).max(0.0);
    }
    let mut total: f64 = weights.iter().sum();
    if total <= 0.0 {
        for (k, t) in taxels.iter().enumerate() {
            if facing(t) {
                weights[k] = (1.5 * t.cover_radius_m - distance[k]).max(0.0);
            }
        }
        total = weights.iter().sum();
    }
    weights.iter_mut().for_each(|w| *w /= total);
    outcome
}
