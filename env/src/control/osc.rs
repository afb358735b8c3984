//! The arm's task-space controller, computed in Rust at every physics step. Two laws
//! ([`ArmLaw`]) share everything but the task-space force F:
//!
//! ```text
//! impedance (default):  F = K ⊙ e + D (v* − v),   D = ζ (Λ^½ K^½ + K^½ Λ^½)
//! osc (deoxys):         F = Λ (K ⊙ e − 2ζ√K ⊙ v)
//! e = [p* − p ; log(R* Rᵀ)],  v = J q̇,  v* = the setpoint's velocity (linear interpolation)
//! τ_arm = Jᵀ F + Nᵀ M_arm (k_n (q_home − q) − d_n q̇) + qfrc_bias (+ B q̇ under impedance)
//! Λ = (J M⁻¹ Jᵀ)⁻¹,  N = I − J̄ J,  J̄ = M⁻¹ Jᵀ Λ
//! ```
//!
//! Under `impedance`, K is a stiffness in N/m and N·m/rad: at rest, an external wrench f
//! at the end-effector site is balanced by K e alone (the dynamically consistent null-space
//! term has no task-space component), so the deflection is f / K, the same on every axis
//! and at every pose; the damping uses the setpoint's velocity, so a move at constant
//! speed is tracked without the lag a pure spring–damper would need. The damping matrix
//! is the factorisation design of Albu-Schäffer et al. (2003), critically damped (ζ = 1)
//! along each eigen-direction of Λ; the arm joints' viscous damping B (`dof_damping`, 5 and
//! 2 N·m·s/rad on the UR5e) is cancelled, otherwise it would make the arm overdamped and
//! add a speed-proportional lag. Under `osc`, the apparent stiffness is Λ K, which
//! varies with the pose and couples the axes.
//!
//! `M⁻¹` is applied with MuJoCo's own factorisation of the full inertia matrix
//! (`mj_solveM`), so the hand's inertia is part of the arm's task-space inertia. The
//! bias term `qfrc_bias` compensates gravity and Coriolis/centrifugal forces of the whole
//! tree, hand included. It must run between `mj_step1` and `mj_step2`.

use mujoco_rs::mujoco_c::{mj_jacSite, mj_mulM, mj_solveM, mjData, mjModel};
use nalgebra::{Matrix6, SymmetricEigen, UnitQuaternion, Vector3, Vector6};

use crate::control::config::{ArmGains, ArmLaw};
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
    /// The setpoint's velocity, [linear ; angular] in the world frame.
    pub vel: Vector6<f64>,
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
    let err = Vector6::new(e_pos.x, e_pos.y, e_pos.z, e_rot.x, e_rot.y, e_rot.z);
    let force = task_force(gains, &lambda, &err, &(setpoint.vel - v), &v);

    let arm = &robot.arm;
    let bias = data.qfrc_bias();
    let qpos = data.qpos();
    // The impedance law also cancels the arm joints' viscous damping (a known model term
    // like gravity), so that the Cartesian damping D is the only damping of the arm.
    let passive = sim.model().dof_damping();
    let cancel_damping = f64::from(u8::from(gains.law == ArmLaw::Impedance));
    for (a, tau_a) in tau.iter_mut().enumerate() {
        let dof = arm.dof_adr[a];
        *tau_a = (0..6).map(|i| jac(i, dof) * force[i]).sum::<f64>()
            + bias[dof]
            + cancel_damping * passive[dof] * qvel[dof];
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

/// The task-space force F of the configured law (see the module doc); `de` is the error
/// velocity v* − v, `v` the end-effector velocity.
fn task_force(
    gains: &ArmGains,
    lambda: &Matrix6<f64>,
    err: &Vector6<f64>,
    de: &Vector6<f64>,
    v: &Vector6<f64>,
) -> Vector6<f64> {
    let zeta = gains.damping_ratio;
    match gains.law {
        ArmLaw::Impedance => {
            let k = stacked(&gains.stiffness_n_per_m, &gains.stiffness_nm_per_rad);
            let k_half = Matrix6::from_diagonal(&k.map(f64::sqrt));
            let lambda_half = symmetric_sqrt(lambda);
            let damping = (lambda_half * k_half + k_half * lambda_half) * zeta;
            k.component_mul(err) + damping * de
        }
        ArmLaw::Osc => {
            let k = stacked(&gains.osc_kp_pos_per_s2, &gains.osc_kp_rot_per_s2);
            let d = k.map(|ki| 2.0 * zeta * ki.sqrt());
            lambda * (k.component_mul(err) - d.component_mul(v))
        }
    }
}

/// [translational ; rotational] gains as one 6-vector.
fn stacked(pos: &[f64; 3], rot: &[f64; 3]) -> Vector6<f64> {
    Vector6::new(pos[0], pos[1], pos[2], rot[0], rot[1], rot[2])
}

/// The symmetric positive semi-definite square root of a symmetric matrix (negative
/// eigenvalues from round-off are clamped to zero).
fn symmetric_sqrt(m: &Matrix6<f64>) -> Matrix6<f64> {
    let sym = (m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let root = eig.eigenvalues.map(|l| l.max(0.0).sqrt());
    eig.eigenvectors * Matrix6::from_diagonal(&root) * eig.eigenvectors.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_symmetric_square_root_squares_back() {
        let a = Matrix6::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 * 0.1);
        let spd = a * a.transpose() + Matrix6::identity() * 0.5;
        let root = symmetric_sqrt(&spd);
        assert!((root * root - spd).norm() < 1e-9, "{root}");
        assert!((root - root.transpose()).norm() < 1e-12);
    }
}
