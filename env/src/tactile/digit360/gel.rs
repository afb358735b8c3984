//! The gel: an elastic layer that turns a contact force into an indentation field.
//!
//! The Digit360's elastomer is a solid silicone body about 7.6 mm thick radially at the
//! dome's base (digit360.md §3). It is modelled as a Winkler layer: each patch of gel
//! surface pushes back with pressure `p = k · u`, where `u` is how far it is pressed in
//! and `k = E / h` (Pa/m) follows from the modulus `E` and the layer thickness `h`.
//!
//! An object touching the gel is the surface MuJoCo collides, found by ray casts along
//! each pixel's gel normal (`gap_i`, m, negative where MuJoCo lets the shapes overlap).
//! Pressing it in by `s` indents pixel `i` by `u_i = max(0, s − gap_i)`; the force the
//! gel returns is `k Σ u_i A_i` over the pixels' gel areas `A_i`. The approach `s` is the
//! one root of
//!
//! ```text
//! k · Σ_i max(0, s − gap_i) · A_i = F_n
//! ```
//!
//! with `F_n` the total normal force MuJoCo's contacts between the gel and that object
//! carry. The left side is piecewise linear and increasing in `s`, so the root is exact
//! after one sort. Shifting the object along the normal shifts every gap and `s` alike,
//! so `u` does not depend on how far MuJoCo's soft contact lets it sink: not on the
//! object's mass, nor on its solref/solimp or priority. It depends only on the force and
//! on the shape of the touching surface.
//!
//! Tangential load shears the layer: a uniform tangential displacement `d = F_t / (k_t A_c)`
//! over the contact area `A_c`, with `k_t = G / h` and `G = E / 3` (incompressible
//! silicone), capped where the contact slides (MuJoCo's friction force is then at its
//! cone, `|F_t| = μ F_n`, so a slip shows the largest shift at that load).

/// Largest shear displacement drawn, m (the layer tears free beyond this).
pub(super) const MAX_SHEAR_M: f64 = 0.002;

/// The approach `s` with `k Σ max(0, s − gap_i) A_i = force_n`, for `(gap_i, A_i)`
/// sorted by gap. `None` without pixels.
pub(super) fn approach(sorted: &[(f64, f64)], force_n: f64, k_pa_per_m: f64) -> Option<f64> {
    let target = force_n / k_pa_per_m; // Σ (s − gap) A, m³
    let (mut sum_a, mut sum_ga) = (0.0, 0.0);
    for (j, &(gap, area)) in sorted.iter().enumerate() {
        sum_a += area;
        sum_ga += gap * area;
        let s = (target + sum_ga) / sum_a;
        let next = sorted.get(j + 1).map_or(f64::INFINITY, |p| p.0);
        if s <= next {
            return Some(s);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_approach_balances_the_force_and_ignores_a_common_shift() {
        let k = 6.6e7;
        let pixels: Vec<(f64, f64)> = (0..50).map(|i| (f64::from(i) * 1e-5, 1e-6)).collect();
        let s = approach(&pixels, 0.5, k).expect("pixels");
        let force: f64 = pixels.iter().map(|(g, a)| k * (s - g).max(0.0) * a).sum();
        assert!((force - 0.5).abs() < 1e-9, "force {force}");
        let shifted: Vec<(f64, f64)> = pixels.iter().map(|&(g, a)| (g - 7e-4, a)).collect();
        let s2 = approach(&shifted, 0.5, k).expect("pixels");
        assert!((s - s2 - 7e-4).abs() < 1e-12);
        assert_eq!(approach(&[], 1.0, k), None);
    }
}
