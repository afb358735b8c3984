//! Simulated Digit360 fingertip images: an RGB image per sensor of the hemispherical
//! elastomer, seen from the sensor's internal fisheye camera.
//!
//! Each frame, for every sensor:
//! 1. MuJoCo's contacts on the `digit360_<f>_gel` capsule are grouped by the object they
//!    touch (a geom of any type, or a flex), summing each group's normal and tangential
//!    force (`mj_contactForce`).
//! 2. For the pixels whose gel point lies near the contact, the touching surface is found
//!    by MuJoCo's own ray queries along the gel normal ([`crate::tactile::query`]):
//!    primitives, meshes, height fields and flex alike. An object without a ray query is
//!    drawn as a point load at the contact and counted in [`Digit360Reading::unmodelled`].
//! 3. The gel model ([`gel`]) presses that surface in until the elastic layer carries the
//!    group's normal force: the indentation follows the force and the object's shape,
//!    never its mass or MuJoCo's contact softness. The tangential force shears the layer.
//! 4. The indentation is smoothed by a Gaussian (the elastomer spreads a load), turned
//!    into surface normals and shaded under the eight LEDs; a printed dot field on the gel
//!    moves with the shear ([`shade`]).
//!
//! No contact reproduces the background exactly; the output is deterministic.

mod gel;
mod indent;
mod optics;
mod shade;

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::ids::{GeomId, SiteId};
use crate::rotation::rotation_from_xmat;
use crate::sim::Sim;

use super::layout::geom_pose;
use super::sdf::Shape;
use optics::GelPixel;
use shade::GelState;

/// Image, optics and gel settings of the simulated Digit360.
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
    /// Young's modulus of the gel, Pa (soft silicone: 0.1–1 MPa).
    pub gel_modulus_pa: f64,
    /// Elastic layer thickness, m (the Digit360's gel is 7.6 mm thick at the dome's base).
    pub gel_thickness_m: f64,
    /// Spacing of the printed dots that show shear, px (0: no dots).
    pub marker_spacing_px: f64,
}

impl Default for Digit360Config {
    fn default() -> Self {
        Self {
            width: 72,
            height: 72,
            fov_deg: 200.0,
            blur_sigma_px: 1.2,
            depth_scale_m: 0.0015,
            gel_modulus_pa: 0.5e6,
            gel_thickness_m: 0.0076,
            marker_spacing_px: 4.0,
        }
    }
}

impl Digit360Config {
    /// The layer's normal stiffness per area, `E / h`, Pa/m.
    pub fn normal_stiffness_pa_per_m(&self) -> f64 {
        self.gel_modulus_pa / self.gel_thickness_m
    }

    /// The layer's shear stiffness per area, `G / h` with `G = E / 3`, Pa/m.
    pub fn shear_stiffness_pa_per_m(&self) -> f64 {
        self.normal_stiffness_pa_per_m() / 3.0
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

/// What one sensor felt in the last frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Digit360Reading {
    /// Total normal force on the gel, N.
    pub normal_force_n: f64,
    /// Magnitude of the total tangential force on the gel, N.
    pub shear_force_n: f64,
    /// Deepest indentation, m (before smoothing).
    pub max_depth_m: f64,
    /// Gel area in contact, m².
    pub contact_area_m2: f64,
    /// Objects touching the gel.
    pub objects: usize,
    /// Objects without a ray query, drawn as a point load.
    pub unmodelled: usize,
}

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
    /// The undeformed gel seen through each pixel.
    pixels: Vec<Option<GelPixel>>,
    inside: Vec<bool>,
    background: Vec<u8>,
    image: Vec<u8>,
    depth: Vec<f64>,
    shift: [Vec<f64>; 2],
    /// Shear displacement per pixel, lens frame.
    shear: Vec<Vector3<f64>>,
    scratch: Vec<f64>,
    readings: Vec<Digit360Reading>,
    /// Whether each geom belongs to the robot (the kinematic tree that carries the gels).
    robot_geom: Vec<bool>,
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
        let rays = optics::fisheye_rays(&config);
        let pixels = optics::gel_pixels(&config, &rays, radius, half, lens_z);
        let n = config.width * config.height;
        let mut array = Self {
            sensors,
            inside: rays.iter().map(Option::is_some).collect(),
            pixels,
            background: vec![0; n * 3],
            image: vec![0; DIGIT360_FINGERS.len() * n * 3],
            depth: vec![0.0; n],
            shift: [vec![0.0; n], vec![0.0; n]],
            shear: vec![Vector3::zeros(); n],
            scratch: vec![0.0; n],
            readings: vec![Digit360Reading::default(); DIGIT360_FINGERS.len()],
            robot_geom: Vec::new(),
            config,
        };
        let model = sim.model();
        let root_of = |g: usize| model.body_rootid()[model.geom_bodyid()[g] as usize];
        let roots: Vec<i32> = array
            .sensors
            .iter()
            .map(|s| root_of(s.gel.index()))
            .collect();
        array.robot_geom = (0..model.ffi().ngeom as usize)
            .map(|g| model.geom_bodyid()[g] != 0 && roots.contains(&root_of(g)))
            .collect();
        let mut background = vec![0; n * 3];
        array.shade_into(&mut background);
        array.background = background;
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
        let mut image = std::mem::take(&mut self.image);
        for s in 0..self.sensors.len() {
            self.readings[s] = self.gel_state(sim, s);
            self.shade_into(&mut image[s * frame..(s + 1) * frame]);
        }
        self.image = image;
        &self.image
    }

    /// The force of the robot's contacts in the current state, N, by
    /// [`super::account::DIGIT360_ACCOUNT`]: each dome's and the rest of the robot's
    /// against objects, then everything against the static surroundings (each contact's
    /// `|f|` once; contacts between two robot geoms are not counted).
    pub fn account(&self, sim: &Sim) -> [f64; super::account::DIGIT360_ACCOUNT.len()] {
        let mut out = [0.0; super::account::DIGIT360_ACCOUNT.len()];
        for c in self.accounted_contacts(sim) {
            out[c.column] += c.force_n;
        }
        out
    }

    /// Every robot contact of the current state with its column of [`Self::account`].
    pub fn accounted_contacts(&self, sim: &Sim) -> Vec<super::account::AccountedContact> {
        let is_robot = |g: usize| self.robot_geom.get(g).copied().unwrap_or(false);
        let n = super::account::DIGIT360_ACCOUNT.len();
        let mut out = Vec::new();
        for (i, c) in sim.data().contact().iter().enumerate() {
            let Some((g, touched)) = super::account::robot_side(c.geom, c.flex, is_robot) else {
                continue;
            };
            let column = if super::account::is_surroundings_touched(sim, touched) {
                n - 1
            } else {
                self.sensors
                    .iter()
                    .position(|s| s.gel.index() == g)
                    .unwrap_or(n - 2)
            };
            out.push(super::account::AccountedContact {
                contact: i,
                robot_geom: g,
                touched,
                column,
                force_n: super::contact_force_world(sim, i).norm(),
            });
        }
        out
    }

    /// What each sensor felt in the last [`Digit360Array::render`], in
    /// [`DIGIT360_FINGERS`] order.
    pub fn readings(&self) -> &[Digit360Reading] {
        &self.readings
    }

    /// The last smoothed indentation map of the sensor rendered last, m.
    pub fn depth(&self) -> &[f64] {
        &self.depth
    }

    /// Where a world point projects in sensor `s`'s image, in pixels (x right, y down).
    /// `None` when the point is outside the field of view or `s` is not a sensor index.
    pub fn project(&self, sim: &Sim, s: usize, point_world: &Vector3<f64>) -> Option<(f64, f64)> {
        let (origin, rotation) = site_pose(sim, self.sensors.get(s)?.lens);
        optics::project_dir(&self.config, &(rotation.inverse() * (point_world - origin)))
    }

    /// Shades the current gel state into `out` (zero state gives the background).
    fn shade_into(&self, out: &mut [u8]) {
        let state = GelState {
            depth: &self.depth,
            shift_x: &self.shift[0],
            shift_y: &self.shift[1],
            inside: &self.inside,
        };
        shade::shade(&self.config, &state, out);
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
    let positive = [
        ("depth_scale_m", config.depth_scale_m),
        ("gel_modulus_pa", config.gel_modulus_pa),
        ("gel_thickness_m", config.gel_thickness_m),
    ];
    for (field, value) in positive {
        if !(value.is_finite() && value > 0.0) {
            return bad(field, value, "must be a finite number > 0");
        }
    }
    let non_negative = [
        ("blur_sigma_px", config.blur_sigma_px),
        ("marker_spacing_px", config.marker_spacing_px),
    ];
    for (field, value) in non_negative {
        if !(value.is_finite() && value >= 0.0) {
            return bad(field, value, "must be a finite number >= 0");
        }
    }
    Ok(())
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

fn site_pose(sim: &Sim, site: SiteId) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let data = sim.data();
    let rotation = rotation_from_xmat(&data.site_xmat()[site.index()]);
    (
        Vector3::from(data.site_xpos()[site.index()]),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}
