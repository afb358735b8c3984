//! Contact accounting: where the force of the robot's contacts went in the last tactile
//! frame, so that a dataset says how much of the touching its tactile stream saw.
//!
//! Every contact between a robot geom and anything else (the object, the table, a flex)
//! is counted once, as the magnitude of its force `|f|` (MuJoCo's `mj_contactForce`), in
//! exactly one column. First by what the robot touched:
//!
//! - **the surroundings** ([`SURROUNDINGS`], `surroundings_n`): a geom of the world body or
//!   of a body welded to it that is not a mocap body ([`is_surroundings_geom`]: the table,
//!   the floor), whichever robot geom touched it, sensed or not;
//! - **an object**: everything else, every body with a degree of freedom or posed as a
//!   mocap body (the box, the egg's fragments, the dish, the fixed jar) and every flex (the
//!   sponge). Its force goes to the sensor's columns:
//!   - **taxel array** ([`TAXEL_ACCOUNT`]): `sensed_n`, on the skin by the coverage rule of
//!     [`super::spread`] (the force the taxels carry: a region's taxels sum to it);
//!     `unsensed_n`, on a sensorised geom but off its skin (the back or the side of a
//!     finger); `bare_n`, on a robot geom with no skin at all (knuckle housings, the wrist,
//!     the arm). These are [`super::TactileDiagnostics`]'s sums;
//!   - **Digit360** ([`DIGIT360_ACCOUNT`]): one column per dome (its gel geom), in
//!     [`super::DIGIT360_FINGERS`] order, then `rest_n`, every other robot geom.
//!
//! So the columns of a step sum to the robot's whole contact force at that step; the
//! sensed share of a dataset is `Σ sensed / Σ object columns`, the share of the
//! hand–object force the sensor felt ([`is_sensing`] and [`is_surroundings`] name those
//! columns). The taxels still feel a fingertip on the table; the account files that force
//! under the surroundings. A contact between two robot geoms counts on each sensorised side
//! for the taxel array (each skin feels it) and not at all for the Digit360 hand.

use crate::sim::Sim;
use crate::spaces::Layout;

/// The column of every robot contact with the static surroundings, N.
pub const SURROUNDINGS: &str = "surroundings_n";

/// The taxel array's columns, N: the hand–object force on the skin, off it and on bare
/// geoms, then the surroundings'.
pub const TAXEL_ACCOUNT: [&str; 4] = ["sensed_n", "unsensed_n", "bare_n", SURROUNDINGS];

/// The index of each column of [`TAXEL_ACCOUNT`].
pub mod taxel_column {
    /// `sensed_n`.
    pub const SENSED: usize = 0;
    /// `unsensed_n`.
    pub const UNSENSED: usize = 1;
    /// `bare_n`.
    pub const BARE: usize = 2;
    /// `surroundings_n`.
    pub const SURROUNDINGS: usize = 3;
}

/// The Digit360 hand's columns, N: the four domes, then the rest of the robot (against
/// objects), then the surroundings'.
pub const DIGIT360_ACCOUNT: [&str; 6] = [
    "index_dome_n",
    "middle_dome_n",
    "ring_dome_n",
    "thumb_dome_n",
    "rest_n",
    SURROUNDINGS,
];

/// Whether column `name` is force the tactile sensor felt (`sensed_n`, or a dome's): a
/// dataset reader finds the sensed share from its layout's names alone.
pub fn is_sensing(name: &str) -> bool {
    name == TAXEL_ACCOUNT[0] || name.ends_with("_dome_n")
}

/// Whether column `name` is the surroundings' (left out of the hand–object force).
pub fn is_surroundings(name: &str) -> bool {
    name == SURROUNDINGS
}

/// Whether geom `g` is part of the static surroundings: a geom of the world body, or of a
/// body welded to it that is not a mocap body. Every other geom, and every flex, belongs to
/// an object.
pub fn is_surroundings_geom(sim: &Sim, g: usize) -> bool {
    let model = sim.model();
    let Some(&body) = model.geom_bodyid().get(g) else {
        return false;
    };
    let body = body as usize;
    body == 0 || (model.body_weldid()[body] == 0 && model.body_mocapid()[body] < 0)
}

/// The account's columns for a robot's tactile kind.
pub fn layout_for(kind: crate::robot::TactileKind) -> Layout {
    match kind {
        crate::robot::TactileKind::TaxelArray => account_layout(&TAXEL_ACCOUNT),
        crate::robot::TactileKind::Digit360 => account_layout(&DIGIT360_ACCOUNT),
    }
}

/// What a robot geom touched in a contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Touched {
    /// A geom (of an object, of the surroundings).
    Geom(usize),
    /// A flex (the sponge).
    Flex(usize),
}

/// One robot contact of the frame last observed, with the account's column it went to:
/// summed by column over a frame's contacts these give the account itself (tested on every
/// step of a demo of each robot, `tasks/tests/contact_account.rs`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccountedContact {
    /// Index into `mjData.contact`.
    pub contact: usize,
    /// The robot's geom.
    pub robot_geom: usize,
    /// What it touched.
    pub touched: Touched,
    /// The column, an index into the sensor's account layout.
    pub column: usize,
    /// The force's magnitude `|f|`, N.
    pub force_n: f64,
}

/// The robot side of MuJoCo contact `c`, and what it touched: `None` unless exactly one
/// side is a robot geom (`is_robot`).
pub fn robot_side(
    geom: [i32; 2],
    flex: [i32; 2],
    is_robot: impl Fn(usize) -> bool,
) -> Option<(usize, Touched)> {
    let robot = |s: usize| usize::try_from(geom[s]).ok().filter(|&g| is_robot(g));
    let other = |s: usize| {
        usize::try_from(geom[s])
            .ok()
            .map(Touched::Geom)
            .or_else(|| usize::try_from(flex[s]).ok().map(Touched::Flex))
    };
    match (robot(0), robot(1)) {
        (Some(g), None) => Some((g, other(1)?)),
        (None, Some(g)) => Some((g, other(0)?)),
        _ => None,
    }
}

/// Whether `touched` is part of the static surroundings ([`is_surroundings_geom`]; a flex
/// never is).
pub fn is_surroundings_touched(sim: &Sim, touched: Touched) -> bool {
    matches!(touched, Touched::Geom(g) if is_surroundings_geom(sim, g))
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
        assert!(!is_sensing(SURROUNDINGS) && is_surroundings(SURROUNDINGS));
        assert_eq!(account_layout(&DIGIT360_ACCOUNT).dim(), 6);
        assert_eq!(account_layout(&TAXEL_ACCOUNT).dim(), 4);
        assert_eq!(TAXEL_ACCOUNT[taxel_column::SENSED], "sensed_n");
        assert_eq!(TAXEL_ACCOUNT[taxel_column::UNSENSED], "unsensed_n");
        assert_eq!(TAXEL_ACCOUNT[taxel_column::BARE], "bare_n");
        assert_eq!(TAXEL_ACCOUNT[taxel_column::SURROUNDINGS], SURROUNDINGS);
    }
}
