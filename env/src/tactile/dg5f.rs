//! The DG-5F whole-hand taxel array: 748 taxels over the palm and the inner surfaces of
//! the proximal, middle and distal phalanx and the fingertip pad of all five fingers.
//!
//! | region | geom | grid | taxels |
//! | --- | --- | --- | --- |
//! | palm | `rl_dg_palm_col_a`, +x face | 12 × 14 | 168 |
//! | each finger, proximal phalanx | `rl_dg_<f>_2_col` | 9 × 4 over 120° | 36 |
//! | each finger, middle phalanx | `rl_dg_<f>_3_col` | 9 × 4 over 120° | 36 |
//! | each finger, distal phalanx | `rl_dg_<f>_4_col` | 6 × 4 over 120° | 24 |
//! | each finger, fingertip pad | `rl_dg_<f>_tip_col`, over 80 % of the cap | 5 × 4 over 120° | 20 |
//!
//! 168 + 5 × (36 + 36 + 24 + 20) = 748. The inner side is the link's +x for fingers 2–5
//! and the palm, and +z for the thumb, whose links extend along +y (assets/robots/README.md).

use super::layout::{Patch, RegionSpec};

/// Taxels of the DG-5F array.
pub const DG5F_TAXELS: usize = 748;

const PHALANX: [(&str, &str, usize, f64); 4] = [
    ("proximal", "2", 9, 0.0),
    ("middle", "3", 9, 0.0),
    ("distal", "4", 6, 0.0),
    ("tip", "tip", 5, 0.8),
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
    let mut specs = vec![RegionSpec {
        name: "palm",
        geom: "rl_dg_palm_col_a",
        inner_dir_body: [1.0, 0.0, 0.0],
        distal_dir_body: [0.0, 0.0, 1.0],
        patch: Patch::BoxFace { rows: 12, cols: 14 },
    }];
    for (i, &(_, f)) in FINGERS.iter().enumerate() {
        let (inner, distal) = if f == 1 {
            ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0])
        } else {
            ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
        };
        for (j, &(_, _, rows, distal_cap)) in PHALANX.iter().enumerate() {
            let (name, geom) = &names()[i * PHALANX.len() + j];
            specs.push(RegionSpec {
                name,
                geom,
                inner_dir_body: inner,
                distal_dir_body: distal,
                patch: Patch::Capsule {
                    rows,
                    cols: 4,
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
        assert_eq!(specs.len(), 21);
        assert_eq!(
            specs.iter().map(RegionSpec::count).sum::<usize>(),
            DG5F_TAXELS
        );
        assert_eq!(specs[1].name, "thumb_proximal");
        assert_eq!(specs[1].geom, "rl_dg_1_2_col");
        assert_eq!(specs[20].geom, "rl_dg_5_tip_col");
    }
}
