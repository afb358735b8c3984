//! Simulated Digit360 fingertip images: an RGB image per sensor of the hemispherical
//! elastomer, seen from the sensor's internal fisheye camera.
//!
//! For each pixel, an equidistant fisheye model (`θ = r · θ_max`, centred, `fov_deg`
//! across the image circle) gives a ray from the lens site (`digit360_<f>_lens`, +z along
//! the finger). The ray leaves the undeformed gel (the `digit360_<f>_gel` capsule: a
//! 12 mm hemisphere on a short cylinder, digit360.md §4) at distance `t_gel`, found once
//! at construction. Each frame, the same ray is sphere-traced against the analytic shape
//! of every geom touching the gel; where that shape's surface lies inside the gel along
//! the ray, the indentation is `t_gel − t_object`. The depth map is smoothed by a Gaussian
//! (the elastomer spreads a load), turned into surface normals, and shaded under the
//! sensor's eight RGB LEDs (channel k is R, G, B for k mod 3, as Meta's driver sets them)
//! on top of the no-contact background frame. No contact reproduces the background
//! exactly; the output is deterministic.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::ids::{GeomId, SiteId};
use crate::rotation::rotation_from_xmat;
use crate::sim::Sim;

use super::layout::geom_pose;
use super::sdf::Shape;

/// Image and optics settings of the simulated Digit360.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Digit360Config {
    /// Image width, px.
    pub width: usize,
    /// Image height, px.
    pub height: usize,
    /// Fisheye field of view across the image circle, degrees (the dome needs > 180).
    pub fov_deg: f64,
    /// Elastomer smoothing: Gaussian σ in pixels.
    pub blur_sigma_px: f64,
    /// Indentation that saturates the shading, m.
    pub depth_scale_m: f64,
}

impl Default for Digit360Config {
    fn default() -> Self {
        Self {
            width: 72,
            height: 72,
            fov_deg: 200.0,
            blur_sigma_px: 1.2,
            depth_scale_m: 0.0015,
        }
    }
}

/// A bad Digit360 setting, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Digit360Error {
    /// A sensor's geom or site is missing.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// An out-of-range setting.
    #[error("digit360 config: {field} = {value} is invalid: {rule}")]
    BadConfig {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The rule.
        rule: &'static str,
    },
    /// The gel geom is not a capsule.
    #[error("digit360 sensor {sensor}: gel geom must be a capsule")]
    GelNotCapsule {
        /// The sensor.
        sensor: String,
    },
}

/// Sensor names on the Allegro, in the order of the tactile observation.
pub const DIGIT360_FINGERS: [&str; 4] = ["index", "middle", "ring", "thumb"];

/// LED count of the sensor.
const LEDS: usize = 8;
/// LED elevation above the image plane, radians.
const LED_ELEVATION: f64 = 0.5;
/// Sphere-tracing iteration cap and hit tolerance.
const TRACE_ITERS: usize = 48;
const TRACE_EPS_M: f64 = 1e-5;

#[derive(Debug, Clone)]
struct Sensor {
    gel: GeomId,
    lens: SiteId,
}

/// The four simulated Digit360 sensors of a hand.
#[derive(Debug, Clone)]
pub struct Digit360Array {
    config: Digit360Config,
    sensors: Vec<Sensor>,
    /// Ray direction (lens frame) per pixel; `None` outside the image circle.
    rays: Vec<Option<Vector3<f64>>>,
    /// Distance from the lens to the undeformed gel surface along each ray, m.
    t_gel: Vec<f64>,
    background: Vec<u8>,
    image: Vec<u8>,
    depth: Vec<f64>,
    scratch: Vec<f64>,
}

impl Digit360Array {
    /// The Allegro's four sensors (`digit360_<finger>_gel` / `_lens`).
    ///
    /// # Errors
    /// [`Digit360Error`] naming a missing element or a bad setting.
    pub fn allegro(sim: &Sim, config: Digit360Config) -> Result<Self, Digit360Error> {
        validate(&config)?;
        let mut sensors = Vec::new();
        let mut gel_shape = None;
        for finger in DIGIT360_FINGERS {
            let gel = sim.geom_id(&format!("digit360_{finger}_gel"))?;
            let lens = sim.site_id(&format!("digit360_{finger}_lens"))?;
            let g = gel.index();
            let Some(Shape::Capsule(radius, half)) =
                Shape::of(sim.model().geom_type()[g], sim.model().geom_size()[g])
            else {
                return Err(Digit360Error::GelNotCapsule {
                    sensor: finger.to_owned(),
                });
            };
            gel_shape.get_or_insert((radius, half, lens_offset(sim, gel, lens)));
            sensors.push(Sensor { gel, lens });
        }
        let (radius, half, lens_z) = gel_shape.unwrap_or((0.012, 0.0062, -0.0062));
        let rays = fisheye_rays(&config);
        let t_gel = rays
            .iter()
            .map(|ray| ray.map_or(0.0, |d| exit_distance(radius, half, lens_z, &d)))
            .collect();
        let n = config.width * config.height;
        let mut array = Self {
            sensors,
            rays,
            t_gel,
            background: Vec::new(),
            image: vec![0; DIGIT360_FINGERS.len() * n * 3],
            depth: vec![0.0; n],
            scratch: vec![0.0; n],
            config,
        };
        array.background = array.shade_current();
        Ok(array)
    }

    /// The configuration.
    pub fn config(&self) -> &Digit360Config {
        &self.config
    }

    /// The no-contact frame of one sensor, `height × width × 3`.
    pub fn background(&self) -> &[u8] {
        &self.background
    }

    /// Renders all sensors: `4 × height × width × 3` RGB bytes, sensors in
    /// [`DIGIT360_FINGERS`] order, rows top first.
    pub fn render(&mut self, sim: &Sim) -> &[u8] {
        let frame = self.config.width * self.config.height * 3;
        for s in 0..self.sensors.len() {
            self.indentation(sim, s);
            let shaded = self.shade_current();
            self.image[s * frame..(s + 1) * frame].copy_from_slice(&shaded);
        }
        &self.image
    }

    /// The last smoothed indentation map of the sensor rendered last, m.
    pub fn depth(&self) -> &[f64] {
        &self.depth
    }

    /// Where a world point projects in sensor `s`'s image, in pixels (x right, y down).
    /// `None` when the point is outside the field of view or `s` is not a sensor index.
    pub fn project(&self, sim: &Sim, s: usize, point_world: &Vector3<f64>) -> Option<(f64, f64)> {
        let (origin, rotation) = site_pose(sim, self.sensors.get(s)?.lens);
        let d = (rotation.inverse() * (point_world - origin)).try_normalize(1e-12)?;
        let theta = d.z.clamp(-1.0, 1.0).acos();
        let theta_max = self.config.fov_deg.to_radians() / 2.0;
        if theta > theta_max {
            return None;
        }
        let r = theta / theta_max * image_radius_px(&self.config);
        let phi = d.y.atan2(d.x);
        let (cx, cy) = image_centre(&self.config);
        Some((cx + r * phi.cos(), cy - r * phi.sin()))
    }

    /// Computes and smooths the indentation map of sensor `s`.
    fn indentation(&mut self, sim: &Sim, s: usize) {
        self.depth.iter_mut().for_each(|d| *d = 0.0);
        let data = sim.data();
        let model = sim.model();
        let gel = self.sensors[s].gel.index() as i32;
        let mut touching: Vec<(Shape, Vector3<f64>, UnitQuaternion<f64>)> = Vec::new();
        for c in data.contact() {
            let other = if c.geom1 == gel {
                c.geom2
            } else if c.geom2 == gel {
                c.geom1
            } else {
                continue;
            };
            let Ok(o) = usize::try_from(other) else {
                continue;
            };
            if let Some(shape) = Shape::of(model.geom_type()[o], model.geom_size()[o]) {
                let (p, r) = geom_pose(data.geom_xpos()[o], &data.geom_xmat()[o]);
                if !touching.iter().any(|(sh, pp, _)| *sh == shape && *pp == p) {
                    touching.push((shape, p, r));
                }
            }
        }
        if touching.is_empty() {
            return;
        }
        let (origin, rotation) = site_pose(sim, self.sensors[s].lens);
        for (k, ray) in self.rays.iter().enumerate() {
            let Some(d_local) = ray else { continue };
            let d = rotation * d_local;
            let t_gel = self.t_gel[k];
            let hit = touching
                .iter()
                .filter_map(|(shape, p, r)| trace(shape, p, r, &origin, &d, t_gel))
                .fold(f64::INFINITY, f64::min);
            if hit < t_gel {
                self.depth[k] = t_gel - hit;
            }
        }
        gaussian_blur(
            &mut self.depth,
            &mut self.scratch,
            self.config.width,
            self.config.height,
            self.config.blur_sigma_px,
        );
    }

    /// Shades the current depth map (zero depth gives the background).
    fn shade_current(&self) -> Vec<u8> {
        let (w, h) = (self.config.width, self.config.height);
        let (cx, cy) = image_centre(&self.config);
        let radius = image_radius_px(&self.config);
        let scale = self.config.depth_scale_m;
        let leds: Vec<(Vector3<f64>, usize)> = (0..LEDS)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / LEDS as f64;
                (
                    Vector3::new(
                        a.cos() * LED_ELEVATION.cos(),
                        a.sin() * LED_ELEVATION.cos(),
                        LED_ELEVATION.sin(),
                    ),
                    k % 3,
                )
            })
            .collect();
        let flat = Vector3::z();
        let mut out = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let k = y * w + x;
                let r =
                    ((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)).sqrt() / radius;
                if self.rays[k].is_none() {
                    continue; // outside the image circle: black
                }
                let at =
                    |xx: usize, yy: usize| self.depth[yy.min(h - 1) * w + xx.min(w - 1)] / scale;
                let gx = at(x + 1, y) - at(x.saturating_sub(1), y);
                let gy = at(x, y + 1) - at(x, y.saturating_sub(1));
                let n = Vector3::new(-gx, gy, 1.0).normalize();
                let vignette = 0.55 + 0.35 * (1.0 - r * r).max(0.0);
                let mut rgb = [0.18 * vignette, 0.2 * vignette, 0.22 * vignette];
                for (l, channel) in &leds {
                    rgb[*channel] +=
                        0.32 * (n.dot(l).max(0.0) - 0.5 * flat.dot(l).max(0.0)) + 0.16 * vignette;
                }
                let dim = 1.0 - 0.25 * (self.depth[k] / scale).min(1.0);
                for (c, v) in rgb.iter().enumerate() {
                    out[k * 3 + c] = (v * dim * 255.0).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        out
    }
}

fn validate(config: &Digit360Config) -> Result<(), Digit360Error> {
    let bad = |field, value: f64, rule| Err(Digit360Error::BadConfig { field, value, rule });
    if config.width == 0 || config.width > 4096 {
        return bad("width", config.width as f64, "must be 1..=4096 px");
    }
    if config.height == 0 || config.height > 4096 {
        return bad("height", config.height as f64, "must be 1..=4096 px");
    }
    if !(config.fov_deg > 0.0 && config.fov_deg < 360.0) {
        return bad("fov_deg", config.fov_deg, "must be in (0, 360)");
    }
    if !(config.blur_sigma_px.is_finite() && config.blur_sigma_px >= 0.0) {
        return bad(
            "blur_sigma_px",
            config.blur_sigma_px,
            "must be a finite number >= 0",
        );
    }
    if !(config.depth_scale_m.is_finite() && config.depth_scale_m > 0.0) {
        return bad("depth_scale_m", config.depth_scale_m, "must be positive");
    }
    Ok(())
}

fn image_centre(config: &Digit360Config) -> (f64, f64) {
    (config.width as f64 / 2.0, config.height as f64 / 2.0)
}

fn image_radius_px(config: &Digit360Config) -> f64 {
    config.width.min(config.height) as f64 / 2.0
}

/// Lens-frame ray per pixel (x right, y up in the image; +z the optical axis).
fn fisheye_rays(config: &Digit360Config) -> Vec<Option<Vector3<f64>>> {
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

/// The lens's z in the gel capsule's frame (the capsule axis is the sensor's z).
fn lens_offset(sim: &Sim, gel: GeomId, lens: SiteId) -> f64 {
    let (pg, rg) = geom_pose(
        sim.data().geom_xpos()[gel.index()],
        &sim.data().geom_xmat()[gel.index()],
    );
    let (pl, _) = site_pose(sim, lens);
    (rg.inverse() * (pl - pg)).z
}

/// Distance from the lens (on the capsule axis at `lens_z`) to the capsule surface along `d`.
fn exit_distance(radius: f64, half: f64, lens_z: f64, d: &Vector3<f64>) -> f64 {
    let shape = Shape::Capsule(radius, half);
    let origin = Vector3::new(0.0, 0.0, lens_z);
    let (mut lo, mut hi) = (0.0, 4.0 * (radius + half));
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

/// Sphere-traces the ray `origin + t·d` against a posed shape up to `t_max`.
fn trace(
    shape: &Shape,
    pos: &Vector3<f64>,
    rotation: &UnitQuaternion<f64>,
    origin: &Vector3<f64>,
    d: &Vector3<f64>,
    t_max: f64,
) -> Option<f64> {
    let inv = rotation.inverse();
    let (o, dl) = (inv * (origin - pos), inv * d);
    let mut t = 0.0;
    for _ in 0..TRACE_ITERS {
        let dist = shape.distance(&(o + dl * t));
        if dist < TRACE_EPS_M {
            return Some(t);
        }
        t += dist;
        if t > t_max {
            return None;
        }
    }
    None
}

fn site_pose(sim: &Sim, site: SiteId) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let data = sim.data();
    let rotation = rotation_from_xmat(&data.site_xmat()[site.index()]);
    (
        Vector3::from(data.site_xpos()[site.index()]),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

/// Separable Gaussian blur in place (`scratch` has the same size).
fn gaussian_blur(img: &mut [f64], scratch: &mut [f64], w: usize, h: usize, sigma: f64) {
    if sigma <= 0.0 {
        return;
    }
    let radius = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let norm: f64 = kernel.iter().sum();
    let pass = |src: &[f64], dst: &mut [f64], horizontal: bool| {
        for y in 0..h as isize {
            for x in 0..w as isize {
                let mut acc = 0.0;
                for (k, weight) in kernel.iter().enumerate() {
                    let o = k as isize - radius;
                    let (xx, yy) = if horizontal {
                        ((x + o).clamp(0, w as isize - 1), y)
                    } else {
                        (x, (y + o).clamp(0, h as isize - 1))
                    };
                    acc += weight * src[(yy as usize) * w + xx as usize];
                }
                dst[(y as usize) * w + x as usize] = acc / norm;
            }
        }
    };
    pass(img, scratch, true);
    pass(scratch, img, false);
}
