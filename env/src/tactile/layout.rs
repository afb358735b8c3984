//! The whole-hand taxel layout: taxels on the inner (palmar) surfaces of the hand's
//! collision primitives, generated deterministically from the compiled model.
//!
//! A region is a patch on one geom:
//! - [`Patch::Capsule`]: `count` taxels in a `rows × cols` grid on the palmar side of a
//!   capsule, over the longest stretch of its profile that no other hand geom can cover.
//!   Rows run along the profile by arc length (the cylinder, optionally continuing over
//!   the distal cap), columns span `±span_deg/2` around the palmar direction; `rows` and
//!   `cols` (`rows · cols = count`) are chosen to make the pitch along and across the
//!   finger as equal as the stretch allows.
//! - [`Patch::BoxFace`]: a `rows × cols` grid on one face of a box, inset by 10 %.
//! - [`Patch::ExposedFace`]: `count` taxels spread evenly (farthest-point seeding, then
//!   Lloyd) over the part of a box face that no other hand geom can cover
//!   ([`super::exposure`]): the palm, whose face the thumb's and little finger's
//!   metacarpal blocks partly hide, and those blocks' own palmar faces.
//!
//! **Every taxel can be touched.** Generation fails with [`LayoutError::ShieldedTaxel`]
//! if any taxel of any patch lies within 0.5 mm of the inside of a geom that can never
//! collide with its own (at home and across the joints that move one against the other).
//!
//! Each taxel also has a **cover radius**, the half-diagonal of its cell. A contact is on
//! the skin when a taxel facing it lies within that taxel's radius (see [`super::spread`]).
//!
//! Every taxel has a position, an outward normal and a tangent frame (`t1` along the
//! finger towards the tip, `t2 = n × t1`), all in its geom's local frame; world values
//! follow from `geom_xpos`/`geom_xmat` at run time.

use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use crate::error::SimError;
use crate::ids::GeomId;
use crate::rotation::quat_from_wxyz;
use crate::sim::Sim;

use super::exposure::{CLEARANCE_M, Exposure, Neighbours, spread_evenly};

/// How taxels are laid out on one geom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Patch {
    /// A grid on the palmar side of a capsule.
    Capsule {
        /// Number of taxels.
        count: usize,
        /// Angular span of the columns, degrees.
        span_deg: f64,
        /// Continue the rows over the distal hemispherical cap (fingertips), up to this
        /// fraction of the way to the pole (0 = cylinder only).
        distal_cap: f64,
    },
    /// A grid on the box face whose outward normal is the region's inner direction.
    BoxFace {
        /// Rows along the region's distal direction.
        rows: usize,
        /// Columns across.
        cols: usize,
    },
    /// `count` taxels over the exposed part of the box face whose outward normal is the
    /// region's inner direction.
    ExposedFace {
        /// Number of taxels.
        count: usize,
    },
}

/// Candidate spacing on an exposed face, m.
const EXPOSED_GRID_M: f64 = 0.001;
/// Cover radius as a multiple of the largest taxel cell's half-diagonal.
const COVER_FRACTION: f64 = 1.0;

/// One sensorised region of the hand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionSpec {
    /// Region name, e.g. `index_proximal`.
    pub name: &'static str,
    /// The collision geom it covers.
    pub geom: &'static str,
    /// The inner (palmar) direction, in the geom's body frame.
    pub inner_dir_body: [f64; 3],
    /// The distal direction (towards the fingertip), in the geom's body frame.
    pub distal_dir_body: [f64; 3],
    /// The taxel grid.
    pub patch: Patch,
}

impl RegionSpec {
    /// Number of taxels in the region.
    pub fn count(&self) -> usize {
        match self.patch {
            Patch::BoxFace { rows, cols } => rows * cols,
            Patch::Capsule { count, .. } | Patch::ExposedFace { count } => count,
        }
    }
}

/// One taxel, in its geom's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Taxel {
    /// How far from the taxel a contact still lies on its skin, m (its cell's reach).
    pub cover_radius_m: f64,
    /// Index of its region in [`TaxelLayout::regions`].
    pub region: usize,
    /// Position on the geom surface, m, geom frame.
    pub pos: [f64; 3],
    /// Outward surface normal, geom frame.
    pub normal: [f64; 3],
    /// First tangent (along the finger, distal), geom frame.
    pub t1: [f64; 3],
    /// Second tangent, `normal × t1`, geom frame.
    pub t2: [f64; 3],
}

/// A region resolved in a model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Region {
    /// Region name.
    pub name: &'static str,
    /// Geom name.
    pub geom_name: &'static str,
    /// Geom id.
    #[serde(skip)]
    pub geom: GeomId,
    /// The region's taxels, as a range of taxel indices.
    pub taxels: std::ops::Range<usize>,
}

/// What can be wrong with a layout spec against a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LayoutError {
    /// A geom of the spec is missing.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A region's geom has the wrong primitive type for its patch.
    #[error("taxel region {region}: geom {geom:?} must be a {expected}")]
    WrongGeomType {
        /// The region.
        region: &'static str,
        /// The geom.
        geom: &'static str,
        /// The primitive its patch needs.
        expected: &'static str,
    },
    /// Fewer exposed candidate points than taxels asked for.
    #[error("taxel region {region}: only {exposed} exposed points on {geom:?} for {count} taxels")]
    TooLittleExposed {
        /// The region.
        region: &'static str,
        /// The geom.
        geom: &'static str,
        /// Exposed candidates.
        exposed: usize,
        /// Taxels asked for.
        count: usize,
    },
    /// A taxel lies inside (or within 0.5 mm of) a hand geom that never collides with its
    /// own, so nothing could ever touch it.
    #[error(
        "taxel {taxel} of region {region} lies {depth_mm:.2} mm inside geom {shield:?} at some joint position: it could never be touched"
    )]
    ShieldedTaxel {
        /// The region.
        region: &'static str,
        /// Taxel index within the region.
        taxel: usize,
        /// The shielding geom.
        shield: String,
        /// How deep inside, mm (negative: outside but closer than the clearance).
        depth_mm: f64,
    },
    /// A geom that could shield a region has no analytic shape (a mesh in the hand).
    #[error("taxel region {region}: shielding geom {shield:?} is not a primitive")]
    UnsupportedShield {
        /// The region.
        region: &'static str,
        /// The geom.
        shield: String,
    },
    /// A region's inner and distal directions are parallel or zero.
    #[error("taxel region {region}: inner and distal directions must be non-zero and not parallel")]
    DegenerateFrame {
        /// The region.
        region: &'static str,
    },
}

/// The taxels of a hand, in region order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaxelLayout {
    /// The regions.
    pub regions: Vec<Region>,
    /// All taxels.
    pub taxels: Vec<Taxel>,
}

impl TaxelLayout {
    /// Generates the layout of `specs` on `sim`'s model.
    ///
    /// # Errors
    /// [`LayoutError`] naming the region and geom that do not fit.
    pub fn generate(sim: &Sim, specs: &[RegionSpec]) -> Result<Self, LayoutError> {
        let model = sim.model();
        let mut regions = Vec::with_capacity(specs.len());
        let mut taxels = Vec::new();
        for (index, spec) in specs.iter().enumerate() {
            let geom = sim.geom_id(spec.geom)?;
            let g = geom.index();
            let body_from_geom = quat_from_wxyz(&model.geom_quat()[g]);
            let to_geom = |v: [f64; 3]| body_from_geom.inverse() * Vector3::from(v);
            let (inner, distal) = (to_geom(spec.inner_dir_body), to_geom(spec.distal_dir_body));
            let size = model.geom_size()[g];
            let start = taxels.len();
            let gtype = model.geom_type()[g];
            use mujoco_rs::prelude::MjtGeomBase as G;
            match (spec.patch, gtype) {
                (
                    Patch::Capsule {
                        count,
                        span_deg,
                        distal_cap,
                    },
                    G::mjGEOM_CAPSULE,
                ) => {
                    let frame = PatchFrame::new(inner, distal, Vector3::z())
                        .ok_or(LayoutError::DegenerateFrame { region: spec.name })?;
                    let profile = CapsuleProfile {
                        frame: &frame,
                        radius: size[0],
                        half_len: size[1],
                        span_rad: span_deg.to_radians(),
                        distal_cap,
                    };
                    let exposure = exposure_of(sim, spec, g)?;
                    capsule_patch(&profile, count, &exposure, index, &mut taxels).ok_or(
                        LayoutError::TooLittleExposed {
                            region: spec.name,
                            geom: spec.geom,
                            exposed: 0,
                            count,
                        },
                    )?;
                }
                (Patch::BoxFace { rows, cols }, G::mjGEOM_BOX) => {
                    box_face_patch(inner, distal, size, (rows, cols), index, &mut taxels)
                        .ok_or(LayoutError::DegenerateFrame { region: spec.name })?;
                }
                (Patch::ExposedFace { count }, G::mjGEOM_BOX) => {
                    let frame = FaceFrame::new(inner, distal, size)
                        .ok_or(LayoutError::DegenerateFrame { region: spec.name })?;
                    let exposure = exposure_of(sim, spec, g)?;
                    let neighbours = Neighbours::of_geom(sim, g);
                    let candidates: Vec<Vector3<f64>> = frame
                        .grid(EXPOSED_GRID_M)
                        .filter(|p| exposure.exposed(p) && neighbours.touchable(p, &frame.normal))
                        .collect();
                    if candidates.len() < count {
                        return Err(LayoutError::TooLittleExposed {
                            region: spec.name,
                            geom: spec.geom,
                            exposed: candidates.len(),
                            count,
                        });
                    }
                    for k in spread_evenly(&candidates, count) {
                        taxels.push(taxel(index, candidates[k], frame.normal, frame.t1));
                    }
                }
                (Patch::Capsule { .. }, _) => {
                    return Err(LayoutError::WrongGeomType {
                        region: spec.name,
                        geom: spec.geom,
                        expected: "capsule",
                    });
                }
                (Patch::BoxFace { .. } | Patch::ExposedFace { .. }, _) => {
                    return Err(LayoutError::WrongGeomType {
                        region: spec.name,
                        geom: spec.geom,
                        expected: "box",
                    });
                }
            }
            let exposure = exposure_of(sim, spec, g)?;
            for (k, t) in taxels[start..].iter().enumerate() {
                let (clearance, by) = exposure.clearance(&Vector3::from(t.pos));
                if clearance < CLEARANCE_M {
                    let shield = by
                        .and_then(|h| sim.name_of::<GeomId>(h))
                        .unwrap_or("?")
                        .to_owned();
                    return Err(LayoutError::ShieldedTaxel {
                        region: spec.name,
                        taxel: k,
                        shield,
                        depth_mm: -clearance * 1e3,
                    });
                }
            }
            set_cover_radii(&mut taxels[start..]);
            regions.push(Region {
                name: spec.name,
                geom_name: spec.geom,
                geom,
                taxels: start..taxels.len(),
            });
        }
        Ok(Self { regions, taxels })
    }

    /// Number of taxels.
    pub fn len(&self) -> usize {
        self.taxels.len()
    }

    /// Whether the layout is empty.
    pub fn is_empty(&self) -> bool {
        self.taxels.is_empty()
    }

    /// World position, normal, t1 and t2 of every taxel at the current state.
    pub fn world_frames(&self, sim: &Sim) -> Vec<[Vector3<f64>; 4]> {
        let data = sim.data();
        self.taxels
            .iter()
            .map(|t| {
                let g = self.regions[t.region].geom.index();
                let (p, r) = geom_pose(data.geom_xpos()[g], &data.geom_xmat()[g]);
                [
                    p + r * Vector3::from(t.pos),
                    r * Vector3::from(t.normal),
                    r * Vector3::from(t.t1),
                    r * Vector3::from(t.t2),
                ]
            })
            .collect()
    }
}

/// World pose of a geom from `geom_xpos` and row-major `geom_xmat`.
pub(crate) fn geom_pose(pos: [f64; 3], xmat: &[f64; 9]) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let rotation = crate::rotation::rotation_from_xmat(xmat);
    (
        Vector3::from(pos),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

fn exposure_of(sim: &Sim, spec: &RegionSpec, g: usize) -> Result<Exposure, LayoutError> {
    Exposure::of_geom(sim, g).map_err(|e| LayoutError::UnsupportedShield {
        region: spec.name,
        shield: sim.name_of::<GeomId>(e.geom).unwrap_or("?").to_owned(),
    })
}

/// Sets each taxel's cover radius to its cell's half-diagonal: its nearest neighbour at
/// `d1` and its nearest neighbour more than 60° away from that direction at `d2` span a
/// cell of half-diagonal `½ √(d1² + d2²)` (on a square grid, the farthest a point of the
/// cell lies from its taxel). Both spacings are capped at 1.5 × the region's median
/// nearest-neighbour spacing, so a taxel at the edge of an island of skin does not reach
/// across the gap to the next one.
fn set_cover_radii(taxels: &mut [Taxel]) {
    let p: Vec<Vector3<f64>> = taxels.iter().map(|t| Vector3::from(t.pos)).collect();
    let nearest = |i: usize, filter: &dyn Fn(&Vector3<f64>) -> bool| {
        (0..p.len())
            .filter(|&j| j != i && filter(&(p[j] - p[i])))
            .map(|j| p[j] - p[i])
            .min_by(|a, b| a.norm().total_cmp(&b.norm()))
    };
    let mut nn: Vec<f64> = (0..p.len())
        .filter_map(|i| nearest(i, &|_| true).map(|v| v.norm()))
        .collect();
    nn.sort_by(f64::total_cmp);
    let cap = 1.5 * nn.get(nn.len() / 2).copied().unwrap_or(0.0);
    for (i, t) in taxels.iter_mut().enumerate() {
        let Some(first) = nearest(i, &|_| true) else {
            continue;
        };
        let d1 = first.norm().min(cap);
        let d2 = nearest(i, &|v| v.normalize().dot(&first.normalize()).abs() < 0.5)
            .map_or(d1, |v| v.norm())
            .min(cap);
        t.cover_radius_m = COVER_FRACTION * 0.5 * (d1 * d1 + d2 * d2).sqrt();
    }
}

/// A box face: its outward normal, tangents and half-extents along them.
struct FaceFrame {
    normal: Vector3<f64>,
    t1: Vector3<f64>,
    t2: Vector3<f64>,
    centre: Vector3<f64>,
    extent: (f64, f64),
}

impl FaceFrame {
    fn new(inner: Vector3<f64>, distal: Vector3<f64>, half: [f64; 3]) -> Option<Self> {
        let face = (0..3).max_by(|&a, &b| inner[a].abs().total_cmp(&inner[b].abs()))?;
        let mut normal = Vector3::zeros();
        normal[face] = inner[face].signum();
        let t1 = (distal - normal * normal.dot(&distal)).try_normalize(1e-9)?;
        let t2 = normal.cross(&t1);
        let half_v = Vector3::from(half);
        let extent = |dir: &Vector3<f64>| {
            dir.iter()
                .zip(half_v.iter())
                .map(|(d, h)| d.abs() * h)
                .sum::<f64>()
        };
        Some(Self {
            extent: (extent(&t1), extent(&t2)),
            centre: normal * half_v[face],
            normal,
            t1,
            t2,
        })
    }

    /// Points of the face on a square grid of `step` (cell centres).
    fn grid(&self, step: f64) -> impl Iterator<Item = Vector3<f64>> + '_ {
        let n1 = (2.0 * self.extent.0 / step).floor().max(1.0) as usize;
        let n2 = (2.0 * self.extent.1 / step).floor().max(1.0) as usize;
        (0..n1).flat_map(move |i| {
            (0..n2).map(move |j| {
                let u = ((i as f64 + 0.5) / n1 as f64 * 2.0 - 1.0) * self.extent.0;
                let v = ((j as f64 + 0.5) / n2 as f64 * 2.0 - 1.0) * self.extent.1;
                self.centre + self.t1 * u + self.t2 * v
            })
        })
    }
}

/// The palmar and distal directions of a capsule patch, orthogonalised against its axis.
struct PatchFrame {
    /// Capsule axis, oriented distally (±z of the geom).
    axis: Vector3<f64>,
    /// Palmar direction ⊥ axis.
    palmar: Vector3<f64>,
    /// `axis × palmar`.
    side: Vector3<f64>,
}

impl PatchFrame {
    fn new(inner: Vector3<f64>, distal: Vector3<f64>, axis: Vector3<f64>) -> Option<Self> {
        let axis = if axis.dot(&distal) < 0.0 { -axis } else { axis };
        let palmar = (inner - axis * axis.dot(&inner)).try_normalize(1e-9)?;
        Some(Self {
            side: axis.cross(&palmar),
            axis,
            palmar,
        })
    }
}

/// A capsule patch's shape: radius, half-length, span and how far onto the distal cap.
struct CapsuleProfile<'a> {
    frame: &'a PatchFrame,
    radius: f64,
    half_len: f64,
    span_rad: f64,
    distal_cap: f64,
}

impl CapsuleProfile<'_> {
    /// Arc length of the profile, from the proximal end of the cylinder (s = 0) over the
    /// cylinder (s = 2h) and onto the distal cap.
    fn length(&self) -> f64 {
        2.0 * self.half_len + self.distal_cap * self.radius * std::f64::consts::FRAC_PI_2
    }

    /// Position, outward normal and distal tangent at arc length `s`, column angle `phi`.
    fn at(&self, s: f64, phi: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (h, r, f) = (self.half_len, self.radius, self.frame);
        let (axial, cap_angle) = if s <= 2.0 * h {
            (s - h, 0.0)
        } else {
            (h, (s - 2.0 * h) / r)
        };
        let radial = f.palmar * phi.cos() + f.side * phi.sin();
        let normal = radial * cap_angle.cos() + f.axis * cap_angle.sin();
        let t1 = f.axis * cap_angle.cos() - radial * cap_angle.sin();
        (f.axis * axial + normal * r, normal, t1)
    }

    fn phi(&self, col: usize, cols: usize) -> f64 {
        ((col as f64 + 0.5) / cols as f64 - 0.5) * self.span_rad
    }
}

/// Profile samples when looking for the exposed stretch of a capsule.
const PROFILE_SAMPLES: usize = 240;

/// Column angles checked for exposure across the span.
const SPAN_SAMPLES: usize = 13;

/// `count` taxels in a grid over the longest stretch of the profile that is exposed
/// across the whole span (the whole profile unless a neighbouring link covers its ends),
/// with `rows × cols` chosen for the most even pitch.
fn capsule_patch(
    profile: &CapsuleProfile<'_>,
    count: usize,
    exposure: &Exposure,
    region: usize,
    out: &mut Vec<Taxel>,
) -> Option<()> {
    let len = profile.length();
    let s_of = |i: usize| (i as f64 + 0.5) / PROFILE_SAMPLES as f64 * len;
    let open = |i: usize| {
        (0..SPAN_SAMPLES)
            .all(|c| exposure.exposed(&profile.at(s_of(i), profile.phi(c, SPAN_SAMPLES)).0))
    };
    let (mut best, mut run_start) = (None::<(usize, usize)>, None);
    for i in 0..=PROFILE_SAMPLES {
        match (i < PROFILE_SAMPLES && open(i), run_start) {
            (true, None) => run_start = Some(i),
            (false, Some(a)) => {
                if best.is_none_or(|(b0, b1)| i - a > b1 - b0) {
                    best = Some((a, i));
                }
                run_start = None;
            }
            _ => {}
        }
    }
    let (a, b) = best?;
    let (s_lo, s_hi) = (s_of(a), s_of(b - 1));
    let arc = profile.span_rad * profile.radius;
    let (rows, cols) = even_grid(count, s_hi - s_lo, arc)?;
    for row in 0..rows {
        let s = s_lo + (row as f64 + 0.5) / rows as f64 * (s_hi - s_lo);
        for col in 0..cols {
            let (pos, normal, t1) = profile.at(s, profile.phi(col, cols));
            out.push(taxel(region, pos, normal, t1));
        }
    }
    Some(())
}

/// The factorisation `rows · cols = count` whose pitches `length / rows` and
/// `width / cols` are closest to equal.
fn even_grid(count: usize, length: f64, width: f64) -> Option<(usize, usize)> {
    (1..=count)
        .filter(|&r| count.is_multiple_of(r))
        .map(|r| (r, count / r))
        .min_by(|a, b| {
            let ratio = |(r, c): (usize, usize)| {
                let (p, q) = (length / r as f64, width / c as f64);
                p.max(q) / p.min(q)
            };
            ratio(*a).total_cmp(&ratio(*b))
        })
}

fn box_face_patch(
    inner: Vector3<f64>,
    distal: Vector3<f64>,
    half: [f64; 3],
    (rows, cols): (usize, usize),
    region: usize,
    out: &mut Vec<Taxel>,
) -> Option<()> {
    let f = FaceFrame::new(inner, distal, half)?;
    let (e1, e2) = (f.extent.0 * 0.9, f.extent.1 * 0.9);
    for row in 0..rows {
        let u = ((row as f64 + 0.5) / rows as f64 * 2.0 - 1.0) * e1;
        for col in 0..cols {
            let v = ((col as f64 + 0.5) / cols as f64 * 2.0 - 1.0) * e2;
            out.push(taxel(
                region,
                f.centre + f.t1 * u + f.t2 * v,
                f.normal,
                f.t1,
            ));
        }
    }
    Some(())
}

fn taxel(region: usize, pos: Vector3<f64>, normal: Vector3<f64>, t1: Vector3<f64>) -> Taxel {
    let t2 = normal.cross(&t1);
    Taxel {
        cover_radius_m: 0.0,
        region,
        pos: pos.into(),
        normal: normal.into(),
        t1: t1.into(),
        t2: t2.into(),
    }
}
