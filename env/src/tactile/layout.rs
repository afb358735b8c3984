//! The whole-hand taxel layout: taxels on the inner (palmar) surfaces of the hand's
//! collision primitives, generated deterministically from the compiled model.
//!
//! A region is a patch on one geom:
//! - [`Patch::Capsule`]: a `rows × cols` grid on the palmar side of a capsule. Rows run
//!   along the capsule's profile by arc length (the cylinder, optionally continuing over
//!   the distal cap), columns span `±span_deg/2` around the palmar direction.
//! - [`Patch::BoxFace`]: a `rows × cols` grid on one face of a box, inset by 10 %.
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

/// How taxels are laid out on one geom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Patch {
    /// A grid on the palmar side of a capsule.
    Capsule {
        /// Rows along the finger.
        rows: usize,
        /// Columns around the capsule.
        cols: usize,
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
}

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
            Patch::Capsule { rows, cols, .. } | Patch::BoxFace { rows, cols } => rows * cols,
        }
    }
}

/// One taxel, in its geom's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Taxel {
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
                        rows,
                        cols,
                        span_deg,
                        distal_cap,
                    },
                    G::mjGEOM_CAPSULE,
                ) => {
                    let frame = PatchFrame::new(inner, distal, Vector3::z())
                        .ok_or(LayoutError::DegenerateFrame { region: spec.name })?;
                    capsule_patch(
                        &frame,
                        size[0],
                        size[1],
                        (rows, cols),
                        span_deg,
                        distal_cap,
                        index,
                        &mut taxels,
                    );
                }
                (Patch::BoxFace { rows, cols }, G::mjGEOM_BOX) => {
                    box_face_patch(inner, distal, size, (rows, cols), index, &mut taxels)
                        .ok_or(LayoutError::DegenerateFrame { region: spec.name })?;
                }
                (Patch::Capsule { .. }, _) => {
                    return Err(LayoutError::WrongGeomType {
                        region: spec.name,
                        geom: spec.geom,
                        expected: "capsule",
                    });
                }
                (Patch::BoxFace { .. }, _) => {
                    return Err(LayoutError::WrongGeomType {
                        region: spec.name,
                        geom: spec.geom,
                        expected: "box",
                    });
                }
            }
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

#[allow(clippy::too_many_arguments)]
fn capsule_patch(
    frame: &PatchFrame,
    radius: f64,
    half_len: f64,
    (rows, cols): (usize, usize),
    span_deg: f64,
    distal_cap: f64,
    region: usize,
    out: &mut Vec<Taxel>,
) {
    // Arc length along the profile, from the proximal end of the cylinder (s = 0) over
    // the cylinder (s = 2h) and onto the distal cap.
    let s_end = 2.0 * half_len + distal_cap * radius * std::f64::consts::FRAC_PI_2;
    let span = span_deg.to_radians();
    for row in 0..rows {
        let s = (row as f64 + 0.5) / rows as f64 * s_end;
        let (axial, cap_angle) = if s <= 2.0 * half_len {
            (s - half_len, 0.0)
        } else {
            (half_len, (s - 2.0 * half_len) / radius)
        };
        for col in 0..cols {
            let phi = ((col as f64 + 0.5) / cols as f64 - 0.5) * span;
            let radial = frame.palmar * phi.cos() + frame.side * phi.sin();
            let normal = radial * cap_angle.cos() + frame.axis * cap_angle.sin();
            let pos = frame.axis * axial + normal * radius;
            let t1 = frame.axis * cap_angle.cos() - radial * cap_angle.sin();
            out.push(taxel(region, pos, normal, t1));
        }
    }
}

fn box_face_patch(
    inner: Vector3<f64>,
    distal: Vector3<f64>,
    half: [f64; 3],
    (rows, cols): (usize, usize),
    region: usize,
    out: &mut Vec<Taxel>,
) -> Option<()> {
    // The face: the box axis closest to the inner direction.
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
    let (e1, e2) = (extent(&t1) * 0.9, extent(&t2) * 0.9);
    let centre = normal * half_v[face];
    for row in 0..rows {
        let u = ((row as f64 + 0.5) / rows as f64 * 2.0 - 1.0) * e1;
        for col in 0..cols {
            let v = ((col as f64 + 0.5) / cols as f64 * 2.0 - 1.0) * e2;
            out.push(taxel(region, centre + t1 * u + t2 * v, normal, t1));
        }
    }
    Some(())
}

fn taxel(region: usize, pos: Vector3<f64>, normal: Vector3<f64>, t1: Vector3<f64>) -> Taxel {
    let t2 = normal.cross(&t1);
    Taxel {
        region,
        pos: pos.into(),
        normal: normal.into(),
        t1: t1.into(),
        t2: t2.into(),
    }
}
