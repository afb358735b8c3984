//! A stick-figure of the hand for recordings: the end-effector (palm) site, the body of
//! every hand joint and the fingertip sites, joined along the kinematic tree. The paper's
//! Fig. 9 overlays the hand at its target a_t and at its actual state x_t; the actual
//! skeleton comes from the live simulation ([`HandSkeleton::points`]), the target one from
//! forward kinematics on a scratch copy of the robot ([`HandSkeleton::target_points`]).

use nalgebra::{Isometry3, Point3, Translation3, Vector3};

use crate::control::Target;
use crate::error::SimError;
use crate::robot_sim::{RobotSim, RobotSimError};
use crate::sim::Sim;

/// One node of the skeleton.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Node {
    Site(usize),
    Body(usize),
}

/// See the module doc.
#[derive(Debug)]
pub struct HandSkeleton {
    nodes: Vec<Node>,
    bones: Vec<[usize; 2]>,
    scratch: RobotSim,
    scratch_nodes: Vec<Node>,
}

fn to_index(v: i32) -> usize {
    usize::try_from(v).unwrap_or(usize::MAX)
}

/// The nodes and bones of `env`'s hand in `env`'s model.
fn layout(env: &RobotSim) -> (Vec<Node>, Vec<[usize; 2]>) {
    let model = env.sim().model();
    let robot = env.robot();
    let mut nodes = vec![Node::Site(robot.ee_site.index())];
    let mut bodies: Vec<usize> = Vec::new();
    for j in &robot.hand.joints {
        let body = to_index(model.jnt_bodyid()[j.index()]);
        if !bodies.contains(&body) {
            bodies.push(body);
        }
    }
    let mut bones = Vec::new();
    for &body in &bodies {
        nodes.push(Node::Body(body));
        let me = nodes.len() - 1;
        // the nearest ancestor that is a node, else the palm
        let mut parent = to_index(model.body_parentid()[body]);
        let mut at = 0;
        while parent != 0 && parent != usize::MAX {
            if let Some(p) = bodies.iter().position(|&b| b == parent) {
                at = p + 1;
                break;
            }
            parent = to_index(model.body_parentid()[parent]);
        }
        bones.push([at, me]);
    }
    for s in &robot.fingertips {
        let body = to_index(model.site_bodyid()[s.index()]);
        nodes.push(Node::Site(s.index()));
        let me = nodes.len() - 1;
        let at = bodies.iter().position(|&b| b == body).map_or(0, |p| p + 1);
        bones.push([at, me]);
    }
    (nodes, bones)
}

fn node_points(sim: &Sim, nodes: &[Node]) -> Vec<Vector3<f64>> {
    let data = sim.data();
    nodes
        .iter()
        .map(|n| match *n {
            Node::Site(s) => Vector3::from(data.site_xpos()[s]),
            Node::Body(b) => Vector3::from(data.xpos()[b]),
        })
        .collect()
}

impl HandSkeleton {
    /// The skeleton of `env`'s hand, with a scratch copy of its robot for the target pose.
    ///
    /// # Errors
    /// [`RobotSimError`] if the robot's model cannot be loaded again.
    pub fn new(env: &RobotSim) -> Result<Self, RobotSimError> {
        let (nodes, bones) = layout(env);
        let scratch = RobotSim::load(env.robot().spec().name)?;
        let (scratch_nodes, scratch_bones) = layout(&scratch);
        debug_assert_eq!(scratch_bones, bones);
        Ok(Self {
            nodes,
            bones,
            scratch,
            scratch_nodes,
        })
    }

    /// Pairs of node indices to draw as lines.
    pub fn bones(&self) -> &[[usize; 2]] {
        &self.bones
    }

    /// The nodes at the simulation's current state, m, world.
    pub fn points(&self, sim: &Sim) -> Vec<Vector3<f64>> {
        node_points(sim, &self.nodes)
    }

    /// The nodes with the hand at `target`'s joints and the end-effector at its pose (the
    /// hand joints clamped to their ranges, as the controller does).
    ///
    /// # Errors
    /// [`SimError`] if the scratch model rejects the joint values.
    pub fn target_points(&mut self, target: &Target) -> Result<Vec<Vector3<f64>>, SimError> {
        let mut target = target.clone();
        target.clip_to(self.scratch.robot());
        let arm = self.scratch.robot().home_arm().to_vec();
        self.scratch.set_joint_positions(&arm, &target.hand_qpos)?;
        let (p0, q0) = self.scratch.robot().ee_pose(self.scratch.sim());
        let scratch_from_ee = Isometry3::from_parts(Translation3::from(p0), q0);
        let world_from_ee =
            Isometry3::from_parts(Translation3::from(target.ee_pos), target.ee_quat);
        let world_from_scratch = world_from_ee * scratch_from_ee.inverse();
        Ok(node_points(self.scratch.sim(), &self.scratch_nodes)
            .into_iter()
            .map(|p| (world_from_scratch * Point3::from(p)).coords)
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_skeleton_of_a_held_pose_is_the_actual_one() {
        for robot in ["ur5e_dg5f", "panda_allegro"] {
            let mut env = RobotSim::load(robot).expect("robot");
            // arm and hand away from home, so the scratch copy has to be moved into place
            let arm: Vec<f64> = env.robot().home_arm().iter().map(|q| q + 0.15).collect();
            let hand: Vec<f64> = env
                .robot()
                .hand
                .range
                .iter()
                .map(|[lo, hi]| 0.6 * lo + 0.4 * hi)
                .collect();
            env.set_joint_positions(&arm, &hand).expect("joints");
            let mut skeleton = HandSkeleton::new(&env).expect("skeleton");
            let actual = skeleton.points(env.sim());
            let fingertips = env.robot().fingertips.len();
            assert!(
                actual.len() > 1 + fingertips,
                "{robot}: {} nodes",
                actual.len()
            );
            assert!(
                skeleton
                    .bones()
                    .iter()
                    .all(|[a, b]| a < b && *b < actual.len())
            );
            let target = Target::hold(env.robot(), env.sim());
            let from_target = skeleton.target_points(&target).expect("fk");
            let worst = actual
                .iter()
                .zip(&from_target)
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max);
            assert!(worst < 1e-6, "{robot}: {worst} m apart");
            // and a different hand target moves the fingertips
            let mut bent = target.clone();
            for (q, [lo, hi]) in bent.hand_qpos.iter_mut().zip(&env.robot().hand.range) {
                *q = 0.2 * lo + 0.8 * hi;
            }
            let moved = skeleton.target_points(&bent).expect("fk");
            assert!((moved[actual.len() - 1] - actual[actual.len() - 1]).norm() > 0.01);
        }
    }
}
