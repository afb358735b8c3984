//! Kinematics helpers for the scripted demonstrators: forward kinematics and
//! damped-least-squares (DLS) inverse kinematics for the arm pose and for fingertip
//! positions, using MuJoCo's site Jacobians on a private scratch copy of the model (the
//! simulation itself is never touched).
//!
//! Each DLS iteration solves `Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`, caps the step's largest
//! entry at `max_step_rad`, and clamps `q` into the joint ranges.

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

use crate::error::SimError;
use crate::ids::SiteId;
use crate::robot::{JointGroup, Robot};
use crate::rotation::rotation_error;
use crate::sim::Sim;

/// DLS settings.
#[derive(Debug, Clone, PartialEq)]
pub struct IkConfig {
    /// Damping λ (m or rad).
    pub damping: f64,
    /// Iteration cap.
    pub max_iters: usize,
    /// Position tolerance, m.
    pub tol_pos_m: f64,
    /// Orientation tolerance, rad.
    pub tol_rot_rad: f64,
    /// Largest joint change per iteration, rad.
    pub max_step_rad: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            damping: 0.02,
            max_iters: 300,
            tol_pos_m: 1e-4,
            tol_rot_rad: 1e-3,
            max_step_rad: 0.2,
        }
    }
}

/// The result of an IK solve (the best iterate, converged or not).
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint positions of the solved group (arm or hand), rad.
    pub q: Vec<f64>,
    /// Remaining position error (largest over the targets), m.
    pub pos_err_m: f64,
    /// Remaining orientation error, rad (0 for position-only solves).
    pub rot_err_rad: f64,
    /// Iterations used.
    pub iterations: usize,
    /// Whether both tolerances were met.
    pub converged: bool,
}

/// Forward and inverse kinematics of one robot on a scratch copy of its model.
#[derive(Debug)]
pub struct Kinematics {
    scratch: Sim,
    robot: Robot,
}

impl Kinematics {
    /// A scratch copy of `sim`'s model, at `sim`'s current configuration.
    ///
    /// # Errors
    /// [`SimError::AllocationFailed`] if MuJoCo cannot allocate the scratch data.
    pub fn new(sim: &Sim, robot: &Robot) -> Result<Self, SimError> {
        let mut scratch = Sim::from_model(
            sim.model().clone(),
            format!("{} (kinematics scratch)", sim.source_name()),
        )?;
        scratch
            .data_mut()
            .qpos_mut()
            .copy_from_slice(sim.data().qpos());
        Ok(Self {
            scratch,
            robot: robot.clone(),
        })
    }

    /// Sets the arm and hand joints and runs forward kinematics.
    pub fn set_joints(&mut self, arm_q: &[f64], hand_q: &[f64]) {
        let data = self.scratch.data_mut();
        let groups = [(&self.robot.arm, arm_q), (&self.robot.hand, hand_q)];
        for (group, q) in groups {
            for (&adr, &v) in group.qpos_adr.iter().zip(q) {
                data.qpos_mut()[adr] = v;
            }
        }
        data.kinematics();
        data.com_pos();
    }

    /// End-effector pose at a configuration.
    pub fn ee_pose(
        &mut self,
        arm_q: &[f64],
        hand_q: &[f64],
    ) -> (Vector3<f64>, UnitQuaternion<f64>) {
        self.set_joints(arm_q, hand_q);
        self.robot.ee_pose(&self.scratch)
    }

    /// Fingertip positions (world) at a configuration.
    pub fn fingertip_pos(&mut self, arm_q: &[f64], hand_q: &[f64]) -> Vec<Vector3<f64>> {
        self.set_joints(arm_q, hand_q);
        self.robot.fingertip_pos(&self.scratch)
    }

    /// Arm joints that put the end-effector at `pos`/`quat`, starting from `arm_q0`.
    pub fn solve_arm_pose(
        &mut self,
        arm_q0: &[f64],
        hand_q: &[f64],
        pos: &Vector3<f64>,
        quat: &UnitQuaternion<f64>,
        config: &IkConfig,
    ) -> IkSolution {
        let mut q = arm_q0.to_vec();
        let site = self.robot.ee_site;
        let group = self.robot.arm.clone();
        let mut best = None;
        for iteration in 0..=config.max_iters {
            self.set_joints(&q, hand_q);
            let (p, r) = self.robot.ee_pose(&self.scratch);
            let e_pos = pos - p;
            let e_rot = rotation_error(quat, &r);
            let (pos_err_m, rot_err_rad) = (e_pos.norm(), e_rot.norm());
            let converged = pos_err_m <= config.tol_pos_m && rot_err_rad <= config.tol_rot_rad;
            let score = pos_err_m + 0.1 * rot_err_rad;
            if best
                .as_ref()
                .is_none_or(|(s, _): &(f64, IkSolution)| score < *s)
            {
                best = Some((
                    score,
                    IkSolution {
                        q: q.clone(),
                        pos_err_m,
                        rot_err_rad,
                        iterations: iteration,
                        converged,
                    },
                ));
            }
            if converged || iteration == config.max_iters {
                break;
            }
            let jac = self.site_jacobian(site, &group, true);
            let err = DVector::from_iterator(6, e_pos.iter().chain(e_rot.iter()).copied());
            step_dls(&jac, &err, config, &group, &mut q);
        }
        best.map(|(_, s)| s).unwrap_or_else(|| IkSolution {
            q,
            pos_err_m: f64::INFINITY,
            rot_err_rad: f64::INFINITY,
            iterations: 0,
            converged: false,
        })
    }

    /// Hand joints that put fingertip `i` at `targets[i]` (world) for every `Some`
    /// target, with the arm fixed at `arm_q`; fingers without a target keep `hand_q0`.
    pub fn solve_fingertips(
        &mut self,
        arm_q: &[f64],
        hand_q0: &[f64],
        targets: &[Option<Vector3<f64>>],
        config: &IkConfig,
    ) -> IkSolution {
        let mut q = hand_q0.to_vec();
        let group = self.robot.hand.clone();
        let active: Vec<(SiteId, Vector3<f64>)> = self
            .robot
            .fingertips
            .iter()
            .zip(targets)
            .filter_map(|(&s, t)| t.map(|t| (s, t)))
            .collect();
        let mut best: Option<IkSolution> = None;
        for iteration in 0..=config.max_iters {
            self.set_joints(arm_q, &q);
            let xpos = self.scratch.data().site_xpos();
            let errs: Vec<Vector3<f64>> = active
                .iter()
                .map(|(s, t)| t - Vector3::from(xpos[s.index()]))
                .collect();
            let pos_err_m = errs.iter().map(|e| e.norm()).fold(0.0, f64::max);
            let converged = pos_err_m <= config.tol_pos_m;
            if best.as_ref().is_none_or(|b| pos_err_m < b.pos_err_m) {
                best = Some(IkSolution {
                    q: q.clone(),
                    pos_err_m,
                    rot_err_rad: 0.0,
                    iterations: iteration,
                    converged,
                });
            }
            if converged || iteration == config.max_iters || active.is_empty() {
                break;
            }
            let rows: Vec<DMatrix<f64>> = active
                .iter()
                .map(|(s, _)| self.site_jacobian(*s, &group, false))
                .collect();
            let jac = DMatrix::from_fn(3 * rows.len(), group.len(), |r, c| rows[r / 3][(r % 3, c)]);
            let err =
                DVector::from_iterator(3 * errs.len(), errs.iter().flat_map(|e| e.iter().copied()));
            step_dls(&jac, &err, config, &group, &mut q);
        }
        best.unwrap_or(IkSolution {
            q,
            pos_err_m: 0.0,
            rot_err_rad: 0.0,
            iterations: 0,
            converged: true,
        })
    }

    /// The site Jacobian restricted to `group`'s dofs: 3 × n (position) or 6 × n (with rotation).
    fn site_jacobian(&self, site: SiteId, group: &JointGroup, with_rotation: bool) -> DMatrix<f64> {
        let nv = self.scratch.model().ffi().nv as usize;
        let (jacp, jacr) = self
            .scratch
            .data()
            .jac_site(true, with_rotation, site.index());
        let rows = if with_rotation { 6 } else { 3 };
        DMatrix::from_fn(rows, group.len(), |r, c| {
            let dof = group.dof_adr[c];
            if r < 3 {
                jacp[r * nv + dof]
            } else {
                jacr[(r - 3) * nv + dof]
            }
        })
    }
}

/// One damped-least-squares step, capped and clamped into the joint ranges.
fn step_dls(
    jac: &DMatrix<f64>,
    err: &DVector<f64>,
    config: &IkConfig,
    group: &JointGroup,
    q: &mut [f64],
) {
    let m = jac.nrows();
    let jjt = jac * jac.transpose() + DMatrix::identity(m, m) * config.damping.powi(2);
    let Some(solved) = jjt.cholesky().map(|c| c.solve(err)) else {
        return;
    };
    let mut dq = jac.transpose() * solved;
    let largest = dq.amax();
    if largest > config.max_step_rad {
        dq *= config.max_step_rad / largest;
    }
    for (i, qi) in q.iter_mut().enumerate() {
        let [lo, hi] = group.range[i];
        *qi = (*qi + dq[i]).clamp(lo, hi);
    }
}
