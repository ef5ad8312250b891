//! The successor-feature learner: TD learning of K policies' successor features over the
//! reward alphabet, on the state-action pairs the replay draws.
//!
//! Every experienced transition is counted as it happens (its reward vector's symbol, new symbols
//! joining the alphabet as they are met, and the next observation, or the end of the episode when
//! it terminated). A learning step takes the replayed pairs `(s, a)` and, for every policy `k` at
//! once (off-policy, as in Barreto et al.'s SFQL), moves `ψ_k(s, a)` towards its expected TD target
//! over the outcomes experienced from `(s, a)`:
//! `ψ_k(s, a) ← ψ_k(s, a) + α (Σ_o p̂_o (e(r_o) + γ ψ_k(s'_o, a'_k)) − ψ_k(s, a))`, with
//! `a'_k = argmax_a ψ_k(s'_o, a) · w_k` (policy `k` is greedy for its own spec's fingerprint `w_k`),
//! `p̂_o` the outcome's share of the pair's count and `e(r)` the one-hot of a reward's symbol; a
//! terminated outcome is not bootstrapped, a truncated one is. Averaging over the counted outcomes
//! rather than the one replayed removes the sampling noise of a stochastic world's targets, so the
//! step size can stay large (`α = 1` is the default) and the features converge in far fewer
//! updates. The own values `Q_k(s, a) = ψ_k(s, a) · w_k` are kept beside the features, updated by
//! the same deltas.

use burn::tensor::Device;
use serde::{Deserialize, Serialize};
use spec_lang::Spec;

use crate::learn::update::{Learn, PairBatch};
use crate::nets::successor::{SeenOutcome, SfModel};
use crate::{Error, Result};

/// The successor-feature agent's own settings (the loop's settings are its `TrainConfig`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SfGpiConfig {
    /// The number `K` of policies: the first `K` training specifications (each policy greedy for
    /// one of them).
    pub policies: usize,
    /// The share of episodes run under one of the policies' own specifications (drawn uniformly
    /// among them); the others run under a training specification drawn uniformly from all.
    pub policy_episodes: f64,
    /// Whether the behaviour takes, at an observation met before, an action never taken there
    /// before the greedy one, and breaks ties among greedy actions by the observation and step
    /// (off: ties go to the lowest action).
    pub try_untried: bool,
    /// The most distinct reward vectors the alphabet may hold; a world emitting more is refused.
    pub alphabet_cap: usize,
    /// The step size `α` of a TD update towards the expected target.
    pub step_size: f64,
    /// The discount of the features (and of the GPI values that rank actions).
    pub gamma: f64,
    /// Transitions per learning step.
    pub batch_size: usize,
    /// Environment steps between learning steps.
    pub update_every: usize,
    /// The exploration rate ε the behaviour decays to (over `train.eps_decay_steps`, from
    /// `train.eps_start`). The features are learned off-policy, so exploring more costs the
    /// answers nothing and finds more of the world (the ports' pickups).
    pub eps_end: f64,
}

impl Default for SfGpiConfig {
    fn default() -> Self {
        Self {
            policies: 50,
            policy_episodes: 0.5,
            try_untried: true,
            alphabet_cap: 4096,
            step_size: 1.0,
            gamma: 0.95,
            batch_size: 32,
            update_every: 1,
            eps_end: 0.05,
        }
    }
}

impl SfGpiConfig {
    /// The loop settings of this agent's runs: `base` with this agent's discount, batch size,
    /// update period and final exploration rate, and one-step replay windows (the learner reads
    /// only each window's first pair, so longer ones would be built for nothing).
    pub fn train_config(
        &self,
        base: &crate::learn::config::TrainConfig,
    ) -> crate::learn::config::TrainConfig {
        crate::learn::config::TrainConfig {
            gamma: self.gamma,
            batch_size: self.batch_size,
            update_every: self.update_every,
            n_step: 1,
            eps_end: self.eps_end,
            ..base.clone()
        }
    }

    /// Checks the ranges; the message names the field.
    ///
    /// # Errors
    /// A message naming the first field out of range.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if self.policies == 0 {
            return Err("policies must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.policy_episodes) {
            return Err(format!(
                "policy_episodes must be in [0, 1], not {}",
                self.policy_episodes
            ));
        }
        if self.alphabet_cap == 0 {
            return Err("alphabet_cap must be at least 1".into());
        }
        if !(self.step_size > 0.0 && self.step_size <= 1.0) {
            return Err(format!(
                "step_size must be in (0, 1], not {}",
                self.step_size
            ));
        }
        if !(self.gamma > 0.0 && self.gamma < 1.0) {
            return Err(format!("gamma must be in (0, 1), not {}", self.gamma));
        }
        if !(0.0..=1.0).contains(&self.eps_end) {
            return Err(format!("eps_end must be in [0, 1], not {}", self.eps_end));
        }
        if self.batch_size == 0 || self.update_every == 0 {
            return Err("batch_size and update_every must be at least 1".into());
        }
        Ok(())
    }
}

/// The successor-feature learner: the model and the step-size settings.
pub struct SfLearner {
    model: SfModel,
    /// The agent's settings as the learner acts on them (its step size and discount among
    /// them), kept in its checkpoints so that a resume with other ones is refused.
    settings: SfGpiConfig,
    last_q: Option<f32>,
}

impl SfLearner {
    /// A fresh learner of `policies`' successor features in a world of `n_objectives`
    /// objectives, `n_actions` actions and observations of `obs_dim` values.
    ///
    /// # Errors
    /// [`Error::Input`] / [`Error::Config`] for no policies, a policy beyond the objectives, or
    /// settings out of range.
    pub fn new(
        cfg: &SfGpiConfig,
        policies: &[Spec],
        n_objectives: usize,
        n_actions: usize,
        obs_dim: usize,
    ) -> Result<Self> {
        cfg.validate().map_err(Error::Config)?;
        Ok(Self {
            model: SfModel::new(n_objectives, n_actions, obs_dim, policies, cfg.alphabet_cap)?,
            settings: cfg.clone(),
            last_q: None,
        })
    }

    /// A learner continuing `model` (a warm start's) with `cfg`'s step size and discount.
    ///
    /// # Errors
    /// [`Error::Config`] for settings out of range.
    pub fn from_model(model: SfModel, cfg: &SfGpiConfig) -> Result<Self> {
        cfg.validate().map_err(Error::Config)?;
        Ok(Self {
            model,
            settings: cfg.clone(),
            last_q: None,
        })
    }

    /// The model being learned (no copy).
    pub fn sf(&self) -> &SfModel {
        &self.model
    }
}

impl Learn for SfLearner {
    type Conds = ();
    type Model = SfModel;

    fn observe(
        &mut self,
        obs: &[f32],
        action: usize,
        reward: &[f32],
        next_obs: &[f32],
        terminated: bool,
    ) -> Result<()> {
        self.model
            .experience(obs, action, reward, next_obs, terminated)
    }

    fn learn(&mut self, batch: &PairBatch, _: &()) -> Result<f32> {
        let m = &mut self.model;
        let (k, a_n, od) = (m.n_policies(), m.n_actions, m.obs_dim());
        let ka = k * a_n;
        let d = m.alphabet.len();
        let (alpha, gamma) = (self.settings.step_size as f32, self.settings.gamma as f32);
        let mut target = vec![0f32; d * k];
        let mut dq = vec![0f32; k];
        let mut sq = vec![0f32; k];
        let mut best = vec![0usize; k];
        let mut seen: Vec<SeenOutcome> = Vec::new();
        let (mut loss, mut q_sum) = (0f64, 0f64);
        let b_n = batch.actions.len();
        for (state, &a) in batch.states.chunks_exact(od).zip(&batch.actions) {
            // Every replayed state was counted when it was experienced.
            let Some(row) = m.row(state) else {
                continue;
            };
            let (outcomes, total) = m.seen(row, a);
            if total == 0 {
                continue;
            }
            seen.clear();
            seen.extend_from_slice(outcomes);
            // The expected target `[d × K]`: each outcome's symbol, and each policy's features
            // at its next observation under the policy's own greedy action.
            target.fill(0.0);
            for o in &seen {
                let p_o = o.count as f32 / total as f32;
                for t in &mut target[o.symbol as usize * k..(o.symbol as usize + 1) * k] {
                    *t += p_o;
                }
                if o.next == SeenOutcome::END {
                    continue;
                }
                let r2 = o.next as usize;
                for (bp, qs) in best.iter_mut().zip(m.own_q(r2).chunks_exact(a_n)) {
                    *bp = argmax(qs);
                }
                let g = gamma * p_o;
                for (block, tj) in m.psi(r2).chunks_exact(ka).zip(target.chunks_exact_mut(k)) {
                    for (p, (t, &bp)) in tj.iter_mut().zip(&best).enumerate() {
                        *t += g * block[bp * k + p];
                    }
                }
            }
            let ka_want = d * ka;
            let psi = &mut m.psi[row];
            if psi.len() < ka_want {
                psi.resize(ka_want, 0.0);
            }
            // For each symbol, every policy's entry of action `a`: contiguous, as are their
            // targets, weights and accumulators.
            dq.fill(0.0);
            sq.fill(0.0);
            for j in 0..d {
                let base = j * ka + a * k;
                let entries = &mut psi[base..base + k];
                let (tj, wj) = (
                    &target[j * k..(j + 1) * k],
                    &m.weights_t[j * k..(j + 1) * k],
                );
                for ((((e, &t), &w), dqp), sqp) in entries
                    .iter_mut()
                    .zip(tj)
                    .zip(wj)
                    .zip(dq.iter_mut())
                    .zip(sq.iter_mut())
                {
                    let err = t - *e;
                    let old = *e;
                    *e += alpha * err;
                    // The change as stored (rounded), so that the own values stay `ψ · w`.
                    *dqp += (*e - old) * w;
                    *sqp += err * err;
                }
            }
            loss += sq.iter().map(|&x| f64::from(x)).sum::<f64>();
            let q = &mut m.q[row * ka..(row + 1) * ka];
            for (p, &dqp) in dq.iter().enumerate() {
                q_sum += f64::from(q[p * a_n + a]);
                q[p * a_n + a] += dqp;
            }
        }
        let rows = (b_n * k).max(1) as f64;
        self.last_q = Some((q_sum / rows) as f32);
        Ok((loss / rows) as f32)
    }
    fn set_lr(&mut self, _lr: f64) {
        // The step sizes are the learner's own (by visit counts); the loop's schedule is for the
        // gradient learners.
    }
    fn lr(&self) -> f64 {
        f64::from(self.settings.step_size as f32)
    }
    fn sync_target(&mut self) {
        // Tabular TD bootstraps from the current features: there is no target copy.
    }
    fn last_q(&self) -> Option<f32> {
        self.last_q
    }
    fn last_condition_td(&self) -> &[f32] {
        &[]
    }
    fn set_parallel(&mut self, _parallel: bool) {}
    fn model(&self) -> SfModel {
        self.model.clone()
    }
    /// The model, and the agent's settings as JSON where a DQN learner keeps its target network.
    fn save(&self) -> Result<[Vec<u8>; 3]> {
        let settings = serde_json::to_vec(&self.settings)
            .map_err(|e| Error::Checkpoint(format!("the sf settings: {e}")))?;
        Ok([self.model.to_bytes(), settings, Vec::new()])
    }
    fn restore(&mut self, model: &[u8], settings: &[u8], _: &[u8], _: &Device) -> Result<()> {
        // Checkpoints written before the settings were kept have none to compare.
        if !settings.is_empty() {
            let saved: SfGpiConfig = serde_json::from_slice(settings)
                .map_err(|e| Error::Checkpoint(format!("the saved sf settings: {e}")))?;
            let differ = settings_differ(&saved, &self.settings);
            if !differ.is_empty() {
                return Err(Error::Checkpoint(format!(
                    "the checkpoint was written with other sf settings: {}",
                    differ.join(", ")
                )));
            }
        }
        let m = SfModel::from_bytes(model)?;
        if m.n_policies() != self.model.n_policies()
            || m.n_actions() != self.model.n_actions()
            || m.obs_dim() != self.model.obs_dim()
            || m.n_objectives() != self.model.n_objectives()
            || m.policy_specs() != self.model.policy_specs()
        {
            return Err(Error::Checkpoint(
                "the saved successor features are of other policies or another world".into(),
            ));
        }
        self.model = m;
        Ok(())
    }
}

/// The settings in which `saved` and `this` differ, as `name saved (saved), this (this run)`.
fn settings_differ(saved: &SfGpiConfig, this: &SfGpiConfig) -> Vec<String> {
    let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) =
        (serde_json::to_value(saved), serde_json::to_value(this))
    else {
        return Vec::new();
    };
    a.iter()
        .filter(|(k, v)| b.get(k.as_str()) != Some(v))
        .map(|(k, v)| {
            let now = b.get(k.as_str()).map_or("none".into(), ToString::to_string);
            format!("{k} {v} (saved), {now} (this run)")
        })
        .collect()
}

/// The first index of the largest value.
pub(crate) fn argmax(v: &[f32]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}
