//! Contact-grounding metrics of a rollout, per episode ([`EpisodeMetrics`]) and over an
//! eval ([`GroundingSummary`]).
//!
//! After each executed target a_{t+j} (j = 0..T_a) the rollout observes o_{t+k}, k = j + 1,
//! and compares it with what the plan made at t expected after k targets
//! (`Plan::predicted_*[k]`, see `cgp_policy::policy`):
//!
//! - **tactile array** (CGP): per taxel the resultant force ‖u_i‖ (3 axes); `tactile_mae_n`
//!   is the mean over all taxels of |‖û_i‖ − ‖u_i‖|, `tactile_active_mae_n` the same over
//!   the taxels whose observed force is non-zero (the paper's Table III definitions), N;
//! - **Digit360** (CGP), at k = T_a (the farthest prediction a chunk observes): `latent_mae`,
//!   the mean |ĥ − E(u)| over latent entries, with E the VAE's posterior mean of the
//!   observed images; `image_mae`, the mean |G(ĥ) − u| over pixels and channels, images in
//!   [0, 1]. One row per plan because decoding is most of a Digit360 plan's cost: four
//!   images per row, 220 ms for all T_a rows against 46 ms for the rest of the plan at the
//!   short cpu profile;
//! - **state** (CGP): `state_pos_err_m` ‖p̂ − p‖, `state_rot_err_deg` the angle between
//!   the predicted and observed end-effector orientations, `state_hand_mae_rad` the mean
//!   |θ̂ − θ| over hand joints;
//! - **target–state gap** (every method): a_{t+j} as applied against the state x_{t+k} it
//!   produced (the pair the mapping is trained on): `gap_pos_m`, `gap_rot_deg`,
//!   `gap_hand_rad` (mean over hand joints), split by whether o_{t+k} shows contact (a
//!   taxel array's normal forces summing to at least [`CONTACT_FORCE_N`], or a Digit360
//!   pixel differing from its no-contact frame by at least [`CONTACT_LEVELS`]).
//!
//! `*_by_k` hold the same mean per k = 1..T_a. Each figure is a [`Mean`] with its sample
//! count (non-finite samples left out), so an eval's figure is the count-weighted mean of
//! its episodes'.

use serde::{Deserialize, Serialize};

/// Total normal force of a taxel array that counts as contact, N.
pub const CONTACT_FORCE_N: f64 = 0.1;
/// Digit360: a pixel channel this many levels from the no-contact frame counts as contact.
pub const CONTACT_LEVELS: u8 = 10;

/// A mean over `n` samples (`mean` is 0 for none).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Mean {
    /// The mean.
    pub mean: f64,
    /// Samples.
    pub n: u64,
}

/// A running sum.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Acc {
    sum: f64,
    n: u64,
}

impl Acc {
    /// Adds one sample; a non-finite one (from a poisoned observation) is left out, so
    /// that one bad step cannot turn an eval's figure into NaN.
    pub fn push(&mut self, v: f64) {
        if v.is_finite() {
            self.sum += v;
            self.n += 1;
        }
    }

    /// Adds a mean of `n` samples.
    pub fn push_mean(&mut self, m: Mean) {
        self.sum += m.mean * m.n as f64;
        self.n += m.n;
    }

    /// The mean so far.
    pub fn mean(self) -> Mean {
        Mean {
            mean: if self.n == 0 {
                0.0
            } else {
                self.sum / self.n as f64
            },
            n: self.n,
        }
    }
}

/// A gap split by contact.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct InOut {
    /// Steps in contact.
    pub contact: Mean,
    /// Steps without contact.
    pub free: Mean,
}

/// An episode's contact-grounding metrics (see the module doc); `None` where the method
/// or modality has no such prediction.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// Taxel arrays: mean |‖û‖ − ‖u‖| over taxels, N.
    pub tactile_mae_n: Option<Mean>,
    /// Taxel arrays: the same over taxels in contact, N.
    pub tactile_active_mae_n: Option<Mean>,
    /// `tactile_mae_n` per k = 1..T_a.
    pub tactile_mae_n_by_k: Option<Vec<Mean>>,
    /// Digit360: mean |ĥ − E(u)|.
    pub latent_mae: Option<Mean>,
    /// Digit360: mean |G(ĥ) − u|, images in [0, 1].
    pub image_mae: Option<Mean>,
    /// ‖p̂ − p‖, m.
    pub state_pos_err_m: Option<Mean>,
    /// `state_pos_err_m` per k = 1..T_a.
    pub state_pos_err_m_by_k: Option<Vec<Mean>>,
    /// Orientation error, degrees.
    pub state_rot_err_deg: Option<Mean>,
    /// Mean |θ̂ − θ| over hand joints, rad.
    pub state_hand_mae_rad: Option<Mean>,
    /// ‖a − x‖ of the end-effector position, m.
    pub gap_pos_m: InOut,
    /// Angle between target and actual end-effector orientation, degrees.
    pub gap_rot_deg: InOut,
    /// Mean |a − x| over hand joints, rad.
    pub gap_hand_rad: InOut,
}

/// Per-k accumulators.
#[derive(Debug, Clone, Default)]
pub struct ByK(Vec<Acc>);

impl ByK {
    fn push(&mut self, k: usize, v: f64) {
        if self.0.len() < k {
            self.0.resize(k, Acc::default());
        }
        self.0[k - 1].push(v);
    }

    fn means(&self) -> Vec<Mean> {
        self.0.iter().map(|a| a.mean()).collect()
    }
}

/// Accumulates an episode's metrics.
#[derive(Debug, Clone, Default)]
pub struct EpisodeAcc {
    tactile: Acc,
    active: Acc,
    tactile_k: ByK,
    latent: Acc,
    image: Acc,
    pos: Acc,
    pos_k: ByK,
    rot: Acc,
    hand: Acc,
    gap: [(Acc, Acc); 3],
    has_array: bool,
    has_digit: bool,
    has_state: bool,
}

fn resultants(u: &[f32]) -> impl Iterator<Item = f64> + '_ {
    u.chunks_exact(3).map(|f| {
        let (a, b, c) = (f64::from(f[0]), f64::from(f[1]), f64::from(f[2]));
        (a * a + b * b + c * c).sqrt()
    })
}

/// Angle between two wxyz unit quaternions, degrees.
pub fn quat_angle_deg(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>().abs();
    (2.0 * dot.min(1.0).acos()).to_degrees()
}

fn mean_abs(a: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in a {
        s += v.abs();
        n += 1;
    }
    if n == 0 { 0.0 } else { s / n as f64 }
}

/// Whether taxel forces `u` (taxels × [normal, shear, shear]) show contact.
pub fn array_contact(u: &[f32]) -> bool {
    u.chunks_exact(3)
        .map(|f| f64::from(f[0]).max(0.0))
        .sum::<f64>()
        >= CONTACT_FORCE_N
}

/// Whether Digit360 images (sensors × H × W × 3) differ from the per-sensor no-contact
/// frame `background` (H × W × 3).
pub fn digit_contact(images: &[u8], background: &[u8]) -> bool {
    !background.is_empty()
        && images.chunks(background.len()).any(|s| {
            s.iter()
                .zip(background)
                .any(|(a, b)| a.abs_diff(*b) >= CONTACT_LEVELS)
        })
}

/// One observed step after `k` executed targets.
#[derive(Debug, Clone, Copy)]
pub struct Observed<'a> {
    /// k (1..=T_a).
    pub k: usize,
    /// x_{t+k}.
    pub state: cgp_env::spaces::StateView<'a>,
    /// u_{t+k}.
    pub tactile: &'a cgp_env::observation::Tactile,
    /// Whether o_{t+k} shows contact.
    pub contact: bool,
}

impl EpisodeAcc {
    /// The gap of target `applied` (as applied at step t + k − 1) to the state it produced.
    pub fn gap(&mut self, applied: cgp_env::spaces::TargetView<'_>, seen: &Observed<'_>) {
        let pos = dist(&applied.ee_pos, &seen.state.ee_pos);
        let rot = cgp_env::rotation::rotation_from_rot6d(&applied.ee_rot6d)
            .map(|r| {
                let q = nalgebra::UnitQuaternion::from_rotation_matrix(&r);
                let a = [q.w, q.i, q.j, q.k];
                quat_angle_deg(&a, &seen.state.ee_quat_wxyz)
            })
            .unwrap_or(f64::NAN);
        let hand = mean_abs(
            applied
                .hand_qpos
                .iter()
                .zip(seen.state.hand_qpos)
                .map(|(a, x)| a - x),
        );
        for (slot, v) in self.gap.iter_mut().zip([pos, rot, hand]) {
            if seen.contact {
                slot.0.push(v);
            } else {
                slot.1.push(v);
            }
        }
    }

    /// CGP's predicted state x̂_{t+k} against the observed one.
    pub fn predicted_state(
        &mut self,
        predicted: cgp_env::spaces::StateView<'_>,
        seen: &Observed<'_>,
    ) {
        self.has_state = true;
        let pos = dist(&predicted.ee_pos, &seen.state.ee_pos);
        self.pos.push(pos);
        self.pos_k.push(seen.k, pos);
        self.rot.push(quat_angle_deg(
            &unit(predicted.ee_quat_wxyz),
            &seen.state.ee_quat_wxyz,
        ));
        self.hand.push(mean_abs(
            predicted
                .hand_qpos
                .iter()
                .zip(seen.state.hand_qpos)
                .map(|(a, b)| a - b),
        ));
    }

    /// CGP's decoded tactile array û_{t+k} against the observed u_{t+k}.
    pub fn predicted_array(&mut self, predicted: &[f32], observed: &[f32], k: usize) {
        self.has_array = true;
        let (mut all, mut active) = (Acc::default(), Acc::default());
        for (p, o) in resultants(predicted).zip(resultants(observed)) {
            let e = (p - o).abs();
            all.push(e);
            if o > 0.0 {
                active.push(e);
            }
        }
        let m = all.mean().mean;
        self.tactile.push(m);
        self.tactile_k.push(k, m);
        if active.n > 0 {
            self.active.push(active.mean().mean);
        }
    }

    /// CGP's Digit360 prediction: its latent ĥ against E(u), its decoded images (empty if
    /// not decoded) against the observed ones.
    pub fn predicted_digit(
        &mut self,
        latent: &[f32],
        encoded: &[f32],
        decoded: &[u8],
        observed: &[u8],
    ) {
        self.has_digit = true;
        self.latent.push(mean_abs(
            latent.iter().zip(encoded).map(|(a, b)| f64::from(a - b)),
        ));
        if !decoded.is_empty() && decoded.len() == observed.len() {
            self.image.push(mean_abs(
                decoded
                    .iter()
                    .zip(observed)
                    .map(|(a, b)| (f64::from(*a) - f64::from(*b)) / 255.0),
            ));
        }
    }

    /// The episode's figures.
    pub fn finish(&self) -> EpisodeMetrics {
        let some = |on: bool, a: Acc| on.then(|| a.mean());
        let split = |(c, f): (Acc, Acc)| InOut {
            contact: c.mean(),
            free: f.mean(),
        };
        EpisodeMetrics {
            tactile_mae_n: some(self.has_array, self.tactile),
            tactile_active_mae_n: some(self.has_array, self.active),
            tactile_mae_n_by_k: self.has_array.then(|| self.tactile_k.means()),
            latent_mae: some(self.has_digit, self.latent),
            image_mae: some(self.has_digit && self.image.n > 0, self.image),
            state_pos_err_m: some(self.has_state, self.pos),
            state_pos_err_m_by_k: self.has_state.then(|| self.pos_k.means()),
            state_rot_err_deg: some(self.has_state, self.rot),
            state_hand_mae_rad: some(self.has_state, self.hand),
            gap_pos_m: split(self.gap[0]),
            gap_rot_deg: split(self.gap[1]),
            gap_hand_rad: split(self.gap[2]),
        }
    }
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn unit(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n > 1e-12 {
        q.map(|v| v / n)
    } else {
        [1.0, 0.0, 0.0, 0.0]
    }
}

/// The metrics of an eval: the same figures, each the count-weighted mean of its
/// episodes' ([`GroundingSummary::of`]).
pub type GroundingSummary = EpisodeMetrics;

fn pool(values: impl Iterator<Item = Option<Mean>>) -> Option<Mean> {
    let mut acc = Acc::default();
    let mut any = false;
    for m in values.flatten() {
        any = true;
        acc.push_mean(m);
    }
    any.then(|| acc.mean())
}

fn pool_k<'a>(values: impl Iterator<Item = &'a Option<Vec<Mean>>>) -> Option<Vec<Mean>> {
    let mut out: Vec<Acc> = Vec::new();
    let mut any = false;
    for v in values.flatten() {
        any = true;
        if out.len() < v.len() {
            out.resize(v.len(), Acc::default());
        }
        for (a, m) in out.iter_mut().zip(v) {
            a.push_mean(*m);
        }
    }
    any.then(|| out.iter().map(|a| a.mean()).collect())
}

fn pool_split<'a>(values: impl Iterator<Item = &'a InOut> + Clone) -> InOut {
    let mut c = Acc::default();
    let mut f = Acc::default();
    for v in values {
        c.push_mean(v.contact);
        f.push_mean(v.free);
    }
    InOut {
        contact: c.mean(),
        free: f.mean(),
    }
}

impl EpisodeMetrics {
    /// Pools episodes' metrics, in the order given.
    pub fn of<'a>(episodes: impl Iterator<Item = &'a EpisodeMetrics> + Clone) -> Self {
        Self {
            tactile_mae_n: pool(episodes.clone().map(|e| e.tactile_mae_n)),
            tactile_active_mae_n: pool(episodes.clone().map(|e| e.tactile_active_mae_n)),
            tactile_mae_n_by_k: pool_k(episodes.clone().map(|e| &e.tactile_mae_n_by_k)),
            latent_mae: pool(episodes.clone().map(|e| e.latent_mae)),
            image_mae: pool(episodes.clone().map(|e| e.image_mae)),
            state_pos_err_m: pool(episodes.clone().map(|e| e.state_pos_err_m)),
            state_pos_err_m_by_k: pool_k(episodes.clone().map(|e| &e.state_pos_err_m_by_k)),
            state_rot_err_deg: pool(episodes.clone().map(|e| e.state_rot_err_deg)),
            state_hand_mae_rad: pool(episodes.clone().map(|e| e.state_hand_mae_rad)),
            gap_pos_m: pool_split(episodes.clone().map(|e| &e.gap_pos_m)),
            gap_rot_deg: pool_split(episodes.clone().map(|e| &e.gap_rot_deg)),
            gap_hand_rad: pool_split(episodes.map(|e| &e.gap_hand_rad)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tactile_errors_follow_the_papers_definitions() {
        let mut acc = EpisodeAcc::default();
        // two taxels: one pressed with (3, 4, 0) N → 5 N, one free
        let observed = [3.0, 4.0, 0.0, 0.0, 0.0, 0.0];
        let predicted = [0.0, 0.0, 4.0, 0.0, 1.0, 0.0]; // 4 N and 1 N
        acc.predicted_array(&predicted, &observed, 1);
        let m = acc.finish();
        assert_eq!(
            m.tactile_mae_n.expect("array").mean,
            1.0,
            "(|4 − 5| + |1 − 0|) / 2"
        );
        assert_eq!(
            m.tactile_active_mae_n.expect("array").mean,
            1.0,
            "only the pressed taxel"
        );
        assert!(m.latent_mae.is_none() && m.state_pos_err_m.is_none());
        assert!(array_contact(&observed) && !array_contact(&[0.05, 0.0, 0.0]));
        assert!(
            (quat_angle_deg(&[1.0, 0.0, 0.0, 0.0], &[0.0, 0.0, 0.0, 1.0]) - 180.0).abs() < 1e-9
        );
        assert!(
            quat_angle_deg(&[1.0, 0.0, 0.0, 0.0], &[-1.0, 0.0, 0.0, 0.0]) < 1e-6,
            "q ~ −q"
        );
    }

    #[test]
    fn summaries_weight_episodes_by_their_sample_counts() {
        let e = |mean, n| EpisodeMetrics {
            tactile_mae_n: Some(Mean { mean, n }),
            ..EpisodeMetrics::default()
        };
        let eps = [e(1.0, 1), e(4.0, 3), EpisodeMetrics::default()];
        let s = GroundingSummary::of(eps.iter());
        assert_eq!(s.tactile_mae_n, Some(Mean { mean: 3.25, n: 4 }));
        assert!(s.latent_mae.is_none());
        let bg = [0u8; 6];
        assert!(!digit_contact(&[0, 0, 0, 0, 9, 0, 0, 0, 0, 0, 0, 0], &bg));
        assert!(
            digit_contact(&[0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 10, 0], &bg),
            "second sensor"
        );
    }
}
