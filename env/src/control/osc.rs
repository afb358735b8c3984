//! The arm's operational-space impedance controller (Khatib 1987; the deoxys/robosuite
//! OSC the paper uses), computed in Rust at every physics step:
//!
//! ```text
//! F      = Λ (K ⊙ e − D ⊙ v),      e = [p* − p ; log(R* Rᵀ)],  v = J q̇,  D = 2ζ√K
//! τ_arm  = Jᵀ F + Nᵀ M_arm (k_n (q_home − q) − d_n q̇) + qfrc_bias
//! Λ      = (J M⁻¹ Jᵀ)⁻¹,           N = I − J̄ J,  J̄ = M⁻¹ Jᵀ Λ
//! ```
//!
//! `M⁻¹` is applied with MuJoCo's own factorisation of the full inertia matrix
//! (`mj_solveM`), so the hand's inertia is part of the arm's task-space inertia. The
//! bias term `qfrc_bias` compensates gravity and Coriolis/centrifugal forces of the whole
//! tree, hand included. It must run between `mj_step1` and `mj_step2`.

use mujoco_rs::mujoco_c::{mj_jacSite, mj_mulM, mj_solveM, mjData, mjModel};
use nalgebra::{Matrix6, UnitQuaternion, Vector3, Vector6};

use crate::control::config::ArmGains;
use crate::robot::Robot;
use crate::rotation::rotation_error;
use crate::sim::Sim;

/// Scratch buffers for the OSC, sized for one model (no allocation per step).
#[derive(Debug, Clone)]
pub(crate) struct OscScratch {
    /// [jacp; jacr], 6 × nv, row-major.
    jac: Vec<f64>,
    /// M⁻¹ Jᵀ stored as 6 rows of length nv.
    minv_jt: Vec<f64>,
    /// Full-length vectors for `mj_mulM`.
    vec_nv: Vec<f64>,
    res_nv: Vec<f64>,
}

impl OscScratch {
    pub(crate) fn new(nv: usize) -> Self {
        Self {
            jac: vec![0.0; 6 * nv],
            minv_jt: vec![0.0; 6 * nv],
            vec_nv: vec![0.0; nv],
            res_nv: vec![0.0; nv],
        }
    }
}

/// A pose setpoint for the end-effector.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PoseSetpoint<'a> {
    pub pos: &'a Vector3<f64>,
    pub quat: &'a UnitQuaternion<f64>,
}

/// Computes the arm torques (one per arm joint, before clipping) into `tau`.
pub(crate) fn arm_torques(
    robot: &Robot,
    sim: &mut Sim,
    gains: &ArmGains,
    setpoint: PoseSetpoint<'_>,
    scratch: &mut OscScratch,
    tau: &mut [f64],
) {
    let nv = sim.model().ffi().nv as usize;
    let site = robot.ee_site.index() as i32;
    {
        let (jacp, jacr) = scratch.jac.split_at_mut(3 * nv);
        let m: *const mjModel = sim.model().ffi();
        // SAFETY: the buffers hold 3·nv (jacp, jacr) and 6·nv (solveM) values, the site id
        // was resolved in this model, and step1 has computed the kinematics and the
        // factorised inertia that these functions read. The model outlives both calls.
        unsafe {
            let d: *mut mjData = sim.data_mut().ffi_mut();
            mj_jacSite(m, d, jacp.as_mut_ptr(), jacr.as_mut_ptr(), site);
            mj_solveM(m, d, scratch.minv_jt.as_mut_ptr(), scratch.jac.as_ptr(), 6);
        }
    }
    let jac = |i: usize, k: usize| scratch.jac[i * nv + k];
    let minv_jt = |i: usize, k: usize| scratch.minv_jt[i * nv + k];
    let a = Matrix6::from_fn(|i, j| (0..nv).map(|k| jac(i, k) * minv_jt(j, k)).sum::<f64>());
    let lambda = a
        .try_inverse()
        .unwrap_or_else(|| a.pseudo_inverse(1e-8).unwrap_or_else(|_| Matrix6::zeros()));

    let data = sim.data();
    let qvel = data.qvel();
    let v = Vector6::from_fn(|i, _| (0..nv).map(|k| jac(i, k) * qvel[k]).sum::<f64>());
    let (pos, quat) = robot.ee_pose(sim);
    let e_pos = setpoint.pos - pos;
    let e_rot = rotation_error(setpoint.quat, &quat);
    let (kp, kd) = stiffness_and_damping(gains);
    let err = Vector6::new(e_pos.x, e_pos.y, e_pos.z, e_rot.x, e_rot.y, e_rot.z);
    let force = lambda * (kp.component_mul(&err) - kd.component_mul(&v));

    let arm = &robot.arm;
    let bias = data.qfrc_bias();
    let qpos = data.qpos();
    for (a, tau_a) in tau.iter_mut().enumerate() {
        let dof = arm.dof_adr[a];
        *tau_a = (0..6).map(|i| jac(i, dof) * force[i]).sum::<f64>() + bias[dof];
    }

    // Null-space posture: Nᵀ M_arm (k_n (q_home − q) − d_n q̇).
    if gains.kp_null > 0.0 {
        let kd_null = 2.0 * gains.null_damping_ratio * gains.kp_null.sqrt();
        scratch.vec_nv.fill(0.0);
        for (a, &dof) in arm.dof_adr.iter().enumerate() {
            let q = qpos[arm.qpos_adr[a]];
            scratch.vec_nv[dof] = gains.kp_null * (robot.home_arm()[a] - q) - kd_null * qvel[dof];
        }
        // SAFETY: both buffers hold nv values; the inertia was computed by step1.
        unsafe {
            mj_mulM(
                sim.model().ffi(),
                sim.data().ffi(),
                scratch.res_nv.as_mut_ptr(),
                scratch.vec_nv.as_ptr(),
            )
        };
        let n = arm.len();
        // J̄ᵀ (6 × n) = Λ J M⁻¹ restricted to arm dofs; N = I − J̄ J, so Nᵀ y = y − Jᵀ (J̄ᵀ y).
        let jbar_t_y = {
            let minv_y = Vector6::from_fn(|j, _| {
                (0..n)
                    .map(|b| minv_jt(j, arm.dof_adr[b]) * scratch.res_nv[arm.dof_adr[b]])
                    .sum::<f64>()
            });
            lambda * minv_y
        };
        for (a, tau_a) in tau.iter_mut().enumerate() {
            let dof = arm.dof_adr[a];
            let jt = (0..6).map(|i| jac(i, dof) * jbar_t_y[i]).sum::<f64>();
            *tau_a += scratch.res_nv[dof] - jt;
        }
    }
}

/// Per-axis stiffness K and damping D = 2ζ√K of the task-space impedance.
fn stiffness_and_damping(gains: &ArmGains) -> (Vector6<f64>, Vector6<f64>) {
    let k = Vector6::new(
        gains.kp_pos[0],
        gains.kp_pos[1],
        gains.kp_pos[2],
        gains.kp_rot[0],
        gains.kp_rot[1],
        gains.kp_rot[2],
    );
    let d = k.map(|ki| 2.0 * gains.damping_ratio * ki.sqrt());
    (k, d)
}
