//! rerun recordings of evaluation episodes, logged from the engine's [`EpisodeTrace`]s.
//!
//! Episodes go one after another on the `eval_time` timeline (each starts 1 s after the
//! previous one ended); `sim_time` restarts at 0 in each, and `episode` holds its job index.
//! The plan made at policy step t predicts what is observed after k = 1..T_a executed
//! targets; each prediction row is logged at the time of the observation it refers to, so
//! prediction and observation line up on the timeline (the paper's Fig. 5):
//!
//! | entity | what |
//! | --- | --- |
//! | `cameras/{agentview,wristview}` | the camera images |
//! | `observed/hand/{taxels,taxel_forces}` | taxels on the hand, coloured by force, and force arrows |
//! | `predicted/hand/{taxels,taxel_forces}` | CGP's decoded prediction on the hand as it was at that time |
//! | `tactile/total_normal_n/{observed,predicted}` | the summed normal force, N |
//! | `observed/digit360/<finger>`, `predicted/digit360/<finger>` | Digit360 images, observed and decoded |
//! | `world/skeleton/{actual,target}` | the hand at x_t and at the applied a_t (Fig. 9) |
//! | `compare/…`, `world/ee/{actual,target}` | target against state, as `cgp replay` |
//! | `predicted/ee_pos/<axis>` | CGP's predicted end-effector position |
//! | `events` | episode start, success or failure |

use anyhow::Context;
use cgp_env::observation::{CAMERAS, Tactile};
use cgp_env::spaces::Layout;
use nalgebra::Vector3;
use rerun::RecordingStream;

use crate::eval::trace::{EpisodeTrace, P3, TraceStep};
use crate::viz;

/// Gap between recorded episodes on `eval_time`, s.
const GAP_SECS: f64 = 1.0;

/// Logs recorded episodes in order on one timeline.
pub struct EvalRecorder {
    rec: RecordingStream,
    offset_secs: f64,
}

fn v3(p: &P3) -> Vector3<f64> {
    Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

impl EvalRecorder {
    /// A recorder writing to `rec`.
    pub fn new(rec: RecordingStream) -> Self {
        Self {
            rec,
            offset_secs: 0.0,
        }
    }

    /// The stream (to flush it at the end).
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    fn at(&self, trace: &EpisodeTrace, time_secs: f64) {
        self.rec
            .set_duration_secs("eval_time", self.offset_secs + time_secs);
        viz::set_time(&self.rec, time_secs);
        self.rec.set_time_sequence("episode", trace.index as i64);
    }

    /// Logs one episode.
    ///
    /// # Errors
    /// When the recording stream fails.
    pub fn log(&mut self, trace: &EpisodeTrace) -> anyhow::Result<()> {
        let robot = cgp_env::robot::robot_spec(trace.robot)?;
        let (sl, tl) = (robot.state_layout(), robot.target_layout());
        let start = trace.steps.first().map_or(0.0, |s| s.time_secs);
        self.at(trace, start);
        self.rec.log(
            "events",
            &rerun::TextLog::new(format!(
                "episode {} ({}) starts",
                trace.index, trace.checkpoint
            )),
        )?;
        for step in &trace.steps {
            self.at(trace, step.time_secs);
            self.observed(trace, step, &sl, &tl)?;
        }
        for plan in &trace.plans {
            for k in 1..plan.plan.predicted_states.len() {
                let Some(step) = trace.at(plan.step + k) else {
                    break;
                };
                self.at(trace, step.time_secs);
                self.predicted(trace, step, &plan.plan, k)?;
            }
        }
        let end = trace.steps.last().map_or(start, |s| s.time_secs);
        self.at(trace, end);
        let text = match &trace.failure {
            None if trace.success => format!("episode {}: success", trace.index),
            None => format!("episode {}: ended", trace.index),
            Some(f) => format!("episode {}: failed ({f})", trace.index),
        };
        let level = if trace.success { "INFO" } else { "WARN" };
        self.rec.log(
            "events",
            &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::from(level)),
        )?;
        self.offset_secs += end + GAP_SECS;
        Ok(())
    }

    fn observed(
        &self,
        trace: &EpisodeTrace,
        step: &TraceStep,
        sl: &Layout,
        tl: &Layout,
    ) -> anyhow::Result<()> {
        let rec = &self.rec;
        let frame = step.camera.height * step.camera.width * 3;
        for (name, image) in CAMERAS.iter().zip(step.images.chunks_exact(frame.max(1))) {
            rec.log(
                format!("cameras/{name}"),
                &rerun::Image::from_rgb24(
                    image.to_vec(),
                    [step.camera.width as u32, step.camera.height as u32],
                ),
            )?;
        }
        match &step.tactile {
            Tactile::Array(u) => {
                self.taxels("observed/hand", step, u)?;
                rec.log(
                    "tactile/total_normal_n/observed",
                    &rerun::Scalars::single(total_normal(u)),
                )?;
            }
            Tactile::Images(u) => viz::log_digit360_at(rec, "observed/digit360", u)?,
        }
        let strip = |points: &[P3]| -> Vec<Vec<[f32; 3]>> {
            trace
                .bones
                .iter()
                .filter_map(|[a, b]| Some(vec![*points.get(*a)?, *points.get(*b)?]))
                .collect()
        };
        if !step.skeleton_actual.is_empty() {
            rec.log(
                "world/skeleton/actual",
                &rerun::LineStrips3D::new(strip(&step.skeleton_actual))
                    .with_colors([viz::color(viz::ACTUAL_RGB)]),
            )?;
        }
        if let Some(target) = &step.skeleton_target {
            rec.log(
                "world/skeleton/target",
                &rerun::LineStrips3D::new(strip(target)).with_colors([viz::color(viz::TARGET_RGB)]),
            )?;
        }
        if let (Some(x), Some(a)) = (
            sl.state_view(&step.state),
            step.applied.as_deref().and_then(|a| tl.target_view(a)),
        ) {
            viz::log_target_vs_state(rec, trace.hand_joints, x, a)?;
        }
        Ok(())
    }

    fn predicted(
        &self,
        _trace: &EpisodeTrace,
        step: &TraceStep,
        plan: &cgp_policy::policy::Plan,
        k: usize,
    ) -> anyhow::Result<()> {
        let rec = &self.rec;
        if let Some(u) = plan.predicted_tactile.get(k).filter(|u| !u.is_empty()) {
            self.taxels("predicted/hand", step, u)?;
            rec.log(
                "tactile/total_normal_n/predicted",
                &rerun::Scalars::single(total_normal(u)),
            )?;
        }
        if let Some(u) = plan.predicted_digit360.get(k).filter(|u| !u.is_empty()) {
            viz::log_digit360_at(rec, "predicted/digit360", u)?;
        }
        if let Some(x) = plan.predicted_states.get(k) {
            for (axis, v) in ["x", "y", "z"].iter().zip(x) {
                rec.log(
                    format!("predicted/ee_pos/{axis}"),
                    &rerun::Scalars::single(f64::from(*v)),
                )?;
            }
        }
        Ok(())
    }

    /// Taxel forces `u` drawn on the hand as it was at `step`.
    fn taxels(&self, root: &str, step: &TraceStep, u: &[f32]) -> anyhow::Result<()> {
        let points: Vec<Vector3<f64>> = step.taxel_frames.iter().map(|f| v3(&f[0])).collect();
        let forces: Vec<Vector3<f64>> = step
            .taxel_frames
            .iter()
            .zip(u.chunks_exact(3))
            .map(|(f, u)| {
                v3(&f[1]) * f64::from(u[0])
                    + v3(&f[2]) * f64::from(u[1])
                    + v3(&f[3]) * f64::from(u[2])
            })
            .collect();
        viz::log_taxel_forces_at(&self.rec, root, &points, &forces)
            .with_context(|| format!("logging {root}"))
    }
}

fn total_normal(u: &[f32]) -> f64 {
    u.chunks_exact(3).map(|f| f64::from(f[0])).sum()
}
