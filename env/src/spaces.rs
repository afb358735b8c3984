//! Named-slice layouts of the state x_t and the controller target a_t, so that no code
//! hard-codes offsets.
//!
//! - State x_t = [ee_pos (3, m, world), ee_quat (4, wxyz, sign-canonical), hand_qpos (n_h, rad)]:
//!   27 for UR5e + DG-5F, 23 for Panda + Allegro.
//! - Target a_t = [ee_pos (3, m, world), ee_rot6d (6, see [`crate::rotation`]), hand_qpos (n_h, rad)]:
//!   29 and 25.

use std::ops::Range;

use serde::Serialize;

/// One named field of a [`Layout`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Field {
    /// The field's name, e.g. `ee_pos`.
    pub name: &'static str,
    /// Its slice of the flat vector.
    pub range: Range<usize>,
}

/// A flat vector split into consecutive named fields.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Layout {
    fields: Vec<Field>,
}

/// Field names of the state and target layouts.
pub mod names {
    /// End-effector position, metres, world frame.
    pub const EE_POS: &str = "ee_pos";
    /// End-effector orientation, unit quaternion wxyz, sign-canonical.
    pub const EE_QUAT: &str = "ee_quat";
    /// End-effector orientation, rot6D.
    pub const EE_ROT6D: &str = "ee_rot6d";
    /// Hand joint positions (state) or targets (action), radians.
    pub const HAND_QPOS: &str = "hand_qpos";
}

impl Layout {
    /// Builds a layout from `(name, length)` pairs, in order.
    pub fn new(fields: &[(&'static str, usize)]) -> Self {
        let mut start = 0;
        let fields = fields
            .iter()
            .map(|&(name, len)| {
                let field = Field {
                    name,
                    range: start..start + len,
                };
                start += len;
                field
            })
            .collect();
        Self { fields }
    }

    /// The state layout for a hand with `hand_joints` joints.
    pub fn state(hand_joints: usize) -> Self {
        Self::new(&[
            (names::EE_POS, 3),
            (names::EE_QUAT, 4),
            (names::HAND_QPOS, hand_joints),
        ])
    }

    /// The controller-target (action) layout for a hand with `hand_joints` joints.
    pub fn target(hand_joints: usize) -> Self {
        Self::new(&[
            (names::EE_POS, 3),
            (names::EE_ROT6D, 6),
            (names::HAND_QPOS, hand_joints),
        ])
    }

    /// Total length of the flat vector.
    pub fn dim(&self) -> usize {
        self.fields.last().map_or(0, |f| f.range.end)
    }

    /// The fields, in order.
    pub fn fields(&self) -> &[Field] {
        &self.fields
    }

    /// The slice of field `name`, if the layout has it.
    pub fn range(&self, name: &str) -> Option<Range<usize>> {
        self.fields
            .iter()
            .find(|f| f.name == name)
            .map(|f| f.range.clone())
    }

    /// The slice of field `name`, or an empty range at the end for a field the layout does
    /// not have (so indexing with it selects nothing instead of panicking).
    pub fn slice_of(&self, name: &str) -> Range<usize> {
        let end = self.dim();
        self.range(name).unwrap_or(end..end)
    }

    /// The field that owns flat index `index`.
    pub fn field_of(&self, index: usize) -> Option<&Field> {
        self.fields.iter().find(|f| f.range.contains(&index))
    }
}

/// A state vector x_t read through its layout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateView<'a> {
    /// End-effector position, m, world.
    pub ee_pos: [f64; 3],
    /// End-effector orientation, wxyz.
    pub ee_quat_wxyz: [f64; 4],
    /// Hand joints, rad.
    pub hand_qpos: &'a [f64],
}

/// A controller target a_t read through its layout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetView<'a> {
    /// End-effector position, m, world.
    pub ee_pos: [f64; 3],
    /// End-effector orientation, rot6D (first two columns of world_from_ee).
    pub ee_rot6d: [f64; 6],
    /// Hand joint targets, rad.
    pub hand_qpos: &'a [f64],
}

fn fixed<const N: usize>(v: &[f64], range: Range<usize>) -> Option<[f64; N]> {
    v.get(range)?.try_into().ok()
}

impl Layout {
    /// `x` read as a state of this layout; `None` if it is not one (wrong length or fields).
    pub fn state_view<'a>(&self, x: &'a [f64]) -> Option<StateView<'a>> {
        if x.len() != self.dim() {
            return None;
        }
        Some(StateView {
            ee_pos: fixed(x, self.range(names::EE_POS)?)?,
            ee_quat_wxyz: fixed(x, self.range(names::EE_QUAT)?)?,
            hand_qpos: x.get(self.range(names::HAND_QPOS)?)?,
        })
    }

    /// `a` read as a target of this layout; `None` if it is not one.
    pub fn target_view<'a>(&self, a: &'a [f64]) -> Option<TargetView<'a>> {
        if a.len() != self.dim() {
            return None;
        }
        Some(TargetView {
            ee_pos: fixed(a, self.range(names::EE_POS)?)?,
            ee_rot6d: fixed(a, self.range(names::EE_ROT6D)?)?,
            hand_qpos: a.get(self.range(names::HAND_QPOS)?)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_have_the_paper_dimensions() {
        assert_eq!(Layout::state(20).dim(), 27);
        assert_eq!(Layout::target(20).dim(), 29);
        assert_eq!(Layout::state(16).dim(), 23);
        assert_eq!(Layout::target(16).dim(), 25);
        let target = Layout::target(16);
        assert_eq!(target.range(names::EE_ROT6D), Some(3..9));
        assert_eq!(target.range(names::HAND_QPOS), Some(9..25));
        assert_eq!(target.field_of(8).map(|f| f.name), Some(names::EE_ROT6D));
        assert_eq!(target.range("gripper"), None);
        assert_eq!(target.slice_of("gripper"), 25..25);
        assert_eq!(Layout::state(20).slice_of(names::EE_QUAT), 3..7);
        let x: Vec<f64> = (0..23).map(f64::from).collect();
        let v = Layout::state(16).state_view(&x).expect("a state");
        assert_eq!(
            (v.ee_pos[2], v.ee_quat_wxyz[0], v.hand_qpos[0]),
            (2.0, 3.0, 7.0)
        );
        assert!(Layout::state(16).state_view(&x[1..]).is_none());
        assert!(Layout::state(16).target_view(&x).is_none(), "23 is not 25");
        let a: Vec<f64> = (0..25).map(f64::from).collect();
        let t = Layout::target(16).target_view(&a).expect("a target");
        assert_eq!((t.ee_rot6d[5], t.hand_qpos.len()), (8.0, 16));
    }
}
