//! Exact scoring of greedy policies in any tabular world ([`morl_env::TabularModel`]): policies
//! are asked for only on the states they reach ([`TabularOracle::reach`], one Q-network pass per
//! breadth-first layer for all specifications at once), then valued by backward induction.
//!
//! A spec's optimum and uniform-random value do not depend on the policy, so a [`Scorer`]
//! computes them once per specification and keeps them (shared by every thread that scores in
//! the same world).

use std::collections::HashMap;
use std::sync::Mutex;

use burn::tensor::{Device, Tensor, TensorData};
use morl_env::{ReachedPolicy, Scalarisation, Scores, TabularModel, TabularOracle, Weighted};
use spec_lang::{CompiledSpec, Spec, Vocab};

use crate::nets::host::{argmax_rows, to_host};
use crate::nets::model::{BatchedQ, LogicQ, PlainQ, WeightQ};
use crate::nets::successor::SfModel;
use crate::score::record::{EvalRecord, records};
use crate::{Error, Result};

/// Specifications per encoder/Q-network pass (bounds the memory of one pass).
const CHUNK: usize = 64;

/// A tabular world with its exact oracle and the optimum / random value of every specification
/// scored so far.
pub struct Scorer<M: TabularModel> {
    model: M,
    oracle: TabularOracle,
    refs: Mutex<HashMap<String, (f64, f64)>>,
}

impl<M: TabularModel> Scorer<M> {
    /// The scorer of `model` (builds its [`TabularOracle`]).
    pub fn new(model: M) -> Result<Self> {
        Ok(Self {
            oracle: TabularOracle::new(&model)?,
            model,
            refs: Mutex::new(HashMap::new()),
        })
    }

    /// The oracle.
    pub fn oracle(&self) -> &TabularOracle {
        &self.oracle
    }

    /// The world.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// `(optimum, random)` of a specification (computed once).
    pub fn refs(&self, spec: &Spec) -> Result<(f64, f64)> {
        self.refs_of(spec.to_string(), &CompiledSpec::new(spec))
    }

    /// `(optimum, random)` of the weighted sum `w · r` (computed once per weight vector).
    ///
    /// # Errors
    /// [`Error::Input`] if `w` does not have one weight per objective.
    pub fn weighted_refs(&self, w: &[f32]) -> Result<(f64, f64)> {
        self.check_weights(w)?;
        self.refs_of(format!("weights {w:?}"), &Weighted(w))
    }

    fn check_weights(&self, w: &[f32]) -> Result<()> {
        let k = self.model.n_objectives();
        if w.len() != k {
            return Err(Error::Input(format!(
                "a weight vector of {} values for {k} objectives",
                w.len()
            )));
        }
        Ok(())
    }

    fn refs_of<S: Scalarisation + ?Sized>(&self, key: String, s: &S) -> Result<(f64, f64)> {
        if let Some(&r) = self.refs.lock().expect("refs lock").get(&key) {
            return Ok(r);
        }
        self.oracle.check_spec(s)?;
        let r = self.oracle.optimum_and_random(s);
        self.refs.lock().expect("refs lock").insert(key, r);
        Ok(r)
    }

    /// The scores of one policy under a scalarisation whose optimum and random value are `refs`.
    fn scores_of<S: Scalarisation + ?Sized>(
        &self,
        s: &S,
        (optimum, random): (f64, f64),
        policy: &ReachedPolicy,
        episodes: usize,
        seed: u64,
    ) -> (Scores, f64) {
        let value = self.oracle.evaluate(s, policy);
        let sampled = if episodes == 0 {
            f64::NAN
        } else {
            self.oracle.sample(s, policy, episodes, seed)
        };
        let scores = Scores {
            optimum,
            random,
            value,
            normalised: morl_env::normalise(value, optimum, random),
        };
        (scores, sampled)
    }

    /// Greedy policies on the states they reach: `q` gives the Q-values `[P × U × A]` of all
    /// `P` policies on `U` observations (row-major `[U × obs_dim]`).
    pub fn reach(
        &self,
        n_policies: usize,
        q: &mut dyn FnMut(&[f32], usize) -> Vec<f32>,
    ) -> Result<Vec<ReachedPolicy>> {
        let (d, a) = (self.model.obs_dim(), self.model.n_actions());
        let mut obs = vec![0.0f32; d];
        Ok(self.oracle.reach(n_policies, &mut |pairs| {
            // The distinct states of this layer, once each, for all policies.
            let mut index: HashMap<usize, usize> = HashMap::new();
            let mut rows = Vec::new();
            for &(_, s) in pairs {
                let next = index.len();
                index.entry(s).or_insert_with(|| {
                    self.model.observe_state(s, &mut obs);
                    rows.extend_from_slice(&obs);
                    next
                });
            }
            let u = index.len();
            let greedy = argmax_rows(&q(&rows, u), a);
            pairs
                .iter()
                .map(|&(p, s)| greedy[p * u + index[&s]])
                .collect()
        })?)
    }

    /// Exact (and `episodes` sampled) scores of `policies`, one per spec of `specs`, at `step`.
    pub fn score(
        &self,
        specs: &[Spec],
        policies: &[ReachedPolicy],
        step: usize,
        episodes: usize,
        seed: u64,
    ) -> Result<Vec<EvalRecord>> {
        records(specs, policies, step, |i, spec, policy| {
            let refs = self.refs(spec)?;
            let c = CompiledSpec::new(spec);
            Ok(self.scores_of(&c, refs, policy, episodes, seed.wrapping_add(i as u64)))
        })
    }

    /// As [`Scorer::score`], but each policy scored by the weighted sum `weights[i] · r` instead
    /// of a specification's semantics; `labels[i]` names row `i` of the records.
    ///
    /// # Errors
    /// [`Error::Input`] if the counts differ or a weight vector does not have one weight per
    /// objective.
    pub fn score_weighted(
        &self,
        labels: &[Spec],
        weights: &[Vec<f32>],
        policies: &[ReachedPolicy],
        step: usize,
        episodes: usize,
        seed: u64,
    ) -> Result<Vec<EvalRecord>> {
        if weights.len() != labels.len() {
            return Err(Error::Input("one weight vector per label".into()));
        }
        records(labels, policies, step, |i, _, policy| {
            let refs = self.weighted_refs(&weights[i])?;
            let w = Weighted(&weights[i]);
            Ok(self.scores_of(&w, refs, policy, episodes, seed.wrapping_add(i as u64)))
        })
    }

    /// Greedy policies of a logic agent under `specs`, on the states they reach.
    pub fn logic_policies(
        &self,
        model: &LogicQ,
        vocab: &Vocab,
        specs: &[Spec],
        device: &Device,
    ) -> Result<Vec<ReachedPolicy>> {
        let tokens = specs
            .iter()
            .map(|s| vocab.encode_spec(s))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        let mut out = Vec::with_capacity(specs.len());
        for chunk in tokens.chunks(CHUNK) {
            let enc = model.encode_specs(chunk, device);
            out.extend(self.reach(chunk.len(), &mut |rows, u| {
                model.q_values_pairs(states(rows, u, device), enc.clone())
            })?);
        }
        Ok(out)
    }

    /// Greedy policies of a successor-feature agent under `specs`: GPI over its policies with
    /// each spec's fingerprint on the alphabet it learned, on the states they reach.
    ///
    /// # Errors
    /// [`Error::Input`] for a spec naming an objective the world lacks.
    pub fn sf_policies(&self, model: &SfModel, specs: &[Spec]) -> Result<Vec<ReachedPolicy>> {
        let fingerprints = self.sf_fingerprints(model, specs)?;
        let mut out = Vec::with_capacity(specs.len());
        for chunk in fingerprints.chunks(CHUNK) {
            out.extend(self.reach(chunk.len(), &mut |rows, _| model.gpi_values(chunk, rows))?);
        }
        Ok(out)
    }

    /// Each spec's fingerprint on the alphabet a successor-feature agent learned.
    ///
    /// # Errors
    /// [`Error::Input`] for a spec naming an objective the world lacks.
    pub fn sf_fingerprints(&self, model: &SfModel, specs: &[Spec]) -> Result<Vec<Vec<f32>>> {
        specs
            .iter()
            .map(|spec| {
                let c = CompiledSpec::new(spec);
                self.oracle.check_spec(&c)?;
                Ok(model.fingerprint(&c))
            })
            .collect()
    }

    /// Greedy policies of a linear agent under weight vectors.
    pub fn weight_policies(
        &self,
        model: &WeightQ,
        weights: &[Vec<f32>],
        device: &Device,
    ) -> Result<Vec<ReachedPolicy>> {
        let k = self.model.n_objectives();
        for w in weights {
            self.check_weights(w)?;
        }
        let mut out = Vec::with_capacity(weights.len());
        for chunk in weights.chunks(CHUNK) {
            let w =
                Tensor::<2>::from_data(TensorData::new(chunk.concat(), [chunk.len(), k]), device);
            out.extend(self.reach(chunk.len(), &mut |rows, u| {
                model.q_values_pairs(states(rows, u, device), w.clone())
            })?);
        }
        Ok(out)
    }

    /// The greedy policy of a single-spec network.
    pub fn plain_policy(&self, model: &PlainQ, device: &Device) -> Result<ReachedPolicy> {
        Ok(self
            .reach(1, &mut |rows, u| model.q_values(states(rows, u, device)))?
            .remove(0))
    }

    /// The greedy policies of every network of a batched set of single-spec networks.
    pub fn batched_policies(
        &self,
        model: &BatchedQ,
        device: &Device,
    ) -> Result<Vec<ReachedPolicy>> {
        let n = model.n_nets();
        self.reach(n, &mut |rows, u| {
            let s = rows.len() / u.max(1);
            let all: Vec<f32> = (0..n).flat_map(|_| rows.iter().copied()).collect();
            let st = Tensor::<3>::from_data(TensorData::new(all, [n, u, s]), device);
            to_host(model.forward(st))
        })
    }
}

/// The 0/1 weight vector of a conjunction of soft maximisations (`o1 & o3` → `[1, 0, 1]`), as in
/// the paper's linear-agent comparison: the weights a linear agent is scored under for that spec;
/// `None` for any other specification.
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

fn states(rows: &[f32], u: usize, device: &Device) -> Tensor<2> {
    let s = rows.len() / u.max(1);
    Tensor::from_data(TensorData::new(rows.to_vec(), [u, s]), device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::encoder::SpecEncoderConfig;
    use crate::nets::model::LogicQConfig;
    use morl_env::{GridMap, NavEnv, ObsKind, Oracle};

    #[test]
    fn scores_on_nav_match_the_nav_oracle() {
        let env = NavEnv::new(GridMap::builtin(5).unwrap(), 2, ObsKind::OneHot).unwrap();
        let vocab = Vocab::new(2);
        let dev = Device::flex();
        let model = LogicQConfig::new(SpecEncoderConfig::new(vocab.len()).with_hidden(8), 25, 4)
            .with_hidden(16)
            .init_seeded(&dev, 3);
        let specs: Vec<Spec> = ["o1", "o2 >= .5 & o1", "!o1 | o2"]
            .iter()
            .map(|t| spec_lang::parse(t).unwrap())
            .collect();
        let scorer = Scorer::new(env.clone()).unwrap();
        let policies = scorer.logic_policies(&model, &vocab, &specs, &dev).unwrap();
        let generic = scorer.score(&specs, &policies, 7, 0, 0).unwrap();
        // The grid's own oracle on the same greedy policies, one action per cell (every cell is a
        // start, so every cell is reached).
        let oracle = Oracle::new(&env);
        for ((g, spec), p) in generic.iter().zip(&specs).zip(&policies) {
            let table: Vec<usize> = (0..env.n_cells()).map(|c| p.action(c).unwrap()).collect();
            let n = oracle.scores(spec, &table);
            assert_eq!(g.spec, spec.to_string());
            assert!((g.exact - n.value).abs() < 1e-9, "{g:?} {n:?}");
            assert!((g.optimum - n.optimum).abs() < 1e-9);
            assert!((g.random - n.random).abs() < 1e-9);
        }
        // The cached references are reused.
        assert_eq!(scorer.refs(&specs[0]).unwrap().0, generic[0].optimum);
    }

    #[test]
    fn linear_weights_of_soft_conjunctions() {
        let s = spec_lang::parse("o1 & o3").unwrap();
        assert_eq!(linear_weights(&s, 3), Some(vec![1.0, 0.0, 1.0]));
        let none = |t: &str| linear_weights(&spec_lang::parse(t).unwrap(), 3);
        assert_eq!(none("o1 | o3"), None);
        assert_eq!(none("o2 >= .5"), None);
    }

    #[test]
    fn weighted_scores_match_the_nav_oracle_on_cell_rewards() {
        let env = NavEnv::new(GridMap::builtin(5).unwrap(), 2, ObsKind::OneHot).unwrap();
        let scorer = Scorer::new(env.clone()).unwrap();
        let oracle = Oracle::new(&env);
        let labels: Vec<Spec> = ["o1", "o1 & o2"]
            .iter()
            .map(|t| spec_lang::parse(t).unwrap())
            .collect();
        let weights = vec![vec![1.0, 0.0], vec![0.5, 0.5]];
        // The always-up policy, asked for on the states it reaches.
        let policies = scorer.reach(2, &mut |_, u| [0.0, 1.0, 0.0, 0.0].repeat(2 * u));
        let policies = policies.unwrap();
        let recs = scorer
            .score_weighted(&labels, &weights, &policies, 3, 0, 0)
            .unwrap();
        for (r, w) in recs.iter().zip(&weights) {
            let cells: Vec<f32> = env
                .rewards()
                .chunks(2)
                .map(|x| x[0] * w[0] + x[1] * w[1])
                .collect();
            let table = vec![1usize; env.n_cells()];
            assert!(
                (r.optimum - oracle.optimum(&cells).value).abs() < 1e-9,
                "{r:?}"
            );
            assert!((r.random - oracle.random(&cells)).abs() < 1e-9, "{r:?}");
            assert!(
                (r.exact - oracle.evaluate(&cells, &table)).abs() < 1e-9,
                "{r:?}"
            );
        }
        assert_eq!(recs[1].spec, "o1 & o2");
        // A weight vector of the wrong length is an input error.
        assert!(scorer.weighted_refs(&[1.0]).is_err());
        assert!(
            scorer
                .score_weighted(&labels, &weights[..1], &policies, 3, 0, 0)
                .is_err()
        );
    }
}
