//! Learning-rate schedules: linear warm-up, then cosine or step decay.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case", tag = "kind")]
pub enum Decay {
    /// Cosine from the peak down to `peak * min_ratio` at the last step.
    Cosine { min_ratio: f64 },
    /// Multiply by `gamma` at each milestone step.
    Step { milestones: Vec<u64>, gamma: f64 },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    pub peak_lr: f64,
    pub warmup_steps: u64,
    pub decay: Decay,
}

impl Schedule {
    /// The learning rate of update `step` (0-based) in a run of `total` updates.
    pub fn lr(&self, step: u64, total: u64) -> f64 {
        if step < self.warmup_steps {
            return self.peak_lr * (step + 1) as f64 / self.warmup_steps as f64;
        }
        match &self.decay {
            Decay::Cosine { min_ratio } => {
                let span = total.saturating_sub(self.warmup_steps).max(1) as f64;
                let p = ((step - self.warmup_steps) as f64 / span).min(1.0);
                let min = self.peak_lr * min_ratio;
                min + (self.peak_lr - min) * 0.5 * (1.0 + (std::f64::consts::PI * p).cos())
            }
            Decay::Step { milestones, gamma } => {
                self.peak_lr * gamma.powi(milestones.iter().filter(|&&m| step >= m).count() as i32)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warmup_then_cosine_to_the_floor() {
        let s =
            Schedule { peak_lr: 1e-3, warmup_steps: 10, decay: Decay::Cosine { min_ratio: 0.1 } };
        assert!((s.lr(0, 110) - 1e-4).abs() < 1e-12);
        assert!((s.lr(9, 110) - 1e-3).abs() < 1e-12);
        assert!((s.lr(10, 110) - 1e-3).abs() < 1e-12);
        assert!((s.lr(60, 110) - 0.55e-3).abs() < 1e-12);
        assert!((s.lr(110, 110) - 1e-4).abs() < 1e-12);
        assert!((1..110).all(|i| i < 10 || s.lr(i, 110) <= s.lr(i - 1, 110)));
    }

    #[test]
    fn step_decay_at_milestones() {
        let s = Schedule {
            peak_lr: 1.0,
            warmup_steps: 0,
            decay: Decay::Step { milestones: vec![5, 8], gamma: 0.1 },
        };
        assert_eq!(
            [s.lr(4, 10), s.lr(5, 10), s.lr(8, 10)].map(|x| (x * 1000.0).round()),
            [1000.0, 100.0, 10.0]
        );
    }
}
