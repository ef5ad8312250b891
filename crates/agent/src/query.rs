//! A loaded agent of any kind asked about specifications, in any world: its greedy policy on the
//! states it reaches, its exact and sampled scores by its world's [`Scorer`], and what to show of
//! the policy (a navigation grid's action per cell; a port's most likely path), as the JSON object
//! `experiments query --json` prints. One place computes what the CLI, the Python `Agent` and
//! the playground answer; only the greedy policies and the predicted values of a spec depend on
//! the agent's kind (a logic agent's Q-network, a successor-feature agent's GPI values), and
//! spec encodings are a logic agent's only.

use std::sync::Arc;

use burn::tensor::{Device, Tensor, TensorData};
use morl_env::{MoEnv, PathStep, ReachedPolicy, TabularModel, World};
use serde_json::{Value, json};
use spec_lang::Spec;

use crate::agentfile::{AgentModel, LoadedAgent};
use crate::nets::host::to_host;
use crate::nets::model::LogicQ;
use crate::score::record::EvalRecord;
use crate::score::scoring::Scorer;
use crate::{Error, Result};

/// Specifications per encoder pass (bounds the memory of one pass).
const CHUNK: usize = 64;

/// One encoding vector as a `[1, C]` tensor.
fn encoding_tensor(enc: &[f32], device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(enc.to_vec(), [1, enc.len()]), device)
}

/// A loaded agent with the exact scorer of its world (built once, then shared by every query,
/// and by other agents of the same world: [`QueryAgent::with_scorer`]).
pub struct QueryAgent {
    agent: LoadedAgent,
    scorer: Arc<Scorer<World>>,
    device: Device,
}

/// Whether two worlds are the same model with the same observations (so that one scorer, which
/// observes states as its world does, serves agents of both).
pub fn same_world(a: &World, b: &World) -> bool {
    let map = |w: &World| w.as_nav().map(|n| (n.map().rows(), n.slip(), n.horizon()));
    a.name() == b.name()
        && a.n_objectives() == b.n_objectives()
        && a.obs_dim() == b.obs_dim()
        && map(a) == map(b)
}

/// What an agent does under one specification, and how well.
#[derive(Clone, Debug)]
pub struct Answer {
    /// Its scores: exact, sampled, optimum, random, normalised.
    pub record: EvalRecord,
    /// Its greedy policy on the states it reaches.
    pub policy: ReachedPolicy,
    /// The greedy policy's most likely path from the most likely start.
    pub path: Vec<PathStep>,
    /// On a navigation grid, the greedy action of every cell (`row * N + col`; every cell is a
    /// start, so every cell is reached); `None` in a port.
    pub cells: Option<Vec<usize>>,
}

impl QueryAgent {
    /// `agent` with the scorer of its world, on `device`.
    pub fn new(agent: LoadedAgent, device: Device) -> Result<Self> {
        let scorer = Arc::new(Scorer::new(agent.env.clone())?);
        Self::with_scorer(agent, scorer, device)
    }

    /// `agent` with a scorer shared with other agents of its world (each spec's optimum is then
    /// solved once for all of them).
    ///
    /// # Errors
    /// [`Error::Input`] naming both worlds if the scorer is another world's.
    pub fn with_scorer(
        agent: LoadedAgent,
        scorer: Arc<Scorer<World>>,
        device: Device,
    ) -> Result<Self> {
        if !same_world(&agent.env, scorer.model()) {
            return Err(Error::Input(format!(
                "an agent of `{}` ({} objectives, observations of {}) scored in `{}` ({}, {})",
                agent.env.name(),
                agent.env.n_objectives(),
                agent.env.obs_dim(),
                scorer.model().name(),
                scorer.model().n_objectives(),
                scorer.model().obs_dim()
            )));
        }
        Ok(Self {
            agent,
            scorer,
            device,
        })
    }

    /// The agent.
    pub fn agent(&self) -> &LoadedAgent {
        &self.agent
    }

    /// The scorer of its world.
    pub fn scorer(&self) -> &Arc<Scorer<World>> {
        &self.scorer
    }

    /// The device it runs on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The answers under `specs` (one batched pass per breadth-first layer for all of them), each
    /// with `episodes` sampled episodes (seed `seed + i` for spec `i`; 0 episodes: `sampled` NaN).
    pub fn answers(&self, specs: &[Spec], episodes: usize, seed: u64) -> Result<Vec<Answer>> {
        let (records, policies) = self.scores(specs, episodes, seed)?;
        Ok(records
            .into_iter()
            .zip(policies)
            .map(|(record, policy)| self.answer_of(record, policy))
            .collect())
    }

    /// The scores under `specs` (as [`QueryAgent::answers`]) with the greedy policies scored.
    pub fn scores(
        &self,
        specs: &[Spec],
        episodes: usize,
        seed: u64,
    ) -> Result<(Vec<EvalRecord>, Vec<ReachedPolicy>)> {
        let policies = self.policies(specs)?;
        let records = self
            .scorer
            .score(specs, &policies, self.agent.meta.step, episodes, seed)?;
        Ok((records, policies))
    }

    /// The greedy policies under `specs`, on the states they reach (no scores).
    pub fn policies(&self, specs: &[Spec]) -> Result<Vec<ReachedPolicy>> {
        let ag = &self.agent;
        match &ag.model {
            AgentModel::Logic(m) => {
                self.scorer
                    .logic_policies(m, &ag.meta.vocab, specs, &self.device)
            }
            AgentModel::SfGpi(m) => self.scorer.sf_policies(m, specs),
        }
    }

    /// The logic model, for `what` (which only a logic agent has).
    fn logic(&self, what: &str) -> Result<&LogicQ> {
        self.agent.model.logic(what)
    }

    /// The answer under one specification.
    pub fn answer(&self, spec: &Spec, episodes: usize, seed: u64) -> Result<Answer> {
        Ok(self
            .answers(std::slice::from_ref(spec), episodes, seed)?
            .remove(0))
    }

    fn answer_of(&self, record: EvalRecord, policy: ReachedPolicy) -> Answer {
        let world = &self.agent.env;
        let path = morl_env::likely_path(world, |s| policy.action(s));
        let cells = world.as_nav().and_then(|nav| {
            (0..nav.n_cells())
                .map(|c| policy.action(c))
                .collect::<Option<Vec<_>>>()
        });
        Answer {
            record,
            policy,
            path,
            cells,
        }
    }

    /// The encodings of source texts (tokenised as written, so redundant parentheses count), one
    /// vector of `C` values per text (the t-SNE figure, interpolations).
    ///
    /// # Errors
    /// [`Error::Input`] for an agent of another kind than logic.
    pub fn encodings(&self, texts: &[String]) -> Result<Vec<Vec<f32>>> {
        let model = self.logic("`encodings`")?;
        let tokens = texts
            .iter()
            .map(|t| self.agent.meta.vocab.encode(t))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        let mut out = Vec::with_capacity(texts.len());
        for chunk in tokens.chunks(CHUNK) {
            let enc = model.encode_specs(chunk, &self.device);
            let c = enc.dims()[1];
            out.extend(to_host(enc).chunks_exact(c).map(<[f32]>::to_vec));
        }
        Ok(out)
    }

    /// The greedy policy, on the states it reaches, under an arbitrary encoding vector (e.g. an
    /// interpolation between two specs' encodings).
    ///
    /// # Errors
    /// As [`QueryAgent::encodings`].
    pub fn encoding_policy(&self, enc: &[f32]) -> Result<ReachedPolicy> {
        let model = self.logic("`encoding_policy`")?;
        let enc = encoding_tensor(enc, &self.device);
        Ok(self
            .scorer
            .reach(1, &mut |rows, u| {
                model.q_values_pairs(self.rows_tensor(rows.to_vec(), u), enc.clone())
            })?
            .remove(0))
    }

    /// The predicted state values `max_a Q(s, a)` at the model states `states` under an
    /// arbitrary encoding vector (a grid's heat map: every cell).
    ///
    /// # Errors
    /// [`Error::Input`] if a state is not one of the world's, or for an agent of another kind
    /// than logic.
    pub fn encoding_values(&self, states: &[usize], enc: &[f32]) -> Result<Vec<f32>> {
        let model = self.logic("`encoding_values`")?;
        let rows = self.observations(states)?;
        let q = model.q_values_pairs(
            self.rows_tensor(rows, states.len()),
            encoding_tensor(enc, &self.device),
        );
        Ok(self.state_values(&q))
    }

    /// The predicted state values `max_a Q(s, a)` at the model states `states` under `spec` (a
    /// successor-feature agent's: the GPI values `max_a max_k ψ_k(s, a) · w`).
    ///
    /// # Errors
    /// [`Error::Input`] if a state is not one of the world's; a spec outside the agent's
    /// vocabulary or objectives.
    pub fn spec_values(&self, states: &[usize], spec: &Spec) -> Result<Vec<f32>> {
        let rows = self.observations(states)?;
        Ok(self.state_values(&self.spec_q(rows, states.len(), spec)?))
    }

    /// The observations of model states `states`, row-major `[states × obs_dim]`.
    fn observations(&self, states: &[usize]) -> Result<Vec<f32>> {
        let mut rows = Vec::with_capacity(states.len() * self.agent.env.obs_dim());
        for &s in states {
            rows.extend(self.observation(s)?);
        }
        Ok(rows)
    }

    /// The largest value of each row of Q-values `[U × A]`.
    fn state_values(&self, q: &[f32]) -> Vec<f32> {
        q.chunks_exact(self.agent.env.n_actions())
            .map(|r| r.iter().copied().fold(f32::NEG_INFINITY, f32::max))
            .collect()
    }

    /// The Q-values `[u × A]` under `spec` at `u` observation rows: a logic agent's Q-network
    /// conditioned on the spec's encoding, a successor-feature agent's GPI values of the spec's
    /// fingerprint.
    fn spec_q(&self, rows: Vec<f32>, u: usize, spec: &Spec) -> Result<Vec<f32>> {
        match &self.agent.model {
            AgentModel::Logic(m) => {
                let tokens = self.agent.meta.vocab.encode_spec(spec)?;
                let state = self.rows_tensor(rows, u);
                Ok(m.q_values_pairs(state, m.encode_specs(&[tokens], &self.device)))
            }
            AgentModel::SfGpi(m) => {
                let w = self.scorer.sf_fingerprints(m, std::slice::from_ref(spec))?;
                Ok(m.gpi_values(&w, &rows))
            }
        }
    }

    /// `u` observation rows as a `[u, obs_dim]` tensor.
    fn rows_tensor(&self, rows: Vec<f32>, u: usize) -> Tensor<2> {
        let d = rows.len() / u.max(1);
        Tensor::from_data(TensorData::new(rows, [u, d]), &self.device)
    }

    /// The observation of model state `state` (a navigation grid's cell) as the agent sees it.
    ///
    /// # Errors
    /// [`Error::Input`] naming the state count if `state` is not a state of the world.
    pub fn observation(&self, state: usize) -> Result<Vec<f32>> {
        let world = &self.agent.env;
        let n = world.n_states();
        if state >= n {
            return Err(Error::Input(format!(
                "state {state} is outside the world's {n} states"
            )));
        }
        let mut obs = vec![0.0; world.obs_dim()];
        world.observe_state(state, &mut obs);
        Ok(obs)
    }

    /// The Q-values of every action at the observation `obs` under `spec` (a successor-feature
    /// agent's GPI values).
    ///
    /// # Errors
    /// [`Error::Input`] if `obs` is not one observation of the world; a spec outside the agent's
    /// vocabulary or objectives.
    pub fn q_values(&self, obs: &[f32], spec: &Spec) -> Result<Vec<f32>> {
        let d = self.agent.env.obs_dim();
        if obs.len() != d {
            return Err(Error::Input(format!(
                "the observation has {} values; this agent's observations have {d}",
                obs.len()
            )));
        }
        self.spec_q(obs.to_vec(), 1, spec)
    }

    /// The answer as the JSON object `query --json` prints: `spec`, `agent_step`, `exact`,
    /// `normalised`, `sampled`, `optimum`, `random`, then on a navigation grid `policy` (an
    /// action per cell) and `policy_arrows` (the map's rows), in a port `env`, `reached_states`
    /// and `likely_path` ([`path_json`]).
    pub fn answer_json(&self, spec: &Spec, ans: &Answer) -> Result<Value> {
        let rec = &ans.record;
        let world = &self.agent.env;
        let mut v = json!({
            "spec": spec.to_string(),
            "agent_step": self.agent.meta.step,
            "exact": rec.exact,
            "normalised": rec.normalised,
            "sampled": rec.sampled,
            "optimum": rec.optimum,
            "random": rec.random,
        });
        match (world.as_nav(), &ans.cells) {
            (Some(nav), Some(cells)) => {
                let arrows = nav.map().render_policy(cells)?;
                v["policy"] = json!(cells);
                v["policy_arrows"] = json!(arrows.lines().collect::<Vec<_>>());
            }
            _ => {
                v["env"] = json!(world.name());
                v["reached_states"] = json!(ans.policy.len());
                v["likely_path"] = path_json(world, &ans.path);
            }
        }
        Ok(v)
    }
}

/// A most likely path as JSON: each step's `observation` (as MO-Gymnasium's), `action`,
/// `reward` vector and whether it `terminated` the episode.
pub fn path_json(world: &World, path: &[PathStep]) -> Value {
    json!(
        path.iter()
            .map(|p| json!({
                "observation": world.describe_state(p.state),
                "action": p.action,
                "reward": p.reward,
                "terminated": p.terminated,
            }))
            .collect::<Vec<_>>()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agentfile::AgentMeta;
    use crate::learn::config::TrainConfig;
    use crate::nets::successor::SfModel;
    use morl_env::{ObsKind, Oracle};
    use spec_lang::{CompiledSpec, Vocab};

    /// An untrained small logic agent in the built-in world `name`.
    fn agent(name: &str, objectives: usize) -> QueryAgent {
        let env = World::by_name(name, Some(objectives), ObsKind::OneHot).unwrap();
        let vocab = Vocab::new(objectives);
        let config = TrainConfig {
            enc_hidden: 8,
            enc_layers: 1,
            q_hidden: 16,
            ..TrainConfig::default()
        };
        let dev = Device::flex();
        let model = config
            .logic_model(vocab.len(), env.obs_dim(), env.n_actions())
            .init_seeded(&dev, 5);
        let agent = LoadedAgent {
            meta: AgentMeta::logic("test", &env, &vocab),
            config,
            env,
            model: AgentModel::Logic(model),
        };
        QueryAgent::new(agent, dev).unwrap()
    }

    /// A successor-feature agent in the built-in world `name` with the policies of `o1` and
    /// `o2`: the alphabet of no reward and of each objective alone, and arbitrary features on
    /// the observations of the first 40 states (the others never met).
    fn sf_agent(name: &str, objectives: usize) -> QueryAgent {
        let env = World::by_name(name, Some(objectives), ObsKind::OneHot).unwrap();
        let policies = specs(&["o1", "o2"]);
        let (a, d) = (env.n_actions(), env.obs_dim());
        let mut m = SfModel::new(objectives, a, d, &policies, 16).unwrap();
        for j in 0..=objectives {
            let r: Vec<f32> = (1..=objectives)
                .map(|i| f32::from(u8::from(i == j)))
                .collect();
            m.symbol(&r).unwrap();
        }
        let mut obs = vec![0.0; d];
        for s in 0..env.n_states().min(40) {
            env.observe_state(s, &mut obs);
            let row = m.row_or_insert(&obs);
            for (i, p) in m.row_mut(row).0.iter_mut().enumerate() {
                *p = ((i * 7 + s * 3) % 11) as f32 / 10.0;
            }
        }
        let agent = LoadedAgent {
            meta: AgentMeta::sf_gpi("sf-gpi", &env),
            config: TrainConfig::default(),
            env,
            model: AgentModel::SfGpi(m),
        };
        QueryAgent::new(agent, Device::flex()).unwrap()
    }

    /// The keys of a JSON object, in order.
    fn keys(v: &Value) -> Vec<String> {
        v.as_object().unwrap().keys().cloned().collect()
    }

    fn specs(texts: &[&str]) -> Vec<Spec> {
        texts.iter().map(|t| spec_lang::parse(t).unwrap()).collect()
    }

    #[test]
    fn a_grid_answer_has_every_cell_and_the_grid_oracles_scores() {
        let q = agent("nav-5x5", 2);
        let specs = specs(&["o1", "o2 >= .5 & !o1"]);
        let answers = q.answers(&specs, 3, 1).unwrap();
        let nav = q.agent().env.as_nav().unwrap();
        let oracle = Oracle::new(nav);
        for (spec, a) in specs.iter().zip(&answers) {
            let cells = a.cells.as_ref().expect("every cell is reached");
            assert_eq!(cells.len(), nav.n_cells());
            let s = oracle.scores(spec, cells);
            assert!((a.record.exact - s.value).abs() < 1e-9, "{a:?} {s:?}");
            assert!((a.record.optimum - s.optimum).abs() < 1e-9);
            assert!(a.record.sampled.is_finite());
            assert_eq!(a.path.len(), nav.horizon());
            let json = q.answer_json(spec, a).unwrap();
            assert_eq!(json["policy"].as_array().unwrap().len(), nav.n_cells());
            assert_eq!(json["policy_arrows"].as_array().unwrap().len(), nav.size());
            assert_eq!(json["spec"], spec.to_string());
            assert!(json.get("likely_path").is_none());
        }
        // The same answers one at a time, and the policies alone.
        let one = q.answer(&specs[1], 3, 2).unwrap();
        assert_eq!(one.policy, answers[1].policy);
        assert_eq!(q.policies(&specs).unwrap()[0], answers[0].policy);
    }

    #[test]
    fn agents_of_one_world_share_its_scorer_and_no_other() {
        let a = agent("nav-5x5", 2);
        let b = agent("nav-5x5", 2);
        let shared = QueryAgent::with_scorer(b.agent, a.scorer().clone(), Device::flex()).unwrap();
        assert!(Arc::ptr_eq(shared.scorer(), a.scorer()));
        for other in [agent("nav-5x5", 3), agent("nav-12x12", 2)] {
            let e = QueryAgent::with_scorer(other.agent, a.scorer().clone(), Device::flex());
            assert!(matches!(e, Err(Error::Input(m)) if m.contains("nav-5x5")));
        }
    }

    #[test]
    fn a_port_answer_has_a_path_and_no_cells() {
        let q = agent("resource-gathering", 3);
        let spec = &specs(&["o2 & !o1"])[0];
        let a = q.answer(spec, 0, 0).unwrap();
        assert!(a.cells.is_none() && a.record.sampled.is_nan());
        assert!(!a.path.is_empty() && !a.policy.is_empty());
        for step in &a.path {
            assert_eq!(a.policy.action(step.state), Some(step.action));
        }
        let json = q.answer_json(spec, &a).unwrap();
        assert_eq!(json["env"], "resource-gathering");
        assert_eq!(json["reached_states"], a.policy.len());
        assert_eq!(json["likely_path"].as_array().unwrap().len(), a.path.len());
        assert!(json.get("policy").is_none());
    }

    #[test]
    fn a_specs_own_encoding_gives_its_policy_and_values() {
        let q = agent("nav-5x5", 2);
        let spec = &specs(&["o1 | o2 <= .3"])[0];
        // Written as its canonical text, the spec tokenises as `encode_spec` does.
        let enc = q.encodings(&[spec.to_string()]).unwrap().remove(0);
        assert_eq!(
            q.encoding_policy(&enc).unwrap(),
            q.answer(spec, 0, 0).unwrap().policy
        );
        let cells: Vec<usize> = (0..25).collect();
        assert_eq!(
            q.encoding_values(&cells, &enc).unwrap(),
            q.spec_values(&cells, spec).unwrap()
        );
        // A state outside the world and an observation of the wrong size are input errors.
        assert!(matches!(q.observation(25), Err(Error::Input(_))));
        assert!(matches!(q.q_values(&[0.0; 3], spec), Err(Error::Input(_))));
        assert_eq!(
            q.q_values(&q.observation(7).unwrap(), spec).unwrap().len(),
            4
        );
    }

    #[test]
    fn a_successor_feature_agent_answers_by_gpi_as_a_logic_agent_does() {
        let q = sf_agent("nav-5x5", 2);
        let AgentModel::SfGpi(m) = &q.agent().model else {
            unreachable!()
        };
        let specs = specs(&["o1", "o2 >= .5 & !o1"]);
        let answers = q.answers(&specs, 3, 1).unwrap();
        let gpi = q.scorer().sf_policies(m, &specs).unwrap();
        let nav = q.agent().env.as_nav().unwrap();
        let oracle = Oracle::new(nav);
        let logic = agent("nav-5x5", 2);
        for ((spec, a), p) in specs.iter().zip(&answers).zip(&gpi) {
            assert_eq!(&a.policy, p);
            let cells = a.cells.as_ref().expect("every cell is reached");
            let s = oracle.scores(spec, cells);
            assert!((a.record.exact - s.value).abs() < 1e-9, "{a:?} {s:?}");
            // The same fields as a logic agent's answer.
            let json = q.answer_json(spec, a).unwrap();
            let like = logic.answer_json(spec, &logic.answer(spec, 3, 1).unwrap());
            assert_eq!(keys(&json), keys(&like.unwrap()));
            // Predicted values: GPI's, at every cell and at one observation.
            let cells: Vec<usize> = (0..nav.n_cells()).collect();
            let mut rows = Vec::new();
            for &c in &cells {
                rows.extend(q.observation(c).unwrap());
            }
            let w = m.fingerprint(&CompiledSpec::new(spec));
            let values = m.gpi_values(std::slice::from_ref(&w), &rows);
            assert_eq!(
                q.spec_values(&cells, spec).unwrap(),
                q.state_values(&values)
            );
            let obs = q.observation(7).unwrap();
            assert_eq!(q.q_values(&obs, spec).unwrap(), m.gpi_values(&[w], &obs));
        }
        // A spec beyond the world's objectives; encodings, which only a logic agent has.
        let o3 = &[spec_lang::parse("o3").unwrap()];
        assert!(q.answers(o3, 0, 0).is_err() && q.spec_values(&[0], &o3[0]).is_err());
        let needs = |e: Error| {
            let e = e.to_string();
            assert!(
                e.contains("needs a logic agent") && e.contains("sf-gpi"),
                "{e}"
            );
        };
        needs(q.encodings(&["o1".into()]).unwrap_err());
        needs(q.encoding_policy(&[0.0; 4]).unwrap_err());
        needs(q.encoding_values(&[0], &[0.0; 4]).unwrap_err());
    }

    #[test]
    fn a_successor_feature_agent_in_a_port_answers_with_a_path() {
        let q = sf_agent("resource-gathering", 3);
        let logic = agent("resource-gathering", 3);
        let spec = &specs(&["o2 & !o1"])[0];
        let a = q.answer(spec, 0, 0).unwrap();
        assert!(a.cells.is_none() && !a.path.is_empty());
        for step in &a.path {
            assert_eq!(a.policy.action(step.state), Some(step.action));
        }
        let json = q.answer_json(spec, &a).unwrap();
        let like = logic.answer_json(spec, &logic.answer(spec, 0, 0).unwrap());
        assert_eq!(keys(&json), keys(&like.unwrap()));
        assert_eq!(json["reached_states"], a.policy.len());
    }
}
