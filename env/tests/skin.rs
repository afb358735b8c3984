//! Skin coverage, compressive normals and conservation of the DG-5F taxel array, measured
//! by the sensor audit's physical probes; the Digit360 gel model against mass, meshes
//! and flex.

use cgp_env::robot::robot_spec;
use cgp_env::tactile::audit::{digit, fingertip, taxels};

#[test]
fn every_taxel_can_be_lit_normals_are_compressive_and_force_is_conserved() {
    let report = taxels::audit(robot_spec("ur5e_dg5f").expect("registered")).expect("audit");
    eprintln!("{report:#?}");
    assert!(
        report.never_lit.is_empty(),
        "never lit: {:?}",
        report.never_lit
    );
    assert!(
        report.min_normal_n >= 0.0,
        "tensile reading {}",
        report.min_normal_n
    );
    assert!(
        report.worst_conservation_rel <= 1e-9,
        "conservation error {}",
        report.worst_conservation_rel
    );
    // The backs and sides of the fingers and the palm read nothing.
    assert!(
        report.off_skin_presses > 100,
        "{} off-skin presses",
        report.off_skin_presses
    );
    for geom in [
        "rl_dg_palm_col_a",
        "rl_dg_2_2_col",
        "rl_dg_2_4_col",
        "rl_dg_3_3_col",
    ] {
        assert!(
            report.off_skin_geoms.iter().any(|g| g == geom),
            "{geom} not pressed off its skin"
        );
    }
    assert!(
        report.off_skin_leaks.is_empty(),
        "{:?}",
        report.off_skin_leaks
    );
    assert_eq!(report.off_skin_unsensed_fraction, 1.0);
    // Meshes and flex spread through the same geometry queries as primitives.
    for object in ["mesh", "flex"] {
        let presses: Vec<_> = report
            .object_presses
            .iter()
            .filter(|p| p.object == object)
            .collect();
        assert_eq!(
            presses.len(),
            2,
            "{object} pressed on the palm and a finger"
        );
        for p in presses {
            eprintln!("{p:?}");
            assert!(p.lit_taxels > 0 && p.sensed_n > 0.5, "{p:?}");
            assert_eq!(p.unmodelled_contacts, 0, "{p:?}");
            assert!(p.conservation_rel <= 1e-9, "{p:?}");
        }
    }
}

/// A fingertip pushing a flat face, from the pad to the very end of the finger (the way
/// a demonstrator pushes a box end-on), is felt: at least 80 % of the force at every angle.
#[test]
fn every_fingertip_senses_a_flat_face_from_the_pad_to_the_pole() {
    let presses =
        fingertip::flat_face(robot_spec("ur5e_dg5f").expect("registered")).expect("audit");
    assert_eq!(presses.len(), 5 * fingertip::FACE_ANGLES_DEG.len());
    let mut low = Vec::new();
    for p in &presses {
        eprintln!(
            "{:<12} {:>4.0} deg: sensed {:.3} of {:.3} N ({:.2}), unsensed {:?}",
            p.region, p.angle_deg, p.sensed_n, p.total_n, p.sensed_fraction, p.unsensed_n_by_region
        );
        // The plate really presses: most of its force reaches the hand.
        assert!(p.total_n > 0.5 * fingertip::FACE_FORCE_N, "{p:?}");
        if p.sensed_fraction < 0.8 {
            low.push(format!(
                "{} at {} deg: {:.2}",
                p.region, p.angle_deg, p.sensed_fraction
            ));
        }
    }
    assert!(low.is_empty(), "sensed fraction under 0.8: {low:?}");
}

#[test]
fn the_old_palm_grid_is_refused_because_the_metacarpal_blocks_hide_it() {
    use cgp_env::tactile::{LayoutError, Patch, RegionSpec, TactileConfig, TaxelArray};
    let env = cgp_env::RobotSim::load("ur5e_dg5f").expect("robot");
    let old_palm = RegionSpec {
        name: "palm",
        geom: "rl_dg_palm_col_a",
        inner_dir_body: [1.0, 0.0, 0.0],
        distal_dir_body: [0.0, 0.0, 1.0],
        patch: Patch::BoxFace { rows: 12, cols: 14 },
    };
    let err = TaxelArray::new(env.sim(), &[old_palm], TactileConfig::default())
        .expect_err("the old palm grid is refused");
    match &err {
        LayoutError::ShieldedTaxel {
            region,
            shield,
            depth_mm,
            ..
        } => {
            assert_eq!(*region, "palm");
            assert!(
                ["rl_dg_1_1_col", "rl_dg_5_1_col"].contains(&shield.as_str()) && *depth_mm > -0.5,
                "{err}"
            );
        }
        other => panic!("expected a shielded taxel, got {other}"),
    }
}

#[test]
fn digit360_depth_follows_force_not_mass_and_meshes_and_flex_make_images() {
    let report = digit::audit(robot_spec("panda_allegro").expect("registered")).expect("audit");
    for p in &report.presses {
        eprintln!(
            "{:<7} {:<13} {:.1} N: read {:.3} N, depth {:.3} mm, {} px, unmodelled {}",
            p.sensor,
            p.object,
            p.force_n,
            p.read_normal_n,
            p.max_depth_m * 1e3,
            p.image_px,
            p.unmodelled
        );
    }
    assert!(
        report.worst_mass_depth_rel <= 0.1,
        "mass dependence {}",
        report.worst_mass_depth_rel
    );
    assert!(report.mesh_imaged && report.flex_imaged);
    eprintln!(
        "shear: {} px changed by a held 0.6 N shear, {} px by a slide",
        report.sheared_vs_static_px, report.sliding_vs_static_px
    );
    assert!(report.sheared_vs_static_px >= 5, "a held shear must show");
    assert!(
        report.sliding_vs_static_px > report.sheared_vs_static_px,
        "a slide shifts the dots further than a held shear"
    );
}
