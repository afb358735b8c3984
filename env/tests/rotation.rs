//! rot6D ↔ rotation round trips on random rotations, and Gram–Schmidt decoding of
//! perturbed (non-orthonormal) 6D vectors.

use cgp_env::rotation::{canonical_wxyz, quat_from_wxyz, rot6d_from_rotation, rotation_from_rot6d};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_rotation(rng: &mut ChaCha8Rng) -> Rotation3<f64> {
    // Uniform on SO(3): a normalised 4D Gaussian-ish sample (Box–Muller-free: rejection in the ball).
    loop {
        let v: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n2: f64 = v.iter().map(|x| x * x).sum();
        if n2 > 1e-6 && n2 <= 1.0 {
            return quat_from_wxyz(&v).to_rotation_matrix();
        }
    }
}

#[test]
fn rot6d_round_trip_within_1e_6_on_random_rotations() {
    let mut rng = ChaCha8Rng::seed_from_u64(2019);
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        let r = random_rotation(&mut rng);
        let back = rotation_from_rot6d(&rot6d_from_rotation(&r)).expect("valid");
        worst = worst.max((back.matrix() - r.matrix()).amax());
    }
    assert!(worst < 1e-6, "worst entry error {worst}");
}

#[test]
fn gram_schmidt_decodes_perturbed_6d_to_the_nearest_frame() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..1000 {
        let r = random_rotation(&mut rng);
        let mut v = rot6d_from_rotation(&r);
        let scale = rng.random_range(0.5..2.0);
        v[..3].iter_mut().for_each(|x| *x *= scale);
        v[3] += 0.01;
        let m = rotation_from_rot6d(&v).expect("valid");
        let mat = m.matrix();
        assert!((mat.transpose() * mat - nalgebra::Matrix3::identity()).amax() < 1e-12);
        assert!((mat.determinant() - 1.0).abs() < 1e-12);
        // The first column is the normalised first 3-vector exactly.
        let c0 = Vector3::new(v[0], v[1], v[2]).normalize();
        assert!((mat.column(0) - c0).amax() < 1e-12);
        assert!(m.angle_to(&r) < 0.02);
    }
}

#[test]
fn canonical_quaternions_are_continuous_and_unique() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..1000 {
        let q = UnitQuaternion::from_rotation_matrix(&random_rotation(&mut rng));
        let a = canonical_wxyz(&q);
        let b = canonical_wxyz(&UnitQuaternion::new_unchecked(-q.into_inner()));
        assert_eq!(a, b);
        assert!(a[0] >= 0.0);
    }
}
