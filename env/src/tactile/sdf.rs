//! Signed distance (m, negative inside) from a world point to a MuJoCo geom's surface,
//! analytic for the primitives. Used to weigh how deeply each taxel is pressed by the
//! shape it touches.

use mujoco_rs::prelude::MjtGeomBase as G;
use nalgebra::{Vector2, Vector3};

/// A geom's shape in its own frame (MuJoCo sizes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Shape {
    /// `geom_size[0]` = radius.
    Sphere(f64),
    /// radius, half-length along z.
    Capsule(f64, f64),
    /// half-sizes.
    Box([f64; 3]),
    /// radius, half-height along z.
    Cylinder(f64, f64),
    /// semi-axes.
    Ellipsoid([f64; 3]),
    /// The z = 0 plane, solid below.
    Plane,
}

impl Shape {
    /// The shape of a geom type with its `geom_size`, or `None` for types without an
    /// analytic distance (mesh, height field, SDF).
    pub(crate) fn of(gtype: G, size: [f64; 3]) -> Option<Self> {
        Some(match gtype {
            G::mjGEOM_SPHERE => Self::Sphere(size[0]),
            G::mjGEOM_CAPSULE => Self::Capsule(size[0], size[1]),
            G::mjGEOM_BOX => Self::Box(size),
            G::mjGEOM_CYLINDER => Self::Cylinder(size[0], size[1]),
            G::mjGEOM_ELLIPSOID => Self::Ellipsoid(size),
            G::mjGEOM_PLANE => Self::Plane,
            _ => return None,
        })
    }

    /// Points on the surface with their outward normals (shape frame), one per side: the
    /// six face centres of a box, four around the middle and the two ends of a capsule or
    /// cylinder, the six axis points of a sphere or ellipsoid; none for a plane.
    pub(crate) fn probe_points(&self) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        let axes = [
            Vector3::x(),
            -Vector3::x(),
            Vector3::y(),
            -Vector3::y(),
            Vector3::z(),
            -Vector3::z(),
        ];
        let at = |extent: [f64; 3]| {
            axes.iter()
                .map(|a| (a.component_mul(&Vector3::from(extent)), *a))
                .collect()
        };
        match *self {
            Self::Sphere(r) => at([r; 3]),
            Self::Capsule(r, h) => at([r, r, h + r]),
            Self::Cylinder(r, h) => at([r, r, h]),
            Self::Box(half) => at(half),
            Self::Ellipsoid(s) => at(s),
            Self::Plane => Vec::new(),
        }
    }

    /// Signed distance from `p` (in the shape's frame) to the surface.
    pub(crate) fn distance(&self, p: &Vector3<f64>) -> f64 {
        match *self {
            Self::Sphere(r) => p.norm() - r,
            Self::Capsule(r, h) => Vector3::new(p.x, p.y, p.z - p.z.clamp(-h, h)).norm() - r,
            Self::Box(half) => {
                let q = p.abs() - Vector3::from(half);
                q.map(|v| v.max(0.0)).norm() + q.max().min(0.0)
            }
            Self::Cylinder(r, h) => {
                let d = Vector2::new(Vector2::new(p.x, p.y).norm() - r, p.z.abs() - h);
                d.map(|v| v.max(0.0)).norm() + d.max().min(0.0)
            }
            Self::Ellipsoid(s) => {
                // First-order distance: (|p/s| − 1)·|p/s| / |p/s²|, exact on the surface.
                let s = Vector3::from(s);
                let k0 = p.component_div(&s).norm();
                let k1 = p.component_div(&s.component_mul(&s)).norm();
                if k1 > 0.0 {
                    k0 * (k0 - 1.0) / k1
                } else {
                    -s.min()
                }
            }
            Self::Plane => p.z,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_are_signed_and_exact_on_axes() {
        let p = Vector3::new(0.0, 0.0, 0.3);
        assert!((Shape::Sphere(0.1).distance(&p) - 0.2).abs() < 1e-12);
        assert!((Shape::Capsule(0.1, 0.15).distance(&p) - 0.05).abs() < 1e-12);
        assert!((Shape::Box([0.1, 0.1, 0.2]).distance(&p) - 0.1).abs() < 1e-12);
        assert!((Shape::Box([0.1, 0.1, 0.2]).distance(&Vector3::zeros()) + 0.1).abs() < 1e-12);
        assert!(
            (Shape::Cylinder(0.1, 0.2).distance(&Vector3::new(0.15, 0.0, 0.0)) - 0.05).abs()
                < 1e-12
        );
        assert!(
            (Shape::Ellipsoid([0.1, 0.2, 0.3]).distance(&Vector3::new(0.0, 0.0, 0.3))).abs()
                < 1e-12
        );
        assert!(Shape::Ellipsoid([0.1, 0.2, 0.3]).distance(&Vector3::new(0.0, 0.1, 0.0)) < 0.0);
        assert_eq!(Shape::Plane.distance(&Vector3::new(1.0, 2.0, -0.01)), -0.01);
    }
}
