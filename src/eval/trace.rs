//! The trace of a recorded episode: everything a recording shows, gathered by the rollout
//! (which knows no rerun) and logged afterwards by `crate::viz_eval`.

use cgp_env::observation::{CameraConfig, Tactile};
use cgp_policy::policy::Plan;

/// A point or vector in world coordinates, f32 (what a viewer draws).
pub type P3 = [f32; 3];

/// One observed policy step.
#[derive(Debug, Clone)]
pub struct TraceStep {
    /// Policy step t of the observation.
    pub step: usize,
    /// Simulated time since the episode started, s.
    pub time_secs: f64,
    /// Both camera images, `N_i × H × W × 3`.
    pub images: Vec<u8>,
    /// Their size.
    pub camera: CameraConfig,
    /// u_t as observed.
    pub tactile: Tactile,
    /// Taxel arrays: per taxel its world position, normal and tangents (`[p, n, t1, t2]`),
    /// so that observed and predicted forces can be drawn on the hand as it was.
    pub taxel_frames: Vec<[P3; 4]>,
    /// x_t.
    pub state: Vec<f64>,
    /// The hand skeleton at x_t.
    pub skeleton_actual: Vec<P3>,
    /// The target applied at this step (`None` at the last observation).
    pub applied: Option<Vec<f64>>,
    /// The hand skeleton at that target.
    pub skeleton_target: Option<Vec<P3>>,
}

/// A replanning: made at policy step `step` from O_step.
#[derive(Debug, Clone)]
pub struct TracePlan {
    /// The policy step it was made at.
    pub step: usize,
    /// The plan (its `predicted_*[k]` refer to step `step + k`).
    pub plan: Plan,
}

/// A recorded episode.
#[derive(Debug, Clone)]
pub struct EpisodeTrace {
    /// The job index.
    pub index: u64,
    /// The checkpoint's folder name.
    pub checkpoint: String,
    /// The robot.
    pub robot: &'static str,
    /// The hand joints' names, in state order.
    pub hand_joints: &'static [&'static str],
    /// Lines of the hand skeleton (node index pairs).
    pub bones: Vec<[usize; 2]>,
    /// Digit360: the no-contact frame of one sensor (empty for arrays).
    pub digit_background: Vec<u8>,
    /// Every observation, in order.
    pub steps: Vec<TraceStep>,
    /// Every replanning, in order.
    pub plans: Vec<TracePlan>,
    /// Whether it succeeded.
    pub success: bool,
    /// Why not: `kind: detail`.
    pub failure: Option<String>,
}

impl EpisodeTrace {
    /// The observation at policy step `step`, if recorded.
    pub fn at(&self, step: usize) -> Option<&TraceStep> {
        self.steps.iter().find(|s| s.step == step)
    }
}

/// f64 vector → f32 point.
pub fn p3(v: &nalgebra::Vector3<f64>) -> P3 {
    [v.x as f32, v.y as f32, v.z as f32]
}
