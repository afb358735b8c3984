//! Scripted demonstrators: the [`Demonstrator`] trait and [`WaypointScript`], a
//! piecewise-linear (slerp for rotation) schedule of controller targets that scripted
//! demonstrators are built from.
//!
//! A demonstrator may read privileged simulator state (object poses, contact forces), but
//! it acts only through the compliance controller's target a_t, once per policy period.

use cgp_env::RobotSim;
use cgp_env::control::Target;
use nalgebra::{UnitQuaternion, Vector3};

/// A scripted policy producing one controller target per policy step.
pub trait Demonstrator: Send {
    /// The target a_t for policy step `step` (0-based), given the current simulation.
    fn act(&mut self, env: &RobotSim, step: usize) -> Target;

    /// The name of the current phase, for diagnostics.
    fn phase(&self) -> &str {
        ""
    }
}

/// One waypoint: reach `target` linearly over `duration_secs` from the previous one.
#[derive(Debug, Clone)]
pub struct Waypoint {
    /// Phase name.
    pub name: &'static str,
    /// The target reached at the end of the segment.
    pub target: Target,
    /// Segment duration, s (0 jumps).
    pub duration_secs: f64,
}

/// Targets interpolated along waypoints in time.
#[derive(Debug, Clone)]
pub struct WaypointScript {
    start: Target,
    waypoints: Vec<Waypoint>,
}

impl WaypointScript {
    /// A script starting from `start`.
    pub fn new(start: Target) -> Self {
        Self {
            start,
            waypoints: Vec::new(),
        }
    }

    /// Appends a waypoint.
    pub fn then(mut self, name: &'static str, target: Target, duration_secs: f64) -> Self {
        self.push(name, target, duration_secs);
        self
    }

    /// Appends a waypoint in place.
    pub fn push(&mut self, name: &'static str, target: Target, duration_secs: f64) {
        self.waypoints.push(Waypoint {
            name,
            target,
            duration_secs: duration_secs.max(0.0),
        });
    }

    /// The last target of the script (its start when it has no waypoints).
    pub fn last(&self) -> &Target {
        self.waypoints.last().map_or(&self.start, |w| &w.target)
    }

    /// The total duration, s.
    pub fn duration_secs(&self) -> f64 {
        self.waypoints.iter().map(|w| w.duration_secs).sum()
    }

    /// The target and phase name at time `t_secs` after the start (the last waypoint
    /// holds after the end).
    pub fn at(&self, t_secs: f64) -> (Target, &'static str) {
        let mut from = &self.start;
        let mut t0 = 0.0;
        for w in &self.waypoints {
            let t1 = t0 + w.duration_secs;
            if t_secs < t1 {
                let s = ((t_secs - t0) / w.duration_secs).clamp(0.0, 1.0);
                return (lerp_target(from, &w.target, s), w.name);
            }
            from = &w.target;
            t0 = t1;
        }
        (
            self.last().clone(),
            self.waypoints.last().map_or("start", |w| w.name),
        )
    }
}

/// Interpolates two targets: positions and joints linearly, orientation by slerp.
pub fn lerp_target(a: &Target, b: &Target, s: f64) -> Target {
    let s = s.clamp(0.0, 1.0);
    Target {
        ee_pos: a.ee_pos.lerp(&b.ee_pos, s),
        ee_quat: a
            .ee_quat
            .try_slerp(&b.ee_quat, s, 1e-9)
            .unwrap_or(b.ee_quat),
        hand_qpos: a
            .hand_qpos
            .iter()
            .zip(&b.hand_qpos)
            .map(|(x, y)| x + (y - x) * s)
            .collect(),
    }
}

/// A target with the same hand as `base` and the given pose.
pub fn with_pose(base: &Target, pos: Vector3<f64>, quat: UnitQuaternion<f64>) -> Target {
    Target {
        ee_pos: pos,
        ee_quat: quat,
        hand_qpos: base.hand_qpos.clone(),
    }
}

/// A target with the same pose as `base` and the given hand joints.
pub fn with_hand(base: &Target, hand_qpos: Vec<f64>) -> Target {
    Target {
        ee_pos: base.ee_pos,
        ee_quat: base.ee_quat,
        hand_qpos,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(x: f64, q: f64) -> Target {
        Target {
            ee_pos: Vector3::new(x, 0.0, 0.0),
            ee_quat: UnitQuaternion::from_euler_angles(0.0, 0.0, q),
            hand_qpos: vec![q; 2],
        }
    }

    #[test]
    fn script_interpolates_and_holds() {
        let script = WaypointScript::new(target(0.0, 0.0))
            .then("a", target(1.0, 1.0), 2.0)
            .then("b", target(1.0, 0.0), 0.0);
        let (mid, name) = script.at(1.0);
        assert_eq!(name, "a");
        assert!((mid.ee_pos.x - 0.5).abs() < 1e-12);
        assert!((mid.hand_qpos[0] - 0.5).abs() < 1e-12);
        assert!((mid.ee_quat.angle() - 0.5).abs() < 1e-9);
        let (end, name) = script.at(5.0);
        assert_eq!(name, "b");
        assert!((end.hand_qpos[1]).abs() < 1e-12);
        assert!((script.duration_secs() - 2.0).abs() < 1e-12);
    }
}
