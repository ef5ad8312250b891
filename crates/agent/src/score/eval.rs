//! Evaluation against the exact oracle: greedy policies as tables cell → action, for many
//! specifications at once (one batched encoder pass and one `q_pairs` over all cells), their exact and
//! normalised scores ([`morl_env::Oracle::scores`]), the mean sampled episode score
//! ([`morl_env::sample_score`], as the paper plots), state values for heat maps, and the raw
//! encodings (t-SNE, interpolation figures).

use burn::tensor::{Device, Tensor, TensorData};
use morl_env::{NavEnv, ObsKind, Oracle, Scores};
use serde::{Deserialize, Serialize};
use spec_lang::{Spec, Vocab};

use crate::learn::train::BaselineTrainer;
use crate::nets::host::argmax_rows;
use crate::nets::model::{BatchedQ, LogicQ, PlainQ, WeightQ};
use crate::{Error, Result};

/// The environment with another observation kind (same map, objectives, slip and horizon).
pub fn env_with_obs(env: &NavEnv, obs: ObsKind) -> Result<NavEnv> {
    if env.obs_kind() == obs {
        return Ok(env.clone());
    }
    Ok(NavEnv::new(env.map().clone(), env.n_objectives(), obs)?
        .with_slip(env.slip())?
        .with_horizon(env.horizon())?)
}

/// Observation of every cell, row-major `[n_cells × obs_size]`.
pub fn observation_table(env: &NavEnv) -> Vec<f32> {
    let s = env.obs_size();
    let mut obs = vec![0.0f32; env.n_cells() * s];
    for (c, row) in obs.chunks_exact_mut(s).enumerate() {
        env.observe_cell(c, row);
    }
    obs
}

/// Specifications per encoder/Q-network pass (bounds the memory of one pass).
const CHUNK: usize = 64;

/// One evaluation of one specification. The field names are the stable metric names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    /// Environment step of the agent when evaluated.
    pub step: usize,
    /// The specification's canonical text.
    pub spec: String,
    /// Mean sampled episode score of the greedy policy (the paper's measure).
    pub sampled: f64,
    /// Exact expected episode score of the greedy policy.
    pub exact: f64,
    /// `(exact − random) / (optimum − random)`: 1 optimal, 0 random.
    pub normalised: f64,
    /// Best expected score (time-dependent optimal policy).
    pub optimum: f64,
    /// Expected score of the uniform-random policy.
    pub random: f64,
}

/// Mean, median and minimum of the normalised scores of a set of records.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of records.
    pub n: usize,
    /// Mean normalised score.
    pub mean: f64,
    /// Median normalised score.
    pub median: f64,
    /// Minimum normalised score.
    pub min: f64,
    /// Mean sampled score.
    pub sampled: f64,
}

/// Summary of the normalised scores of `records` (zeros for none).
pub fn summarise(records: &[EvalRecord]) -> Summary {
    let n = records.len();
    if n == 0 {
        return Summary {
            n,
            mean: 0.0,
            median: 0.0,
            min: 0.0,
            sampled: 0.0,
        };
    }
    let mut v: Vec<f64> = records.iter().map(|r| r.normalised).collect();
    v.sort_by(f64::total_cmp);
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    Summary {
        n,
        mean: v.iter().sum::<f64>() / n as f64,
        median,
        min: v[0],
        sampled: records.iter().map(|r| r.sampled).sum::<f64>() / n as f64,
    }
}

/// One record per (spec, policy) pair at `step`, from `score`, which gives the oracle's scores
/// and the sampled score of pair `i` (shared by every scoring path).
pub(crate) fn records<P>(
    specs: &[Spec],
    policies: &[P],
    step: usize,
    mut score: impl FnMut(usize, &Spec, &P) -> Result<(Scores, f64)>,
) -> Result<Vec<EvalRecord>> {
    if specs.len() != policies.len() {
        return Err(Error::Input("one policy per specification".into()));
    }
    specs
        .iter()
        .zip(policies)
        .enumerate()
        .map(|(i, (spec, policy))| {
            let (s, sampled) = score(i, spec, policy)?;
            Ok(EvalRecord {
                step,
                spec: spec.to_string(),
                sampled,
                exact: s.value,
                normalised: s.normalised,
                optimum: s.optimum,
                random: s.random,
            })
        })
        .collect()
}

/// Scores given greedy policies (one table cell → action per specification) with the oracle;
/// `episodes` sampled episodes per spec (0 skips sampling: `sampled` is then NaN).
pub fn score_policies(
    env: &NavEnv,
    oracle: &Oracle,
    specs: &[Spec],
    policies: &[Vec<usize>],
    step: usize,
    episodes: usize,
    seed: u64,
) -> Result<Vec<EvalRecord>> {
    records(specs, policies, step, |i, spec, policy| {
        let s = oracle.try_scores(spec, policy)?;
        let sampled = if episodes == 0 {
            f64::NAN
        } else {
            let rewards = oracle.spec_rewards(spec);
            morl_env::sample_score(env, &rewards, policy, episodes, seed.wrapping_add(i as u64))
        };
        Ok((s, sampled))
    })
}

/// The environment whose observation size matches a network's state input.
fn env_for_state_dim(env: &NavEnv, state_dim: usize) -> Result<NavEnv> {
    for kind in [
        env.obs_kind(),
        ObsKind::OneHot,
        ObsKind::Coords,
        ObsKind::OneHotCoords,
    ] {
        let e = env_with_obs(env, kind)?;
        if e.obs_size() == state_dim {
            return Ok(e);
        }
    }
    Err(Error::Input(format!(
        "no observation kind of this environment has {state_dim} values"
    )))
}

/// Evaluator of a logic-conditioned model in one environment.
pub struct LogicEval {
    model: LogicQ,
    env: NavEnv,
    vocab: Vocab,
    device: Device,
    states: Tensor<2>,
    n_cells: usize,
    n_actions: usize,
}

impl LogicEval {
    /// An evaluator of `model` in `env` (observations adapted to the model's state input).
    pub fn new(model: LogicQ, env: &NavEnv, vocab: &Vocab, device: &Device) -> Result<Self> {
        let env = env_for_state_dim(env, model.q.state_dim())?;
        let obs = observation_table(&env);
        let n_cells = env.n_cells();
        let states =
            Tensor::<2>::from_data(TensorData::new(obs, [n_cells, env.obs_size()]), device);
        Ok(Self {
            n_actions: env.n_actions(),
            model,
            env,
            vocab: vocab.clone(),
            device: device.clone(),
            states,
            n_cells,
        })
    }

    /// The environment (with the model's observation kind).
    pub fn env(&self) -> &NavEnv {
        &self.env
    }

    /// Encodings `[M, C]` of token sequences.
    fn encode_tokens(&self, tokens: &[Vec<u32>]) -> Tensor<2> {
        self.model.encode_specs(tokens, &self.device)
    }

    fn tokens(&self, specs: &[Spec]) -> Result<Vec<Vec<u32>>> {
        Ok(specs
            .iter()
            .map(|s| self.vocab.encode_spec(s))
            .collect::<std::result::Result<Vec<_>, _>>()?)
    }

    /// Q-tables of many specifications: per spec, row-major `[n_cells × n_actions]`.
    pub fn q_tables(&self, specs: &[Spec]) -> Result<Vec<Vec<f32>>> {
        let tokens = self.tokens(specs)?;
        let per = self.n_cells * self.n_actions;
        let mut out = Vec::with_capacity(specs.len());
        for chunk in tokens.chunks(CHUNK) {
            let enc = self.encode_tokens(chunk);
            let q = self.model.q_values_pairs(self.states.clone(), enc);
            out.extend(q.chunks_exact(per).map(<[f32]>::to_vec));
        }
        Ok(out)
    }

    /// Greedy policies (cell → action) of many specifications at once.
    pub fn policies(&self, specs: &[Spec]) -> Result<Vec<Vec<usize>>> {
        Ok(self
            .q_tables(specs)?
            .iter()
            .map(|q| argmax_rows(q, self.n_actions))
            .collect())
    }

    /// State values `max_a Q(s, a)` of every cell under a specification (heat maps).
    pub fn state_values(&self, spec: &Spec) -> Result<Vec<f32>> {
        let q = self.q_tables(std::slice::from_ref(spec))?.remove(0);
        Ok(q.chunks_exact(self.n_actions)
            .map(|r| r.iter().copied().fold(f32::NEG_INFINITY, f32::max))
            .collect())
    }

    /// The encodings of source texts (tokenised as written, so redundant parentheses count), one
    /// vector of `C` values per text (t-SNE figure).
    pub fn encodings(&self, texts: &[String]) -> Result<Vec<Vec<f32>>> {
        let tokens = texts
            .iter()
            .map(|t| self.vocab.encode(t))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        let mut out = Vec::with_capacity(texts.len());
        for chunk in tokens.chunks(CHUNK) {
            let enc = self.encode_tokens(chunk);
            let c = enc.dims()[1];
            let v = crate::nets::host::to_host(enc);
            out.extend(v.chunks_exact(c).map(<[f32]>::to_vec));
        }
        Ok(out)
    }

    /// State values `max_a Q(s, a)` of every cell under an arbitrary encoding vector (e.g. an
    /// interpolation between two specs' encodings).
    pub fn values_from_encoding(&self, enc: &[f32]) -> Vec<f32> {
        let enc =
            Tensor::<2>::from_data(TensorData::new(enc.to_vec(), [1, enc.len()]), &self.device);
        let q = self.model.q_values_pairs(self.states.clone(), enc);
        q.chunks_exact(self.n_actions)
            .map(|r| r.iter().copied().fold(f32::NEG_INFINITY, f32::max))
            .collect()
    }

    /// Evaluates many specifications: greedy policies, oracle scores, `episodes` sampled episodes each.
    pub fn evaluate(
        &self,
        specs: &[Spec],
        oracle: &Oracle,
        step: usize,
        episodes: usize,
        seed: u64,
    ) -> Result<Vec<EvalRecord>> {
        let policies = self.policies(specs)?;
        score_policies(&self.env, oracle, specs, &policies, step, episodes, seed)
    }
}

/// Greedy policy (cell → action) of a plain single-spec network.
pub fn plain_policy(model: &PlainQ, env: &NavEnv, device: &Device) -> Result<Vec<usize>> {
    let env = env_for_state_dim(env, model.q.state_dim())?;
    let states = Tensor::<2>::from_data(
        TensorData::new(observation_table(&env), [env.n_cells(), env.obs_size()]),
        device,
    );
    Ok(model.greedy(states))
}

/// Greedy policies of every network of a batched set of single-spec networks.
pub fn batched_policies(
    model: &BatchedQ,
    env: &NavEnv,
    device: &Device,
) -> Result<Vec<Vec<usize>>> {
    let n = model.n_nets();
    let s = model
        .weights
        .first()
        .map_or(0, |w| w.shape().dims::<3>()[1]);
    let env = env_for_state_dim(env, s)?;
    let cells = env.n_cells();
    let obs = observation_table(&env);
    let mut all = Vec::with_capacity(n * obs.len());
    for _ in 0..n {
        all.extend_from_slice(&obs);
    }
    let states = Tensor::<3>::from_data(TensorData::new(all, [n, cells, s]), device);
    let flat = model.greedy(states);
    Ok(flat.chunks_exact(cells).map(<[usize]>::to_vec).collect())
}

/// Evaluates every baseline of a batched trainer on its own specification with the oracle.
pub fn evaluate_baselines(
    trainer: &BaselineTrainer<NavEnv>,
    oracle: &Oracle,
    episodes: usize,
    seed: u64,
) -> Result<Vec<EvalRecord>> {
    let env = trainer.env();
    let policies = batched_policies(&trainer.model(), env, trainer.device())?;
    score_policies(
        env,
        oracle,
        trainer.conditioning().specs(),
        &policies,
        trainer.step(),
        episodes,
        seed,
    )
}

/// Greedy policies of a weight-conditioned (linear) model for many weight vectors.
pub fn weight_policies(
    model: &WeightQ,
    env: &NavEnv,
    weights: &[Vec<f32>],
    device: &Device,
) -> Result<Vec<Vec<usize>>> {
    let env = env_for_state_dim(env, model.q.state_dim())?;
    let cells = env.n_cells();
    let k = env.n_objectives();
    if weights.iter().any(|w| w.len() != k) {
        return Err(Error::Input(format!("weight vectors must have {k} values")));
    }
    let states = Tensor::<2>::from_data(
        TensorData::new(observation_table(&env), [cells, env.obs_size()]),
        device,
    );
    let mut out = Vec::with_capacity(weights.len());
    for chunk in weights.chunks(CHUNK) {
        let w = Tensor::<2>::from_data(TensorData::new(chunk.concat(), [chunk.len(), k]), device);
        let flat = model.greedy_pairs(states.clone(), w);
        out.extend(flat.chunks_exact(cells).map(<[usize]>::to_vec));
    }
    Ok(out)
}

/// The 0/1 weight vector of a conjunction of soft maximisations (`o1 & o3` → `[1, 0, 1]`), as in the
/// paper's linear-agent comparison; `None` for any other specification.
pub fn linear_weights(spec: &Spec, n_objectives: usize) -> Option<Vec<f32>> {
    fn walk(s: &Spec, w: &mut [f32]) -> bool {
        match s {
            Spec::Obj(i) if *i >= 1 && *i <= w.len() => {
                w[*i - 1] = 1.0;
                true
            }
            Spec::And(a, b) => walk(a, w) && walk(b, w),
            _ => false,
        }
    }
    let mut w = vec![0.0; n_objectives];
    walk(spec, &mut w).then_some(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(n: f64) -> EvalRecord {
        EvalRecord {
            step: 0,
            spec: "o1".into(),
            sampled: 1.0,
            exact: 1.0,
            normalised: n,
            optimum: 1.0,
            random: 0.0,
        }
    }

    #[test]
    fn summary_mean_median_min() {
        let s = summarise(&[rec(0.5), rec(1.0), rec(0.0), rec(0.9)]);
        assert_eq!(s.n, 4);
        assert!((s.mean - 0.6).abs() < 1e-12);
        assert!((s.median - 0.7).abs() < 1e-12);
        assert_eq!(s.min, 0.0);
        assert_eq!(summarise(&[]).n, 0);
    }

    #[test]
    fn linear_weights_of_soft_conjunctions() {
        let s = spec_lang::parse("o1 & o3").unwrap();
        assert_eq!(linear_weights(&s, 3), Some(vec![1.0, 0.0, 1.0]));
        assert_eq!(
            linear_weights(&spec_lang::parse("o1 | o3").unwrap(), 3),
            None
        );
        assert_eq!(
            linear_weights(&spec_lang::parse("o2 >= .5").unwrap(), 3),
            None
        );
    }
}
