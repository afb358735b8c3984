//! Each frame's gel state: the contacts on a gel grouped by object, the touching surface
//! found by ray queries, the indentation solved by the gel model ([`super::gel`]), and
//! the shear field with the image shift it causes.

use nalgebra::Vector3;

use super::optics;
use super::shade::gaussian_blur;
use super::{Digit360Array, Digit360Reading, gel, site_pose};
use crate::sim::Sim;
use crate::tactile::contact_force_world;
use crate::tactile::query::{Surface, normal_gap, supported};

/// Pixels whose gel point lies within this distance of a contact are ray-cast, m.
const SEARCH_RADIUS_M: f64 = 0.011;
/// The gap ray starts this far outside the gel, m (deeper than any indentation).
const GAP_REACH_M: f64 = 0.006;
/// Deepest overlap the gap ray looks for, m.
const GAP_INSIDE_M: f64 = 0.01;
/// The shear field's edge is smoothed by this fraction of the depth blur.
const SHEAR_EDGE_BLUR: f64 = 0.5;
/// Tip radius of the point load used for an object without a ray query, m.
const POINT_LOAD_RADIUS_M: f64 = 0.001;

/// The contacts of one gel with one object, summed.
#[derive(Debug, Clone)]
pub(super) struct Group {
    other: Surface,
    normal_n: f64,
    /// Tangential force on the gel, world.
    tangential: Vector3<f64>,
    /// Force-weighted contact point, world (divide by `normal_n`).
    pos_weighted: Vector3<f64>,
}

impl Digit360Array {
    /// The contacts of sensor `s`'s gel, grouped by the object touched (in contact order).
    fn groups(&self, sim: &Sim, s: usize) -> Vec<Group> {
        let gel = self.sensors[s].gel.index();
        let mut groups: Vec<Group> = Vec::new();
        for (i, c) in sim.data().contact().iter().enumerate() {
            let sides = Surface::of_contact(c.geom, c.flex);
            let Some(side) = (0..2).find(|&k| sides[k] == Some(Surface::Geom(gel))) else {
                continue;
            };
            let Some(other) = sides[1 - side] else {
                continue;
            };
            let f1 = contact_force_world(sim, i);
            let on_gel = if side == 1 { f1 } else { -f1 };
            let n = Vector3::new(c.frame[0], c.frame[1], c.frame[2]);
            let outward = if side == 0 { n } else { -n };
            let normal_n = (-on_gel.dot(&outward)).max(0.0);
            let tangential = on_gel - outward * on_gel.dot(&outward);
            let pos = Vector3::from(c.pos);
            match groups.iter_mut().find(|g| g.other == other) {
                Some(g) => {
                    g.normal_n += normal_n;
                    g.tangential += tangential;
                    g.pos_weighted += pos * normal_n;
                }
                None => groups.push(Group {
                    other,
                    normal_n,
                    tangential,
                    pos_weighted: pos * normal_n,
                }),
            }
        }
        groups
    }

    /// Computes sensor `s`'s indentation and shear, smoothed, into the buffers.
    pub(super) fn gel_state(&mut self, sim: &Sim, s: usize) -> Digit360Reading {
        self.depth.fill(0.0);
        self.shear.fill(Vector3::zeros());
        self.shift.iter_mut().for_each(|v| v.fill(0.0));
        let groups = self.groups(sim, s);
        let mut reading = Digit360Reading {
            objects: groups.len(),
            ..Digit360Reading::default()
        };
        if groups.is_empty() {
            return reading;
        }
        let (origin, rotation) = site_pose(sim, self.sensors[s].lens);
        let inv = rotation.inverse();
        let k_n = self.config.normal_stiffness_pa_per_m();
        let mut tangential_total = Vector3::zeros();
        let mut gaps: Vec<(f64, f64, usize)> = Vec::new();
        for g in &groups {
            reading.normal_force_n += g.normal_n;
            tangential_total += g.tangential;
            if g.normal_n <= 0.0 {
                continue;
            }
            let centre = inv * (g.pos_weighted / g.normal_n - origin);
            let modelled = supported(sim, g.other);
            gaps.clear();
            for (k, px) in self.pixels.iter().enumerate() {
                let Some(px) = px else { continue };
                let lateral = (px.point - centre).norm();
                if lateral > SEARCH_RADIUS_M {
                    continue;
                }
                let gap = if modelled {
                    normal_gap(
                        sim,
                        g.other,
                        &(origin + rotation * px.point),
                        &(rotation * px.normal),
                        GAP_REACH_M,
                        GAP_INSIDE_M,
                    )
                    .ok()
                    .flatten()
                } else {
                    Some(lateral * lateral / (2.0 * POINT_LOAD_RADIUS_M))
                };
                if let Some(gap) = gap {
                    gaps.push((gap, px.area_m2, k));
                }
            }
            if gaps.is_empty() {
                // The rays found no surface near the contact (an edge grazing the gel):
                // draw the load as a point at the contact.
                for (k, px) in self.pixels.iter().enumerate() {
                    let Some(px) = px else { continue };
                    let lateral = (px.point - centre).norm();
                    if lateral <= SEARCH_RADIUS_M {
                        gaps.push((
                            lateral * lateral / (2.0 * POINT_LOAD_RADIUS_M),
                            px.area_m2,
                            k,
                        ));
                    }
                }
                reading.unmodelled += 1;
            } else if !modelled {
                reading.unmodelled += 1;
            }
            gaps.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.2.cmp(&b.2)));
            let sorted: Vec<(f64, f64)> = gaps.iter().map(|&(g, a, _)| (g, a)).collect();
            let Some(approach) = gel::approach(&sorted, g.normal_n, k_n) else {
                continue;
            };
            let mut area = 0.0;
            let mut pressed = Vec::new();
            for &(gap, a, k) in &gaps {
                let u = approach - gap;
                if u <= 0.0 {
                    break;
                }
                self.depth[k] += u;
                area += a;
                pressed.push(k);
            }
            reading.contact_area_m2 += area;
            if area > 0.0 {
                let t_lens = inv * g.tangential;
                let mut d = t_lens / (self.config.shear_stiffness_pa_per_m() * area);
                if d.norm() > gel::MAX_SHEAR_M {
                    d *= gel::MAX_SHEAR_M / d.norm();
                }
                for k in pressed {
                    if let Some(px) = &self.pixels[k] {
                        self.shear[k] += d - px.normal * d.dot(&px.normal);
                    }
                }
            }
        }
        reading.shear_force_n = tangential_total.norm();
        reading.max_depth_m = self.depth.iter().copied().fold(0.0, f64::max);
        self.shift_from_shear();
        let (w, h, sigma) = (
            self.config.width,
            self.config.height,
            self.config.blur_sigma_px,
        );
        gaussian_blur(&mut self.depth, &mut self.scratch, w, h, sigma);
        // The shear field is uniform under a contact; soften only its edge.
        for shift in &mut self.shift {
            gaussian_blur(shift, &mut self.scratch, w, h, sigma * SHEAR_EDGE_BLUR);
        }
        reading
    }

    /// Image-space shift of each sheared pixel: where its gel point moves in the image.
    fn shift_from_shear(&mut self) {
        let w = self.config.width;
        for (k, d) in self.shear.iter().enumerate() {
            if *d == Vector3::zeros() {
                continue;
            }
            let Some(px) = &self.pixels[k] else { continue };
            if let Some((x, y)) = optics::project_dir(&self.config, &(px.point + d)) {
                self.shift[0][k] = x - ((k % w) as f64 + 0.5);
                self.shift[1][k] = y - ((k / w) as f64 + 0.5);
            }
        }
    }
}
