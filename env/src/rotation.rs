//! Rotation conventions shared by the state and action spaces.
//!
//! - Quaternions are MuJoCo's `(w, x, y, z)`, unit norm. `q` and `-q` are the same
//!   rotation, so a state must pick one sign, continuously along a trajectory (a learned
//!   model that sees both would average them towards zero). The state's quaternion takes
//!   the **hemisphere of a reference**, the robot's end-effector orientation at home
//!   ([`hemisphere_wxyz`]: the sign with `q · q_ref ≥ 0`): continuous for every
//!   orientation within 180° of home. The **sign-canonical** form ([`canonical_wxyz`],
//!   `w ≥ 0`, and when `w == 0` the first non-zero of `(x, y, z)` positive) is not: a hand
//!   turned palm down is itself about 180° from the world frame, so its `w` crosses 0.
//! - rot6D (Zhou et al., CVPR 2019) is the first two **columns** of the rotation matrix
//!   `world_from_ee`, i.e. the end-effector's x and y axes in world coordinates,
//!   `[r00, r10, r20, r01, r11, r21]`. It is decoded by Gram–Schmidt: normalise the first
//!   column, remove its component from the second and normalise it, and complete with
//!   the cross product. (pytorch3d, and so diffusion_policy, store the first two *rows*
//!   instead; the two differ by a transpose.)

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// A rot6D vector that cannot be decoded: a non-finite entry, or a degenerate column
/// pair (zero or parallel columns).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("invalid rot6D {values:?}: {reason}")]
pub struct Rot6dError {
    /// The offending 6 values.
    pub values: [f64; 6],
    /// Why it cannot be decoded.
    pub reason: &'static str,
}

/// Smallest column norm Gram–Schmidt accepts.
const MIN_NORM: f64 = 1e-9;

/// Encodes a rotation as rot6D (the first two columns of its matrix).
pub fn rot6d_from_rotation(rotation: &Rotation3<f64>) -> [f64; 6] {
    let m = rotation.matrix();
    [
        m[(0, 0)],
        m[(1, 0)],
        m[(2, 0)],
        m[(0, 1)],
        m[(1, 1)],
        m[(2, 1)],
    ]
}

/// Decodes rot6D by Gram–Schmidt.
///
/// # Errors
/// [`Rot6dError`] for non-finite values or zero/parallel columns.
pub fn rotation_from_rot6d(values: &[f64; 6]) -> Result<Rotation3<f64>, Rot6dError> {
    if values.iter().any(|v| !v.is_finite()) {
        return Err(Rot6dError {
            values: *values,
            reason: "non-finite entry",
        });
    }
    let a1 = Vector3::new(values[0], values[1], values[2]);
    let a2 = Vector3::new(values[3], values[4], values[5]);
    let n1 = a1.norm();
    if n1 < MIN_NORM {
        return Err(Rot6dError {
            values: *values,
            reason: "first column is zero",
        });
    }
    let b1 = a1 / n1;
    let a2_perp = a2 - b1 * b1.dot(&a2);
    let n2 = a2_perp.norm();
    if n2 < MIN_NORM {
        return Err(Rot6dError {
            values: *values,
            reason: "columns are parallel or the second is zero",
        });
    }
    let b2 = a2_perp / n2;
    let b3 = b1.cross(&b2);
    Ok(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
        b1, b2, b3,
    ])))
}

/// Returns MuJoCo's `(w, x, y, z)` of a unit quaternion, with its sign as stored.
pub fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    let c = q.quaternion().coords; // nalgebra stores (i, j, k, w)
    [c[3], c[0], c[1], c[2]]
}

/// Returns the sign-canonical `(w, x, y, z)` of a unit quaternion.
pub fn canonical_wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    let wxyz = wxyz(q);
    let first_nonzero = wxyz.iter().copied().find(|v| *v != 0.0).unwrap_or(1.0);
    if first_nonzero < 0.0 {
        wxyz.map(|v| -v)
    } else {
        wxyz
    }
}

/// Returns `(w, x, y, z)` of `q` on the hemisphere of `reference`: the sign with
/// `q · reference ≥ 0`, so that a path of orientations within 180° of `reference` has a
/// continuous quaternion. Exactly 180° away (a zero dot product) it is [`canonical_wxyz`].
pub fn hemisphere_wxyz(q: &UnitQuaternion<f64>, reference: &UnitQuaternion<f64>) -> [f64; 4] {
    let dot = q.quaternion().coords.dot(&reference.quaternion().coords);
    let wxyz = wxyz(q);
    if dot > 0.0 {
        wxyz
    } else if dot < 0.0 {
        wxyz.map(|v| -v)
    } else {
        canonical_wxyz(q)
    }
}

/// Builds a unit quaternion from MuJoCo's `(w, x, y, z)` (normalising it).
pub fn quat_from_wxyz(wxyz: &[f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(wxyz[0], wxyz[1], wxyz[2], wxyz[3]))
}

/// Builds a rotation from MuJoCo's row-major 3×3 `xmat` / `site_xmat`.
pub fn rotation_from_xmat(xmat: &[f64; 9]) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::from_row_slice(xmat))
}

/// The rotation vector (axis × angle, radians, world frame) that takes `from` to `to`:
/// `to = exp(e) · from`. Its norm is the angle between them, in `[0, π]`.
pub fn rotation_error(to: &UnitQuaternion<f64>, from: &UnitQuaternion<f64>) -> Vector3<f64> {
    (to * from.inverse()).scaled_axis()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonical_sign_prefers_positive_w_then_first_nonzero() {
        let q = quat_from_wxyz(&[-0.5, 0.5, -0.5, 0.5]);
        assert_eq!(canonical_wxyz(&q), [0.5, -0.5, 0.5, -0.5]);
        let half_turn = quat_from_wxyz(&[0.0, 0.0, -1.0, 0.0]);
        assert_eq!(canonical_wxyz(&half_turn), [0.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn the_hemisphere_follows_the_reference_where_w_would_flip() {
        // a palm-down reference: 180° about x from the world frame (w = 0)
        let reference = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        // turning 30° either way about x from it crosses w = 0 ...
        let turn = |deg: f64| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), deg.to_radians()) * reference
        };
        let (a, b) = (turn(-30.0), turn(30.0));
        let (ca, cb) = (canonical_wxyz(&a), canonical_wxyz(&b));
        let jump = |p: [f64; 4], q: [f64; 4]| {
            p.iter()
                .zip(q)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
        };
        assert!(jump(ca, cb) > 1.0, "the w >= 0 form flips: {ca:?} {cb:?}");
        // ... and the reference's hemisphere does not
        let (ha, hb) = (
            hemisphere_wxyz(&a, &reference),
            hemisphere_wxyz(&b, &reference),
        );
        assert!(jump(ha, hb) < 0.6, "{ha:?} {hb:?}");
        let d = |q: [f64; 4]| {
            let r = reference.quaternion().coords;
            q[0] * r[3] + q[1] * r[0] + q[2] * r[1] + q[3] * r[2]
        };
        assert!(d(ha) > 0.0 && d(hb) > 0.0);
        // the same rotation either way
        assert!(quat_from_wxyz(&ha).angle_to(&a) < 1e-12);
    }

    #[test]
    fn degenerate_rot6d_is_an_error() {
        assert!(rotation_from_rot6d(&[0.0; 6]).is_err());
        assert!(rotation_from_rot6d(&[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]).is_err());
        assert!(rotation_from_rot6d(&[f64::NAN, 0.0, 0.0, 0.0, 1.0, 0.0]).is_err());
    }

    #[test]
    fn rotation_error_is_the_relative_rotation_vector() {
        let from = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
        let e = Vector3::new(0.05, 0.2, -0.1);
        let to = UnitQuaternion::from_scaled_axis(e) * from;
        assert!((rotation_error(&to, &from) - e).norm() < 1e-12);
    }
}
