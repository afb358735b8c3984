//! Contact accounting: where the force of the robot's contacts went in the last tactile
//! frame, so that a dataset says how much of the touching its tactile stream saw.
//!
//! Every contact between a robot geom and anything else (the object, the table, a flex)
//! is counted once, as the magnitude of its force `|f|` (MuJoCo's `mj_contactForce`), in
//! exactly one column:
//!
//! - **Taxel array** ([`TAXEL_ACCOUNT`]): `sensed_n`, on the skin by the coverage rule of
//!   [`super::spread`] (the force the taxels carry: a region's taxels sum to it);
//!   `unsensed_n`, on a sensorised geom but off its skin (the back or the side of a
//!   finger); `bare_n`, on a robot geom with no skin at all (knuckle housings, the wrist,
//!   the arm). These are [`super::TactileDiagnostics`]'s three sums.
//! - **Digit360** ([`DIGIT360_ACCOUNT`]): one column per dome (its gel geom), in
//!   [`super::DIGIT360_FINGERS`] order, then `rest_n`, every other robot geom.
//!
//! So the columns of a step sum to the robot's whole contact force at that step, and the
//! sensed share of a dataset is `Σ sensed / Σ all` (the domes' share for the Digit360;
//! [`is_sensing`] names those columns). A contact between two robot geoms counts on each
//! sensorised side for the taxel array (each skin feels it) and not at all for the
//! Digit360 hand.

use crate::spaces::Layout;

/// The taxel array's columns, N.
pub const TAXEL_ACCOUNT: [&str; 3] = ["sensed_n", "unsensed_n", "bare_n"];

/// The Digit360 hand's columns, N: the four domes, then the rest of the robot.
pub const DIGIT360_ACCOUNT: [&str; 5] = [
    "index_dome_n",
    "middle_dome_n",
    "ring_dome_n",
    "thumb_dome_n",
    "rest_n",
];

/// Whether column `name` is force the tactile sensor felt (`sensed_n`, or a dome's): a
/// dataset reader finds the sensed share from its layout's names alone.
pub fn is_sensing(name: &str) -> bool {
    name == TAXEL_ACCOUNT[0] || name.ends_with("_dome_n")
}

/// The account's columns for a robot's tactile kind.
pub fn layout_for(kind: crate::robot::TactileKind) -> Layout {
    match kind {
        crate::robot::TactileKind::TaxelArray => account_layout(&TAXEL_ACCOUNT),
        crate::robot::TactileKind::Digit360 => account_layout(&DIGIT360_ACCOUNT),
    }
}

/// A layout of one-wide fields named `names`.
pub fn account_layout(names: &'static [&'static str]) -> Layout {
    let fields: Vec<(&'static str, usize)> = names.iter().map(|&n| (n, 1)).collect();
    Layout::new(&fields)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sensing_columns_are_the_skin_and_the_domes() {
        let sensing = |names: &[&str]| names.iter().filter(|n| is_sensing(n)).count();
        assert_eq!(sensing(&TAXEL_ACCOUNT), 1);
        assert_eq!(sensing(&DIGIT360_ACCOUNT), 4);
        assert!(!is_sensing("rest_n") && !is_sensing("unsensed_n"));
        assert_eq!(account_layout(&DIGIT360_ACCOUNT).dim(), 5);
    }
}
