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
use super::patches::{
    CapsuleProfile, FaceFrame, PatchFrame, box_face_patch, capsule_patch, set_cover_radii, taxel,
};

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

    /// The taxel of region `region` nearest the region's centroid at the current state
    /// (`None` for an unknown or empty region).
    pub fn central_taxel(&self, sim: &Sim, region: &str) -> Option<usize> {
        let r = self.regions.iter().find(|r| r.name == region)?;
        let frames = self.world_frames(sim);
        let centroid = r.taxels.clone().map(|k| frames[k][0]).sum::<Vector3<f64>>()
            / r.taxels.len().max(1) as f64;
        r.taxels.clone().min_by(|&a, &b| {
            (frames[a][0] - centroid)
                .norm()
                .total_cmp(&(frames[b][0] - centroid).norm())
        })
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
