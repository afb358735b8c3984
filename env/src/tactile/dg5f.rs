//! The DG-5F whole-hand taxel array: 748 taxels over the palm and the inner surfaces of
//! the proximal, middle and distal phalanx and the fingertip pad of all five fingers.
//!
//! | region | geom | layout | taxels |
//! | --- | --- | --- | --- |
//! | palm | `rl_dg_palm_col_a`, exposed part of the +x face | spread evenly, 4.4 mm pitch | 81 |
//! | thenar | `rl_dg_1_1_col` (thumb metacarpal block), exposed part of its +x face | spread evenly | 4 |
//! | hypothenar | `rl_dg_5_1_col` (little-finger metacarpal block), exposed part of its +x face | spread evenly | 83 |
//! | each finger, proximal phalanx | `rl_dg_<f>_2_col` | 120° of the capsule over its exposed stretch (4 × 9; thumb 3 × 12) | 36 |
//! | each finger, middle phalanx | `rl_dg_<f>_3_col` | as above (6 × 6) | 36 |
//! | each finger, distal phalanx | `rl_dg_<f>_4_col` | as above (3 × 8; thumb and little 4 × 6) | 24 |
//! | each finger, fingertip pad | `rl_dg_<f>_tip_col`, over the distal cap to the pole | as above (4 × 5) | 20 |
//!
//! A phalanx's exposed stretch is what stays clear of its neighbours over the whole joint
//! range: the knuckle housing covers the base of a proximal phalanx when it flexes, and
//! the next phalanx covers the skin just before a joint at ±90°. The grid's rows and
//! columns are chosen for an even pitch over that stretch (`layout::Patch::Capsule`).
//!
//! The palm surface is three geoms: the thumb's and the little finger's metacarpal blocks
//! stand proud of the palm box and hide part of its face (and sweep over more of it as
//! they move), so the 168 palm taxels lie on the exposed parts of all three, in proportion
//! to their exposed areas ([`super::exposure`]).
//!
//! 168 + 5 × (36 + 36 + 24 + 20) = 748. The inner side is the link's +x for fingers 2–5
//! and the palm, and +z for the thumb, whose links extend along +y (assets/robots/README.md).

use super::layout::{Patch, RegionSpec};

/// Taxels of the DG-5F array.
pub const DG5F_TAXELS: usize = 748;

/// The palm's regions: name, geom, taxels (168 in all).
const PALM: [(&str, &str, usize); 3] = [
    ("palm", "rl_dg_palm_col_a", 81),
    ("palm_thenar", "rl_dg_1_1_col", 4),
    ("palm_hypothenar", "rl_dg_5_1_col", 83),
];

/// Phalanx name, link suffix, taxels, and how far onto the distal cap the patch runs.
const PHALANX: [(&str, &str, usize, f64); 4] = [
    ("proximal", "2", 36, 0.0),
    ("middle", "3", 36, 0.0),
    ("distal", "4", 24, 0.0),
    ("tip", "tip", 20, 1.0),
];

const FINGERS: [(&str, usize); 5] = [
    ("thumb", 1),
    ("index", 2),
    ("middle", 3),
    ("ring", 4),
    ("little", 5),
];

/// Region names `<finger>_<phalanx>` and their geoms, built once.
fn names() -> &'static [(String, String)] {
    static NAMES: std::sync::OnceLock<Vec<(String, String)>> = std::sync::OnceLock::new();
    NAMES.get_or_init(|| {
        FINGERS
            .iter()
            .flat_map(|&(finger, f)| {
                PHALANX.iter().map(move |&(phalanx, link, _, _)| {
                    (
                        format!("{finger}_{phalanx}"),
                        format!("rl_dg_{f}_{link}_col"),
                    )
                })
            })
            .collect()
    })
}

/// The region specs of the DG-5F array, palm first, then thumb to little finger,
/// proximal to tip.
pub fn dg5f_regions() -> Vec<RegionSpec> {
    let mut specs: Vec<RegionSpec> = PALM
        .iter()
        .map(|&(name, geom, count)| RegionSpec {
            name,
            geom,
            inner_dir_body: [1.0, 0.0, 0.0],
            distal_dir_body: [0.0, 0.0, 1.0],
            patch: Patch::ExposedFace { count },
        })
        .collect();
    for (i, &(_, f)) in FINGERS.iter().enumerate() {
        let (inner, distal) = if f == 1 {
            ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0])
        } else {
            ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
        };
        for (j, &(_, _, count, distal_cap)) in PHALANX.iter().enumerate() {
            let (name, geom) = &names()[i * PHALANX.len() + j];
            specs.push(RegionSpec {
                name,
                geom,
                inner_dir_body: inner,
                distal_dir_body: distal,
                patch: Patch::Capsule {
                    count,
                    span_deg: 120.0,
                    distal_cap,
                },
            });
        }
    }
    specs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spec_counts_748_taxels() {
        let specs = dg5f_regions();
        assert_eq!(specs.len(), 23);
        assert_eq!(PALM.iter().map(|p| p.2).sum::<usize>(), 168);
        assert_eq!(
            specs.iter().map(RegionSpec::count).sum::<usize>(),
            DG5F_TAXELS
        );
        assert_eq!(specs[3].name, "thumb_proximal");
        assert_eq!(specs[3].geom, "rl_dg_1_2_col");
        assert_eq!(specs[22].geom, "rl_dg_5_tip_col");
    }
}
