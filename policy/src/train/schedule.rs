//! The learning-rate schedule and the optimizer settings of diffusion_policy.
//!
//! diffusion_policy (`train_diffusion_unet_hybrid_workspace.yaml`) trains with
//! `torch.optim.AdamW(lr=1e-4, betas=[0.95, 0.999], eps=1e-8, weight_decay=1e-6)` and
//! diffusers' `get_cosine_schedule_with_warmup(num_warmup_steps=500)`, stepped once per
//! batch: a linear warm-up from 0 to the base rate over the first 500 steps, then half a
//! cosine down to 0 at the last step. Its `lr_scheduler` is a setting; besides `cosine` we
//! offer diffusers' `constant` (`get_constant_schedule_with_warmup`: the same warm-up, then
//! the base rate), the usual choice for overfitting checks.

use burn::optim::{AdamWConfig, ModuleOptimizer};
use serde::{Deserialize, Serialize};

/// AdamW settings (diffusion_policy's defaults, see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizerSettings {
    /// Base learning rate (1e-4).
    pub lr: f64,
    /// First-moment decay β₁ (0.95).
    pub beta1: f32,
    /// Second-moment decay β₂ (0.999).
    pub beta2: f32,
    /// ε of the denominator (1e-8, torch's default).
    pub eps: f32,
    /// Decoupled weight decay (1e-6).
    pub weight_decay: f32,
}

impl Default for OptimizerSettings {
    fn default() -> Self {
        Self {
            lr: 1e-4,
            beta1: 0.95,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 1e-6,
        }
    }
}

impl OptimizerSettings {
    /// burn's AdamW with these settings.
    #[must_use]
    pub fn adamw(&self) -> AdamWConfig {
        AdamWConfig::new()
            .with_beta_1(self.beta1)
            .with_beta_2(self.beta2)
            .with_epsilon(self.eps)
            .with_weight_decay(self.weight_decay)
    }

    /// An initialised AdamW optimizer (state empty until the first step).
    #[must_use]
    pub fn init(&self) -> ModuleOptimizer {
        self.adamw().init()
    }
}

/// What the rate does after the warm-up (diffusion_policy's `lr_scheduler`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LrDecay {
    /// diffusers' `get_cosine_schedule_with_warmup` (`num_cycles = 0.5`): half a cosine
    /// down to 0 at the last step (diffusion_policy's default).
    #[default]
    Cosine,
    /// diffusers' `get_constant_schedule_with_warmup`: the base rate to the end.
    Constant,
}

/// A linear warm-up, then [`LrDecay`], times a base rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WarmupSchedule {
    /// The peak (base) learning rate.
    pub base_lr: f64,
    /// Linear warm-up steps (diffusion_policy: 500).
    pub warmup_steps: u64,
    /// Total training steps; a cosine rate reaches 0 here.
    pub total_steps: u64,
    /// After the warm-up.
    pub decay: LrDecay,
}

impl WarmupSchedule {
    /// A cosine schedule peaking at `base_lr`.
    #[must_use]
    pub const fn cosine(base_lr: f64, warmup_steps: u64, total_steps: u64) -> Self {
        Self {
            base_lr,
            warmup_steps,
            total_steps,
            decay: LrDecay::Cosine,
        }
    }

    /// The same schedule with another decay.
    #[must_use]
    pub const fn with_decay(self, decay: LrDecay) -> Self {
        Self { decay, ..self }
    }

    /// The multiplier of the base rate at optimizer step `step` (0-based), as diffusers'
    /// `lr_lambda`: `step / warmup` during warm-up, then 1 (constant) or
    /// `max(0, ½(1 + cos(π · progress)))` with `progress = (step − warmup) / (total − warmup)`.
    #[must_use]
    pub fn factor(&self, step: u64) -> f64 {
        if step < self.warmup_steps {
            return step as f64 / self.warmup_steps.max(1) as f64;
        }
        if self.decay == LrDecay::Constant {
            return 1.0;
        }
        // Clamped at 1: diffusers' cosine would rise again past the end; ours stays at 0.
        let progress = ((step - self.warmup_steps) as f64
            / self.total_steps.saturating_sub(self.warmup_steps).max(1) as f64)
            .min(1.0);
        // num_cycles = 0.5: cos(π · 2 · 0.5 · progress)
        (0.5 * (1.0 + (std::f64::consts::PI * progress).cos())).max(0.0)
    }

    /// The learning rate at optimizer step `step`.
    #[must_use]
    pub fn lr(&self, step: u64) -> f64 {
        self.base_lr * self.factor(step)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_with_warmup_matches_diffusers_at_0_250_500_and_the_end() {
        let s = WarmupSchedule::cosine(1e-4, 500, 10_500);
        assert_eq!(s.lr(0), 0.0);
        assert!((s.lr(250) - 0.5e-4).abs() < 1e-18);
        assert!((s.lr(500) - 1e-4).abs() < 1e-18);
        // half-way through the cosine: ½(1 + cos(π/2)) = ½
        assert!((s.lr(5_500) - 0.5e-4).abs() < 1e-15);
        assert!(s.lr(10_500).abs() < 1e-20);
        assert_eq!(s.lr(20_000), 0.0, "clamped at 0 past the end");
        // diffusers, step 1000 of warmup 500 / total 10500: 0.5(1+cos(pi*0.05))
        let want = 1e-4 * 0.5 * (1.0 + (std::f64::consts::PI * 0.05).cos());
        assert!((s.lr(1_000) - want).abs() < 1e-18);
    }

    #[test]
    fn constant_warms_up_then_holds_the_base_rate() {
        let s = WarmupSchedule::cosine(1e-3, 10, 100).with_decay(LrDecay::Constant);
        assert_eq!(s.lr(0), 0.0);
        assert!((s.lr(5) - 0.5e-3).abs() < 1e-18);
        assert_eq!([s.lr(10), s.lr(99), s.lr(1_000)], [1e-3; 3]);
        let parsed: LrDecay = serde_json::from_str("\"constant\"").expect("parses");
        assert_eq!(parsed, LrDecay::Constant);
        assert!(serde_json::from_str::<LrDecay>("\"linear\"").is_err());
    }

    #[test]
    fn optimizer_settings_are_diffusion_policys() {
        let o = OptimizerSettings::default();
        assert_eq!(
            (o.lr, o.beta1, o.beta2, o.weight_decay),
            (1e-4, 0.95, 0.999, 1e-6)
        );
        let c = serde_json::to_value(o.adamw()).expect("AdamWConfig serialises");
        for (key, want) in [
            ("beta_1", 0.95),
            ("beta_2", 0.999),
            ("weight_decay", 1e-6),
            ("epsilon", 1e-8),
        ] {
            let got = c[key].as_f64().expect("a number");
            assert!((got - want).abs() < 1e-6 * want, "{key}: {got}");
        }
    }
}
