//! The one training configuration shared by every trainer of this crate.
//!
//! Every setting of a run lives in [`TrainConfig`]; it is serialisable so that each run saves it beside
//! its results and checkpoints. The defaults were chosen by measuring the learned policies with the exact
//! oracle of `morl-env` on the 12×12 / 3-objective world (see `examples/tune.rs` and the crate report).
//!
//! Measured (seed 0, `spec_set(3, 50_000, 0)`, first 100 test specs, mean / median normalised score):
//!
//! | configuration | 20k | 50k | 100k |
//! |---|---|---|---|
//! | paper-like: γ .95, lr 5e-4, target 250, ε over 40k, 1-step, batch 32 × 8 | .16 / .14 | – | – |
//! | γ .9, lr 1e-3, target 100, 3-step, ε over 10k, no curriculum | .23 / .18 | .52 / .62 | – |
//! | same, batch 128 × 8 | .33 / .31 | – | – |
//! | same, batch 32 × 32 specs (4× slower per update) | .47 / .51 | – | – |
//! | batch 128, lr 2e-3 → 2e-4, no curriculum | .44 / .48 | .80 / .91 | .87 / .97 |
//! | batch 128, lr 2e-3 → 2e-4, curriculum (paper's) | .47 / .56 | .81 / .92 | .88 / .96 |
//! | same, batch 256 × 8 | .51 / .61 | .78 / .94 | .87 / .97 |
//! | same as batch 128 with γ .8 (seed 0) | .59 / .77 | .83 / .93 | .90 / .97 |
//! | same, seed 1 | .46 / .52 | .82 / .93 | .87 / .95 |
//! | same, seed 1, lr_end 2e-5 | .47 / .47 | – | .88 / .96 |
//! | **default**: γ .8 and 16 specs per batch (seed 1; ≈ 1.9× the time per update) | .78 / .89 | – | **.90 / .98** |
//! | the default on the host-side learner, seed 0 (`experiments zero-shot`) | .73 / .81 | .88 / .94 | .90 / .95 |
//! | same with `updates_per_round` 2 (twice the updates, twice the learning time) | .84 / .91 | .90 / .96 | .94 / .98 |
//! | the default, a later build (same numerics), seeds 0 / 1 / 2 | .74 / .87, .74 / .86, .75 / .84 | .88 / .93, .85 / .93, .85 / .91 | .91 / .95, .91 / .96, .89 / .96 |
//! | same build, `updates_per_round` 2 with `specs_per_batch` 8 (about the same arithmetic per step), seeds 0 / 1 | .79 / .85, .74 / .82 | .87 / .95, .87 / .94 | .93 / .97, .93 / .97 |
//! | same build, batch 64 × 16 specs, `updates_per_round` 2 (≈ 1.8× the time of the row above), seeds 0 / 1 | – | – | .925 / .965, .926 / .966 |
//! | same build, `target_sync` 50, seeds 0 / 1 | – | – | .919 / .959, .919 / .961 |
//! | same build, learning rate 4e-3 → 4e-4, seeds 0 / 1 | – | – | .915 / .959, .920 / .971 |
//! | same build, learning rate 4e-3 → 4e-4 with 2 updates of 8 specs, seed 0 | – | – | .895 / .956 |
//!
//! The γ ceiling (greedy policy of the exact discounted optimal Q, `tune --ceiling`) is .996 mean at
//! γ .9, .987 at γ .8 and ≈ 1 at .95–.98, so γ is chosen for learnability, not for the ceiling. The
//! normalised mean is dragged down by a few near-degenerate specs whose optimum is within a point of
//! the random policy (any imperfection there scores far below 0); the median is robust to them.
//!
//! On the larger worlds the levers rank differently. The curriculum agent of `experiments grid`'s
//! panels at their 50k steps (50 test specs, mean normalised, seed 0 unless stated); on 20×20 / 6
//! the γ ceiling is .972 mean at γ .8 (.989 at .9, .997 at .95), so the panel's gap is learning:
//!
//! | change from the default | 12×12 / 4 | 12×12 / 6 | 20×20 / 2 | 20×20 / 4 | 20×20 / 6 (seeds 0 / 1 / 2) |
//! |---|---|---|---|---|---|
//! | none (`updates_per_round` 1, γ .8) | .816 | .784 | .841 | .726 | .678 / .710 / .691 (mean .693) |
//! | `updates_per_round` 2 (twice the updates per environment step) | .870 | .822 | .887 | .791 | .783 / .751 / .745 (mean .760) |
//! | `updates_per_round` 4 | – | – | – | – | .809 / .812 / .804 (mean .808) |
//! | `updates_per_round` 4 over 150k steps (about 12× the default's CPU time; later build), at 25k / 50k / 75k / 100k / 125k / 150k | – | – | – | – | .717 / .763 / .823 / .847 / .849 / .849 |
//! | state input one-hot cell and coordinates (`obs = "OneHotCoords"`) | – | – | – | – | .700 (slower early: .13 at 15k) |
//! | γ .9 | – | – | – | – | .650 |
//! | γ .95 | – | – | – | – | .590 |
//! | Q-network hidden width 256 | – | – | – | – | .735 |
//! | three times the steps, 150k (measured on the code before the host-side learner) | – | – | – | – | .773 (coordinates instead of one-hot: .761) |
//! | none, on the build with host-side optimiser values (same numerics as above, later session) | .840 | .805 | .807 | .763 | .715 / .714 / .735 (mean .722) |
//! | same build: `updates_per_round` 2 with `specs_per_batch` 8 (about the same arithmetic per environment step, ≈ 10% more time) | – | – | – | – | .725 / .741 / .749 (mean .738) |
//! | same build: `updates_per_round` 4 with `specs_per_batch` 4 | – | – | – | – | .710 |
//! | same build: constant learning rate (`lr_end` 2e-3) | – | – | – | – | .708 |
//! | same build: `target_sync` 250 | – | – | – | – | .683 |
//! | same build: ε decayed over 25k steps | – | – | – | – | .718 |
//! | same build: `n_step` 5 | – | – | – | – | .686 |
//! | same build: `target_sync` 50 | – | – | – | – | .753 / .664 / .695 (mean .704) |
//! | same build: `target_sync` 25 | – | – | – | – | .727 |
//! | same build: `target_sync` 50 with 2 updates of 8 specs | – | – | – | – | .729 |
//! | same build: learning rate 4e-3 → 4e-4 (no extra cost; `grid`'s default on 20×20 since, `by_size`) | .848 | .774 | .853 | .788 | .739 / .750 / .741 (mean .743) |
//! | same build: learning rate 4e-3 → 4e-4 with 2 updates of 8 specs | – | – | – | – | .714 / .737 / .741 (mean .731) |
//! | same build: `huber_delta` 10 | – | – | – | – | .702 |
//! | same build: `grad_clip` 0 (no clipping), or `buffer_size` 50k | – | – | – | – | .715 (the same run: the clip never acts, and 50k steps never fill either buffer) |
//! | same build: batch 64 (≈ 0.7× the time) | – | – | – | – | .692 / .729 (seeds 0 / 1) |
//! | same build: batch 64, `updates_per_round` 2 (≈ 1.4× the time) | – | – | – | – | .790 / .744 / .751 (mean .762) |
//! | same build: batch 64, 2 updates every 7 steps (`update_every` 7) | – | – | – | – | .745 / .720 (seeds 0 / 1) |
//! | same build: batch 64, 2 updates, `target_sync` 200 / 50 / learning rate 4e-3 | – | – | – | – | .740 / .741 / .733 |
//! | same build: batch 32, `updates_per_round` 4 (≈ 2.4× the time) | – | – | – | – | .745 |
//! | same build: batch 64 × 8 specs, `updates_per_round` 2 (512 rows per update) | – | – | – | – | .662 / .720 (seeds 0 / 1) |
//! | this build, at `grid`'s 20×20 default (learning rate 4e-3 → 4e-4): Q-network hidden width 256 (≈ 1.9× the time) | – | – | – | – | .777 / .730 / .743 (mean .750; width 128: .743) |
//! | same build and learning rate: width 256 with `updates_per_round` 2 (≈ 3.9× the time) | – | – | – | – | .793 |
//! | same build: relabelling specs drawn by TD error (`spec_priority`, α 1, 20% uniform) | – | – | – | – | .706 / .709 (seeds 0 / 1) |
//! | same build: the same, α .5, 50% uniform | – | – | – | – | .716 |
//! | same build: the same, α 1, 20% uniform, episodes drawn by TD error too | – | – | – | – | .634 |
//! | same build: the same, α 2, 10% uniform, episodes too | – | – | – | – | .702 |
//!
//! Trading specs per batch for updates at about the same cost per environment step (2 × 8 specs
//! instead of 1 × 16) gains a little on every seed measured: +.016 on the mean of 20×20 / 6's three
//! seeds, +.018 on 12×12 / 3's first two (the tables above), +.019 on a whole `zero-shot` run (seed
//! 0, the README), at 4–9% fewer environment steps per second. Twice the learning rate (4e-3 →
//! 4e-4) costs nothing and gains on every 20×20 panel (seed 0: +.046, +.025, +.024 with 2, 4, 6
//! objectives; on 20×20 / 6 every seed above every seed of the default, +.022 on the mean), but
//! not on 12×12 (+.008 with 4 objectives, −.031 with 6, +.005 on `zero-shot`'s 12×12 / 3), so
//! `experiments grid` uses it on its 20×20 panels only (`by_size`; the README has their three
//! seeds); with 2 × 8 specs it adds nothing on 20×20 / 6 and loses on 12×12 / 3 (.895 on seed
//! 0). The other schedule levers (constant learning
//! rate, slower or faster target, longer exploration, longer n-step windows, a wider Huber loss)
//! gain nothing beyond the seeds' spread. At 16 specs per batch, what the learning follows is the
//! number of gradient updates more than the rows in each: batch 64 learns about as well as 128 per
//! update at 0.7× its cost, and two updates of batch 64 as well as two of 128; with both halved (64
//! × 8, 512 rows) it learns less. An update's cost is a part per spec (the encoder's forward and
//! backward passes: about 0.36 ms a spec on 20×20 / 6 at the default, fitted to these runs' wall
//! times) and a part per row (about 3.7 µs), and a spec costs more the longer it is: on
//! `zero-shot`, whose 100k steps take the curriculum to the longest specs (a panel's 50k steps stop
//! half way) and whose 144 cells make a row cheaper, two updates of 64 × 16 take 1.8× the time of
//! two of 128 × 8 and score no better.
//!
//! Drawing the relabelling's specifications toward those with the largest TD errors (the
//! `spec_priority` section, in the spirit of prioritised level replay: each training spec scored
//! by the mean |TD error| of its rows in the last update that drew it) gains nothing on 20×20 / 6
//! at any strength measured, and drawing the episodes' specifications that way too loses.
//!
//! Twice the updates per environment step is the strongest lever measured there: it helps every
//! panel measured, and on 20×20 / 6 every seed scores above every seed of the default, at twice
//! the learning cost; four times gains less again (means over 3 seeds .693 → .760 → .808), and
//! four times over three times the steps levels off at .85 from 100k steps on. Coordinates
//! beside the one-hot cell change nothing measurable (one seed, within the seeds' spread). A longer horizon (γ) is worse on the whole, although the specs it was meant
//! for (reach the far column) do improve.
//!
//! Constants off the tenths grid (the encoder reads them by value, see `spec_lang::vocab`): at the
//! default, the agent trained on tenths scores .890 on the first 1000 tenths test specs and .873
//! on 1000 specs with constants in hundredths; trained on hundredths (`experiments zero-shot
//! --constant-steps 100`, an earlier build), .883 and .890 (seed 0).

use morl_env::ObsKind;
use serde::{Deserialize, Serialize};

use crate::encoder::SpecEncoderConfig;
use crate::model::LogicQConfig;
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
/// agent only; see [`crate::priority`]). Off by default: the paper samples uniformly.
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
        crate::schedule::linear(self.eps_start, self.eps_end, self.eps_decay_steps, step)
    }

    /// Learning rate at an environment step (linear from `lr` to `lr_end` over `total_steps`).
    pub fn learning_rate(&self, step: usize) -> f64 {
        match self.lr_end {
            Some(end) => crate::schedule::linear(self.lr, end, self.total_steps, step),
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
