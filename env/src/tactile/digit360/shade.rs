//! Turning the gel's state into an RGB frame: the smoothed indentation gives surface
//! normals, shaded under the sensor's eight RGB LEDs (channel k is R, G, B for k mod 3,
//! as Meta's driver sets them) on a vignetted background; a printed dot field on the gel
//! follows the gel's shear, so a sheared or sliding contact moves the dots under it.

use nalgebra::Vector3;

use super::Digit360Config;
use super::optics::{image_centre, image_radius_px};

/// LED count of the sensor.
const LEDS: usize = 8;
/// LED elevation above the image plane, radians.
const LED_ELEVATION: f64 = 0.5;
/// Dot radius (Gaussian σ), px, and how much a dot darkens the gel.
const DOT_SIGMA_PX: f64 = 0.8;
const DOT_DARKEN: f64 = 0.35;

/// The gel state of one frame, per pixel.
pub(super) struct GelState<'a> {
    /// Indentation, m.
    pub depth: &'a [f64],
    /// Image-space shift of the gel surface, px (x right, y down).
    pub shift_x: &'a [f64],
    pub shift_y: &'a [f64],
    /// Whether the pixel is inside the image circle.
    pub inside: &'a [bool],
}

/// Shades one frame into `out` (`height × width × 3`). Zero depth and zero shift give
/// the background exactly.
pub(super) fn shade(config: &Digit360Config, state: &GelState<'_>, out: &mut [u8]) {
    let (w, h) = (config.width, config.height);
    let (cx, cy) = image_centre(config);
    let radius = image_radius_px(config);
    let scale = config.depth_scale_m;
    let leds: [(Vector3<f64>, usize); LEDS] = std::array::from_fn(|k| {
        let a = std::f64::consts::TAU * k as f64 / LEDS as f64;
        (
            Vector3::new(
                a.cos() * LED_ELEVATION.cos(),
                a.sin() * LED_ELEVATION.cos(),
                LED_ELEVATION.sin(),
            ),
            k % 3,
        )
    });
    let flat = Vector3::z();
    out.fill(0);
    for y in 0..h {
        for x in 0..w {
            let k = y * w + x;
            if !state.inside[k] {
                continue; // outside the image circle: black
            }
            let r = ((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)).sqrt() / radius;
            let at = |xx: usize, yy: usize| state.depth[yy.min(h - 1) * w + xx.min(w - 1)] / scale;
            let gx = at(x + 1, y) - at(x.saturating_sub(1), y);
            let gy = at(x, y + 1) - at(x, y.saturating_sub(1));
            let n = Vector3::new(-gx, gy, 1.0).normalize();
            let vignette = 0.55 + 0.35 * (1.0 - r * r).max(0.0);
            let mut rgb = [0.18 * vignette, 0.2 * vignette, 0.22 * vignette];
            for (l, channel) in &leds {
                rgb[*channel] +=
                    0.32 * (n.dot(l).max(0.0) - 0.5 * flat.dot(l).max(0.0)) + 0.16 * vignette;
            }
            let dim = 1.0 - 0.25 * (state.depth[k] / scale).min(1.0);
            let dots = 1.0
                - DOT_DARKEN
                    * dot_field(
                        config.marker_spacing_px,
                        x as f64 + 0.5 - state.shift_x[k],
                        y as f64 + 0.5 - state.shift_y[k],
                    );
            for (c, v) in rgb.iter().enumerate() {
                out[k * 3 + c] = (v * dim * dots * 255.0).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// The printed dots at image point (u, v): 1 at a dot's centre, falling off as a
/// Gaussian; 0 with `spacing_px` = 0 (no dots).
fn dot_field(spacing_px: f64, u: f64, v: f64) -> f64 {
    if spacing_px <= 0.0 {
        return 0.0;
    }
    let du = u - (u / spacing_px).round() * spacing_px;
    let dv = v - (v / spacing_px).round() * spacing_px;
    (-(du * du + dv * dv) / (2.0 * DOT_SIGMA_PX * DOT_SIGMA_PX)).exp()
}

/// Separable Gaussian blur in place (`scratch` has the same size).
pub(super) fn gaussian_blur(img: &mut [f64], scratch: &mut [f64], w: usize, h: usize, sigma: f64) {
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
