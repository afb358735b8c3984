//! The residual parameterisation of the contact-consistency mapping M_φ (the paper's
//! "Residual Mapping", Sec. III.C): the mapping predicts an offset Δ from the actual state
//! x = [p, q (wxyz), θ] to the target a = [p*, rot6D(R*), θ*], not a* itself.
//!
//! **Definition.** Δ = [Δp, ω, Δθ] ∈ R^(3 + 3 + n_h):
//! - position: Δp = p* − p (world frame, m);
//! - rotation: ω = Log(R(q)ᵀ R*), the rotation vector (axis · angle, rad) of the target
//!   relative to the actual end-effector, **in the end-effector's own frame**, so
//!   R* = R(q) · Exp(ω). It is zero when target and actual agree, continuous for the
//!   small offsets the compliance controller produces (|ω| < π), and unlike a difference
//!   of rot6D vectors it cannot leave the rotation manifold: any ω decodes to a valid R*;
//! - hand joints: Δθ = θ* − θ (rad).
//!
//! [`absolute`] is the ablation without the residual: the mapping predicts a* directly.
//! Conversions run on the host in f64 (they are a few hundred flops per step).

use cgp_env::rotation::{quat_from_wxyz, rot6d_from_rotation, rotation_from_rot6d};
use nalgebra::{Rotation3, Vector3};

/// A state or target of the wrong length, or a degenerate rot6D.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResidualError {
    /// Wrong vector length.
    #[error("{what} has {got} values, expected {expected} (for {n_hand} hand joints)")]
    Length {
        /// Which vector.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The expected length.
        expected: usize,
        /// Hand joints.
        n_hand: usize,
    },
    /// The target's rot6D cannot be decoded.
    #[error("target rot6D")]
    Rot6d(#[from] cgp_env::rotation::Rot6dError),
}

/// Width of Δ for `n_hand` hand joints.
pub fn residual_dim(n_hand: usize) -> usize {
    6 + n_hand
}

fn check(
    what: &'static str,
    v: &[f32],
    expected: usize,
    n_hand: usize,
) -> Result<(), ResidualError> {
    if v.len() == expected {
        Ok(())
    } else {
        Err(ResidualError::Length {
            what,
            got: v.len(),
            expected,
            n_hand,
        })
    }
}

fn rotation_of_state(state: &[f32]) -> Rotation3<f64> {
    let wxyz = [state[3], state[4], state[5], state[6]].map(f64::from);
    quat_from_wxyz(&wxyz).to_rotation_matrix()
}

/// Δ from an actual state x and a target a (the training label of the mapping).
///
/// # Errors
/// [`ResidualError`] for wrong lengths or a degenerate rot6D.
pub fn residual_from(
    state: &[f32],
    target: &[f32],
    n_hand: usize,
) -> Result<Vec<f32>, ResidualError> {
    check("state", state, 7 + n_hand, n_hand)?;
    check("target", target, 9 + n_hand, n_hand)?;
    let r6: [f64; 6] = std::array::from_fn(|i| f64::from(target[3 + i]));
    let r_target = rotation_from_rot6d(&r6)?;
    let omega = (rotation_of_state(state).inverse() * r_target).scaled_axis();
    let mut out = Vec::with_capacity(residual_dim(n_hand));
    out.extend((0..3).map(|i| target[i] - state[i]));
    out.extend(omega.iter().map(|&w| w as f32));
    out.extend((0..n_hand).map(|j| target[9 + j] - state[7 + j]));
    Ok(out)
}

/// The target a = x ⊕ Δ.
///
/// # Errors
/// [`ResidualError::Length`] for wrong lengths.
pub fn target_from(
    state: &[f32],
    residual: &[f32],
    n_hand: usize,
) -> Result<Vec<f32>, ResidualError> {
    check("state", state, 7 + n_hand, n_hand)?;
    check("residual", residual, residual_dim(n_hand), n_hand)?;
    let omega = Vector3::new(residual[3], residual[4], residual[5]).map(f64::from);
    let r_target = rotation_of_state(state) * Rotation3::from_scaled_axis(omega);
    let mut out = Vec::with_capacity(9 + n_hand);
    out.extend((0..3).map(|i| state[i] + residual[i]));
    out.extend(rot6d_from_rotation(&r_target).iter().map(|&v| v as f32));
    out.extend((0..n_hand).map(|j| state[7 + j] + residual[6 + j]));
    Ok(out)
}

/// The absolute (no-residual) ablation: the mapping's output is the target itself.
pub mod absolute {
    /// Width of the output for `n_hand` hand joints (the action dimension).
    pub fn output_dim(n_hand: usize) -> usize {
        9 + n_hand
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cgp_env::rotation::canonical_wxyz;
    use nalgebra::UnitQuaternion;

    fn state(q: &UnitQuaternion<f64>, n_hand: usize) -> Vec<f32> {
        let mut s = vec![0.4, -0.1, 1.0];
        s.extend(canonical_wxyz(q).iter().map(|&v| v as f32));
        s.extend((0..n_hand).map(|j| 0.1 * j as f32));
        s
    }

    #[test]
    fn residual_round_trips_and_is_zero_for_a_matching_target() {
        let n = 4;
        let q = UnitQuaternion::from_euler_angles(0.3, -1.2, 2.0);
        let x = state(&q, n);
        let r_t = q * UnitQuaternion::from_euler_angles(0.05, -0.02, 0.1);
        let mut a = vec![0.42, -0.08, 0.97];
        a.extend(
            rot6d_from_rotation(&r_t.to_rotation_matrix())
                .iter()
                .map(|&v| v as f32),
        );
        a.extend((0..n).map(|j| 0.1 * j as f32 + 0.2));
        let d = residual_from(&x, &a, n).expect("valid");
        assert_eq!(d.len(), residual_dim(n));
        let back = target_from(&x, &d, n).expect("valid");
        for (u, v) in a.iter().zip(&back) {
            assert!((u - v).abs() < 1e-5, "{a:?} vs {back:?}");
        }
        let same = target_from(&x, &vec![0.0; residual_dim(n)], n).expect("valid");
        let d0 = residual_from(&x, &same, n).expect("valid");
        assert!(d0.iter().all(|v| v.abs() < 1e-5), "{d0:?}");
    }

    #[test]
    fn the_rotation_residual_is_in_the_end_effector_frame() {
        let q = UnitQuaternion::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0);
        let x = state(&q, 0);
        // A 0.1 rad turn about the end-effector's own z axis.
        let r_t = q * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.1);
        let mut a = vec![0.4, -0.1, 1.0];
        a.extend(
            rot6d_from_rotation(&r_t.to_rotation_matrix())
                .iter()
                .map(|&v| v as f32),
        );
        let d = residual_from(&x, &a, 0).expect("valid");
        assert!(
            (d[3]).abs() < 1e-6 && (d[4]).abs() < 1e-6 && (d[5] - 0.1).abs() < 1e-6,
            "{d:?}"
        );
    }

    #[test]
    fn wrong_lengths_are_named() {
        let err = residual_from(&[0.0; 5], &[0.0; 29], 20).expect_err("short state");
        assert!(
            err.to_string().contains("state has 5 values, expected 27"),
            "{err}"
        );
    }
}
