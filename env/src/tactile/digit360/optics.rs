//! The Digit360's optics and undeformed gel, in the lens frame (+z the optical axis,
//! along the finger): an equidistant fisheye (`θ = r · θ_max`) over the image circle, and
//! for every pixel the point where its ray leaves the gel, the gel's outward normal there
//! and the patch of gel surface the pixel sees. Computed once per array.

use nalgebra::Vector3;

use super::Digit360Config;
use crate::tactile::sdf::Shape;

/// One pixel's view of the undeformed gel.
#[derive(Debug, Clone, Copy)]
pub(super) struct GelPixel {
    /// Gel surface point, m, lens frame.
    pub point: Vector3<f64>,
    /// Outward gel normal there, lens frame.
    pub normal: Vector3<f64>,
    /// Gel surface area seen by the pixel, m².
    pub area_m2: f64,
}

/// The image circle's centre, px.
pub(super) fn image_centre(config: &Digit360Config) -> (f64, f64) {
    (config.width as f64 / 2.0, config.height as f64 / 2.0)
}

/// The image circle's radius, px.
pub(super) fn image_radius_px(config: &Digit360Config) -> f64 {
    config.width.min(config.height) as f64 / 2.0
}

/// Lens-frame ray per pixel (x right, y up in the image; +z the optical axis); `None`
/// outside the image circle.
pub(super) fn fisheye_rays(config: &Digit360Config) -> Vec<Option<Vector3<f64>>> {
    let (cx, cy) = image_centre(config);
    let radius = image_radius_px(config);
    let theta_max = config.fov_deg.to_radians() / 2.0;
    (0..config.height)
        .flat_map(|y| (0..config.width).map(move |x| (x, y)))
        .map(|(x, y)| {
            let (u, v) = (x as f64 + 0.5 - cx, cy - (y as f64 + 0.5));
            let r = (u * u + v * v).sqrt() / radius;
            (r <= 1.0).then(|| {
                let (theta, phi) = (r * theta_max, v.atan2(u));
                Vector3::new(
                    theta.sin() * phi.cos(),
                    theta.sin() * phi.sin(),
                    theta.cos(),
                )
            })
        })
        .collect()
}

/// Where a lens-frame direction lands in the image, px (x right, y down), if in view.
pub(super) fn project_dir(config: &Digit360Config, d: &Vector3<f64>) -> Option<(f64, f64)> {
    let d = d.try_normalize(1e-12)?;
    let theta = d.z.clamp(-1.0, 1.0).acos();
    let theta_max = config.fov_deg.to_radians() / 2.0;
    if theta > theta_max {
        return None;
    }
    let r = theta / theta_max * image_radius_px(config);
    let phi = d.y.atan2(d.x);
    let (cx, cy) = image_centre(config);
    Some((cx + r * phi.cos(), cy - r * phi.sin()))
}

/// The gel seen through every pixel: the gel is the capsule `(radius, half)` whose axis
/// is the lens's z, with the lens at `lens_z` in the capsule's frame.
///
/// A pixel of the equidistant fisheye covers the solid angle `sin θ / θ · θ_max² / R²`
/// (`R` the image radius in px), so it sees `dΩ · t² / |d · n|` of gel surface at
/// distance `t` where the surface normal is `n`.
pub(super) fn gel_pixels(
    config: &Digit360Config,
    rays: &[Option<Vector3<f64>>],
    radius: f64,
    half: f64,
    lens_z: f64,
) -> Vec<Option<GelPixel>> {
    let theta_max = config.fov_deg.to_radians() / 2.0;
    let r_px = image_radius_px(config);
    let shape = Shape::Capsule(radius, half);
    rays.iter()
        .map(|ray| {
            let d = (*ray)?;
            let t = exit_distance(&shape, radius + half, lens_z, &d);
            let in_capsule = Vector3::new(0.0, 0.0, lens_z) + d * t;
            let axis_point = Vector3::new(0.0, 0.0, in_capsule.z.clamp(-half, half));
            let normal = (in_capsule - axis_point).try_normalize(1e-12)?;
            let theta = d.z.clamp(-1.0, 1.0).acos();
            let sinc = if theta > 1e-9 {
                theta.sin() / theta
            } else {
                1.0
            };
            let solid_angle = sinc * theta_max * theta_max / (r_px * r_px);
            let cos_incidence = d.dot(&normal).abs().max(0.05);
            Some(GelPixel {
                point: d * t,
                normal,
                area_m2: solid_angle * t * t / cos_incidence,
            })
        })
        .collect()
}

/// Distance from the lens (on the capsule axis at `lens_z`) to the capsule surface along
/// `d`, by bisection on the capsule's signed distance.
fn exit_distance(shape: &Shape, extent: f64, lens_z: f64, d: &Vector3<f64>) -> f64 {
    let origin = Vector3::new(0.0, 0.0, lens_z);
    let (mut lo, mut hi) = (0.0, 4.0 * extent);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if shape.distance(&(origin + d * mid)) < 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    0.5 * (lo + hi)
}
