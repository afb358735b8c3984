//! The geometry of the taxel patches: box faces, capsule profiles, the grids laid on
//! them and each taxel's cover radius (see [`super::layout`]).

use nalgebra::Vector3;

use super::exposure::Exposure;
use super::layout::Taxel;

/// Cover radius as a multiple of a taxel cell's half-diagonal.
const COVER_FRACTION: f64 = 1.0;

/// Sets each taxel's cover radius to its cell's half-diagonal: its nearest neighbour at
/// `d1` and its nearest neighbour more than 60° away from that direction at `d2` span a
/// cell of half-diagonal `½ √(d1² + d2²)` (on a square grid, the farthest a point of the
/// cell lies from its taxel). Both spacings are capped at 1.5 × the region's median
/// nearest-neighbour spacing, so a taxel at the edge of an island of skin does not reach
/// across the gap to the next one.
pub(super) fn set_cover_radii(taxels: &mut [Taxel]) {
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
pub(super) struct FaceFrame {
    pub normal: Vector3<f64>,
    pub t1: Vector3<f64>,
    t2: Vector3<f64>,
    centre: Vector3<f64>,
    extent: (f64, f64),
}

impl FaceFrame {
    pub(super) fn new(inner: Vector3<f64>, distal: Vector3<f64>, half: [f64; 3]) -> Option<Self> {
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
    pub(super) fn grid(&self, step: f64) -> impl Iterator<Item = Vector3<f64>> + '_ {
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
pub(super) struct PatchFrame {
    /// Capsule axis, oriented distally (±z of the geom).
    axis: Vector3<f64>,
    /// Palmar direction ⊥ axis.
    palmar: Vector3<f64>,
    /// `axis × palmar`.
    side: Vector3<f64>,
}

impl PatchFrame {
    pub(super) fn new(
        inner: Vector3<f64>,
        distal: Vector3<f64>,
        axis: Vector3<f64>,
    ) -> Option<Self> {
        let axis = if axis.dot(&distal) < 0.0 { -axis } else { axis };
        let palmar = (inner - axis * axis.dot(&inner)).try_normalize(1e-9)?;
        Some(Self {
            side: axis.cross(&palmar),
            axis,
            palmar,
        })
    }

    /// The capsule axis, oriented distally.
    pub(super) fn axis(&self) -> Vector3<f64> {
        self.axis
    }

    /// The palmar direction, perpendicular to the axis.
    pub(super) fn palmar(&self) -> Vector3<f64> {
        self.palmar
    }
}

/// A capsule patch's shape: radius, half-length, span and how far onto the distal cap.
pub(super) struct CapsuleProfile<'a> {
    pub frame: &'a PatchFrame,
    pub radius: f64,
    pub half_len: f64,
    pub span_rad: f64,
    pub distal_cap: f64,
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
pub(super) fn capsule_patch(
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

pub(super) fn box_face_patch(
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

pub(super) fn taxel(
    region: usize,
    pos: Vector3<f64>,
    normal: Vector3<f64>,
    t1: Vector3<f64>,
) -> Taxel {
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
