//! The one training configuration shared by every trainer of this crate.
//!
//! Every setting of a run lives in [`TrainConfig`]; it is serialisable so that each run saves it
//! beside its results and checkpoints. The defaults were chosen by measuring the learned
//! policies with the exact oracle of `morl-env` (`examples/tune.rs`); the measurements are in
//! `docs/tuning.md`.

use morl_env::ObsKind;
use serde::{Deserialize, Serialize};

use crate::nets::encoder::SpecEncoderConfig;
use crate::nets::model::LogicQConfig;
use crate::{Error, Result};

/// The length curriculum over specifications (paper, "Learning Curriculum").
///
/// Only specifications whose canonical text is at most `L` characters are sampled, for episodes and for
/// relabelling. `L` starts at `base_len` and grows `increments` times, once every `period` environment
/// steps, in equal (linear) steps up to the longest specification of the training set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CurriculumConfig {
    /// Whether the curriculum is used; `false` samples from all specifications from the start.
    pub enabled: bool,
    /// Maximum canonical text length at step 0 (characters).
    pub base_len: usize,
    /// How many times the maximum length grows before it reaches the longest specification.
    pub increments: usize,
    /// Environment steps between two increments.
    pub period: usize,
}

impl Default for CurriculumConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            base_len: 25,
            increments: 20,
            period: 5_000,
        }
    }
}

/// Specification sampling weighted toward the specifications with the largest TD errors (logic
/// agent only; see [`crate::learn::priority`]). Off by default: the paper samples uniformly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpecPriorityConfig {
    /// Exponent on each specification's score (its last mean |TD error|): 0 is uniform.
    pub alpha: f64,
    /// Share of draws made uniformly among the available specifications, whatever their scores.
    pub uniform: f64,
    /// Whether episodes also draw their specification by weight (else only the relabelling does).
    pub episodes: bool,
}

impl Default for SpecPriorityConfig {
    fn default() -> Self {
        Self {
            alpha: 1.0,
            uniform: 0.2,
            episodes: false,
        }
    }
}

/// Every setting of a DQN training run (logic agent, linear agent, single-spec baselines, warm start).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainConfig {
    /// Seed of every random draw: network initialisation, environment, ε-greedy, replay and spec sampling.
    pub seed: u64,
    /// Total environment steps of a run (used by the ε and learning-rate schedules and by `run_all`).
    pub total_steps: usize,
    /// Discount factor γ of the TD target (episodes are scored undiscounted over 3N steps).
    pub gamma: f64,
    /// Adam learning rate at the start of training.
    pub lr: f64,
    /// Learning rate reached at `total_steps` (linear decay from `lr`); `None` keeps `lr` constant.
    pub lr_end: Option<f64>,
    /// ε of ε-greedy acting at step 0.
    pub eps_start: f64,
    /// Final ε, reached after `eps_decay_steps` steps and kept afterwards.
    pub eps_end: f64,
    /// Environment steps over which ε decays linearly from `eps_start` to `eps_end`.
    pub eps_decay_steps: usize,
    /// Gradient updates between two copies of the online network into the target network.
    pub target_sync: usize,
    /// Capacity of the replay buffer (transitions).
    pub buffer_size: usize,
    /// Environment steps before the first gradient update (transitions collected with ε-greedy acting).
    pub learning_starts: usize,
    /// Environment steps between two rounds of gradient updates (the paper: 5).
    pub update_every: usize,
    /// Gradient updates per round (each on a fresh batch).
    pub updates_per_round: usize,
    /// Transitions per batch (the paper: 32).
    pub batch_size: usize,
    /// Distinct specifications (or weight vectors) paired with every transition of a batch (the paper: 8).
    pub specs_per_batch: usize,
    /// Length of the n-step return (1 = one-step TD as in the paper). Windows stop at episode ends.
    pub n_step: usize,
    /// Double DQN targets (online network picks the next action, target network values it).
    pub double_dqn: bool,
    /// δ of the Huber loss.
    pub huber_delta: f64,
    /// Maximum L2 norm of each parameter tensor's gradient (Burn's per-parameter clip, not
    /// PyTorch's global `clip_grad_norm_` over all parameters); 0 disables clipping.
    pub grad_clip: f64,
    /// The length curriculum over specifications (logic agent only).
    pub curriculum: CurriculumConfig,
    /// Specification sampling by TD error (logic agent only); `None` (the default, left out of
    /// the JSON) samples uniformly under the curriculum.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spec_priority: Option<SpecPriorityConfig>,
    /// State input of the Q-network: one-hot cell, normalised coordinates, or both.
    pub obs: ObsKind,
    /// Hidden size of each direction of the bidirectional GRU encoder (encoding = 2 × this).
    pub enc_hidden: usize,
    /// Stacked bidirectional GRU layers of the encoder.
    pub enc_layers: usize,
    /// Hidden width of the Q-network.
    pub q_hidden: usize,
    /// Linear layers of the Q-network.
    pub q_layers: usize,
    /// Environment steps between two evaluations (0 = never); used by the callers' hooks.
    pub eval_every: usize,
    /// Environment steps between two saved states of a run that can be resumed (0 = never); used
    /// by the callers that keep such states (the experiments' `--resume`).
    pub checkpoint_every: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            total_steps: 100_000,
            gamma: 0.8,
            lr: 2e-3,
            lr_end: Some(2e-4),
            eps_start: 1.0,
            eps_end: 0.05,
            eps_decay_steps: 10_000,
            target_sync: 100,
            buffer_size: 100_000,
            learning_starts: 1_000,
            update_every: 5,
            updates_per_round: 1,
            batch_size: 128,
            specs_per_batch: 16,
            n_step: 3,
            double_dqn: true,
            huber_delta: 1.0,
            grad_clip: 10.0,
            curriculum: CurriculumConfig::default(),
            spec_priority: None,
            obs: ObsKind::OneHot,
            enc_hidden: 64,
            enc_layers: 3,
            q_hidden: 128,
            q_layers: 4,
            eval_every: 10_000,
            checkpoint_every: 10_000,
        }
    }
}

/// A setting's name, its largest value, and the field it is read from.
pub type Limit = (&'static str, usize, fn(&TrainConfig) -> usize);

/// The largest values of the settings whose memory grows with them (far above any run here: the
/// paper's networks are 64 wide and 3 deep in the encoder, 128 wide and 4 deep in the Q-network),
/// each with the field it bounds.
pub const LIMITS: [Limit; 8] = [
    ("enc_hidden", 1024, |c| c.enc_hidden),
    ("enc_layers", 8, |c| c.enc_layers),
    ("q_hidden", 4096, |c| c.q_hidden),
    ("q_layers", 16, |c| c.q_layers),
    ("updates_per_round", 64, |c| c.updates_per_round),
    ("batch_size", 65_536, |c| c.batch_size),
    ("specs_per_batch", 65_536, |c| c.specs_per_batch),
    ("buffer_size", 10_000_000, |c| c.buffer_size),
];

fn check(ok: bool, what: &str) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::Config(what.to_string()))
    }
}

impl TrainConfig {
    /// Checks every value's range; every trainer calls this when it is built.
    pub fn validate(&self) -> Result<()> {
        for (name, limit, value) in LIMITS {
            let value = value(self);
            if value > limit {
                return Err(Error::Config(format!(
                    "{name} = {value} is more than the {limit} allowed"
                )));
            }
        }
        check(
            self.gamma.is_finite() && self.gamma > 0.0 && self.gamma < 1.0,
            "gamma must be in (0, 1)",
        )?;
        check(
            self.lr.is_finite() && self.lr > 0.0 && self.lr < 1.0,
            "lr must be in (0, 1)",
        )?;
        if let Some(l) = self.lr_end {
            check(
                l.is_finite() && l > 0.0 && l < 1.0,
                "lr_end must be in (0, 1)",
            )?;
        }
        check(
            (0.0..=1.0).contains(&self.eps_start),
            "eps_start must be in [0, 1]",
        )?;
        check(
            (0.0..=1.0).contains(&self.eps_end),
            "eps_end must be in [0, 1]",
        )?;
        check(self.target_sync >= 1, "target_sync must be >= 1")?;
        check(
            self.buffer_size >= self.batch_size.max(1),
            "buffer_size must be >= batch_size",
        )?;
        check(self.update_every >= 1, "update_every must be >= 1")?;
        check(
            self.updates_per_round >= 1,
            "updates_per_round must be >= 1",
        )?;
        check(self.batch_size >= 1, "batch_size must be >= 1")?;
        check(self.specs_per_batch >= 1, "specs_per_batch must be >= 1")?;
        check((1..=64).contains(&self.n_step), "n_step must be in 1..=64")?;
        check(
            self.huber_delta.is_finite() && self.huber_delta > 0.0,
            "huber_delta must be > 0",
        )?;
        check(
            self.grad_clip.is_finite() && self.grad_clip >= 0.0,
            "grad_clip must be >= 0",
        )?;
        check(
            self.curriculum.period >= 1,
            "curriculum.period must be >= 1",
        )?;
        if let Some(p) = &self.spec_priority {
            check(
                p.alpha.is_finite() && (0.0..=4.0).contains(&p.alpha),
                "spec_priority.alpha must be in [0, 4]",
            )?;
            check(
                (0.0..=1.0).contains(&p.uniform),
                "spec_priority.uniform must be in [0, 1]",
            )?;
        }
        check(
            self.enc_hidden >= 1 && self.enc_layers >= 1,
            "encoder sizes must be >= 1",
        )?;
        check(
            self.q_hidden >= 1 && self.q_layers >= 2,
            "q_hidden must be >= 1 and q_layers >= 2",
        )?;
        Ok(())
    }

    /// ε at an environment step (linear decay, then constant).
    pub fn epsilon(&self, step: usize) -> f64 {
        crate::learn::schedule::linear(self.eps_start, self.eps_end, self.eps_decay_steps, step)
    }

    /// Learning rate at an environment step (linear from `lr` to `lr_end` over `total_steps`).
    pub fn learning_rate(&self, step: usize) -> f64 {
        match self.lr_end {
            Some(end) => crate::learn::schedule::linear(self.lr, end, self.total_steps, step),
            None => self.lr,
        }
    }

    /// The logic agent's model of this configuration for a vocabulary of `vocab_size` tokens,
    /// observations of `state_dim` values and `n_actions` actions.
    pub fn logic_model(
        &self,
        vocab_size: usize,
        state_dim: usize,
        n_actions: usize,
    ) -> LogicQConfig {
        LogicQConfig {
            encoder: SpecEncoderConfig {
                vocab_size,
                hidden: self.enc_hidden,
                layers: self.enc_layers,
            },
            state_dim,
            n_actions,
            hidden: self.q_hidden,
            layers: self.q_layers,
        }
    }

    /// The configuration as pretty JSON (saved with each run and inside checkpoints).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Reads a configuration from JSON (missing fields take their defaults) and validates it.
    pub fn from_json(text: &str) -> Result<Self> {
        let cfg: Self = serde_json::from_str(text).map_err(|e| Error::Config(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_round_trips() {
        let cfg = TrainConfig::default();
        cfg.validate().unwrap();
        let back = TrainConfig::from_json(&cfg.to_json()).unwrap();
        assert_eq!(cfg, back);
    }

    #[test]
    fn every_limit_is_checked_and_named() {
        for (name, limit, _) in LIMITS {
            let mut v = serde_json::to_value(TrainConfig::default()).unwrap();
            v[name] = serde_json::json!(limit);
            if name == "batch_size" || name == "specs_per_batch" {
                v["buffer_size"] = serde_json::json!(limit);
            }
            let at: TrainConfig = serde_json::from_value(v.clone()).unwrap();
            at.validate()
                .unwrap_or_else(|e| panic!("{name} at its limit: {e}"));
            v[name] = serde_json::json!(limit + 1);
            let over: TrainConfig = serde_json::from_value(v).unwrap();
            let e = over.validate().unwrap_err().to_string();
            assert!(
                e.contains(&format!(
                    "{name} = {} is more than the {limit} allowed",
                    limit + 1
                )),
                "{e}"
            );
        }
    }

    #[test]
    fn bad_values_are_rejected() {
        let bad = [
            TrainConfig {
                gamma: 1.0,
                ..Default::default()
            },
            TrainConfig {
                lr: 0.0,
                ..Default::default()
            },
            TrainConfig {
                eps_end: 1.5,
                ..Default::default()
            },
            TrainConfig {
                n_step: 0,
                ..Default::default()
            },
            TrainConfig {
                batch_size: 0,
                ..Default::default()
            },
            TrainConfig {
                buffer_size: 4,
                ..Default::default()
            },
            TrainConfig {
                target_sync: 0,
                ..Default::default()
            },
        ];
        for cfg in bad {
            assert!(cfg.validate().is_err(), "{cfg:?}");
        }
    }

    #[test]
    fn partial_json_takes_defaults() {
        let cfg = TrainConfig::from_json(r#"{"gamma": 0.9, "n_step": 3}"#).unwrap();
        assert_eq!(cfg.gamma, 0.9);
        assert_eq!(cfg.n_step, 3);
        assert_eq!(cfg.batch_size, TrainConfig::default().batch_size);
    }
}
