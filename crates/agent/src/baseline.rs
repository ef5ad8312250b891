//! Many single-spec DQN baselines trained together.
//!
//! `N` plain Q-networks (one per specification, no encoder) live in one batched network
//! ([`BatchedQ`], parameters `[N, …]`) trained by one [`BatchedLearner`]: every gradient update is one
//! batched step over all `N` networks (each on its own batch from its own replay buffer). The `N`
//! environments are stepped in lockstep, and acting is one batched forward for all of them. So 100
//! baselines cost far less than 100 runs. Every network sees exactly the loop of
//! [`crate::train::DqnTrainer`] (ε-greedy, n-step returns, Double DQN, target sync).

use burn::tensor::{Device, Tensor, TensorData};
use morl_env::{NavEnv, Oracle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use spec_lang::{CompiledSpec, Spec};

use crate::config::TrainConfig;
use crate::eval::{EvalRecord, batched_policies, score_policies};
use crate::model::{BatchedQ, BatchedQConfig, PlainQ};
use crate::replay::Replay;
use crate::train::{Actor, Progress, init_seed, update_config};
use crate::update::{BatchedLearner, PairBatch};
use crate::{Error, Result};

/// Trains `N` single-spec DQN baselines together (one per specification).
pub struct BaselineTrainer {
    cfg: TrainConfig,
    device: Device,
    specs: Vec<Spec>,
    compiled: Vec<CompiledSpec>,
    actors: Vec<Actor>,
    replays: Vec<Replay>,
    learner: BatchedLearner,
    /// Replay and batch sampling stream (the actors have their own, derived from the same seed).
    rng: ChaCha8Rng,
    step: usize,
    updates: usize,
    last_loss: Option<f32>,
    acting: Option<BatchedQ>,
}

impl BaselineTrainer {
    /// One baseline per specification of `specs`, all in (copies of) `env`.
    pub fn new(env: &NavEnv, specs: &[Spec], cfg: &TrainConfig, device: &Device) -> Result<Self> {
        cfg.validate()?;
        if specs.is_empty() {
            return Err(Error::Input("no specifications for the baselines".into()));
        }
        let k = env.n_objectives();
        let compiled: Vec<CompiledSpec> = specs.iter().map(CompiledSpec::new).collect();
        if let Some(i) = compiled.iter().position(|c| c.max_objective() > k) {
            return Err(Error::Input(format!(
                "spec `{}` uses an objective beyond {k}",
                specs[i]
            )));
        }
        let actors = (0..specs.len())
            .map(|i| {
                let c = TrainConfig {
                    seed: morl_env::sub_seed(cfg.seed, i),
                    ..cfg.clone()
                };
                Actor::new(env, &c)
            })
            .collect::<Result<Vec<_>>>()?;
        let mcfg = BatchedQConfig {
            n_nets: specs.len(),
            state_dim: actors[0].obs_size,
            n_actions: env.n_actions(),
            hidden: cfg.q_hidden,
            layers: cfg.q_layers,
        };
        let learner = BatchedLearner::new(&mcfg, &update_config(cfg), device, init_seed(cfg));
        Ok(Self {
            cfg: cfg.clone(),
            device: device.clone(),
            specs: specs.to_vec(),
            compiled,
            replays: (0..specs.len())
                .map(|_| Replay::new(cfg.buffer_size, k))
                .collect(),
            actors,
            learner,
            rng: ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xBA5E_11AE),
            step: 0,
            updates: 0,
            last_loss: None,
            acting: None,
        })
    }

    /// Number of baselines.
    pub fn len(&self) -> usize {
        self.specs.len()
    }

    /// Whether there are none (never: construction needs at least one).
    pub fn is_empty(&self) -> bool {
        self.specs.is_empty()
    }

    /// Environment steps done by each baseline.
    pub fn step(&self) -> usize {
        self.step
    }

    /// The specifications, in network order.
    pub fn specs(&self) -> &[Spec] {
        &self.specs
    }

    /// The current online networks.
    pub fn model(&self) -> BatchedQ {
        self.learner.model()
    }

    /// Baseline `i` as a plain network.
    pub fn net(&self, i: usize) -> PlainQ {
        self.learner.model().net(i)
    }

    /// Progress (episodes and scores of baseline 0; steps are per baseline).
    pub fn progress(&self) -> Progress {
        Progress {
            step: self.step,
            episodes: self.actors[0].episodes,
            epsilon: self.cfg.epsilon(self.step),
            loss: self.last_loss,
            curriculum_len: 0,
            updates: self.updates,
            episode_score: self.actors[0].last_score,
        }
    }

    /// Trains every baseline for `steps` environment steps (lockstep), calling `hook` after each.
    pub fn run(&mut self, steps: usize, hook: &mut dyn FnMut(&Progress)) -> Result<()> {
        let cfg = self.cfg.clone();
        let n = self.len();
        let s = self.actors[0].obs_size;
        for _ in 0..steps {
            let eps = cfg.epsilon(self.step);
            // ε-greedy for all N environments; one batched forward for the greedy ones.
            let mut actions: Vec<Option<usize>> = Vec::with_capacity(n);
            for a in &mut self.actors {
                if a.episode.is_none() {
                    a.begin(0, Vec::new());
                }
                actions.push(a.explore(eps));
            }
            if actions.iter().any(Option::is_none) {
                let model = self.acting.get_or_insert_with(|| self.learner.model());
                let mut states = Vec::with_capacity(n * s);
                for a in &self.actors {
                    states.extend_from_slice(a.state());
                }
                let st = Tensor::<3>::from_data(TensorData::new(states, [n, 1, s]), &self.device);
                let greedy = model.greedy(st);
                for (a, g) in actions.iter_mut().zip(greedy) {
                    a.get_or_insert(g);
                }
            }
            for (i, a) in self.actors.iter_mut().enumerate() {
                let spec = &self.compiled[i];
                a.act(actions[i].unwrap_or(0), &mut self.replays[i], |r| {
                    spec.eval(r)
                });
            }
            self.step += 1;
            if self.step >= cfg.learning_starts
                && self.step.is_multiple_of(cfg.update_every)
                && self.replays[0].len() >= cfg.batch_size
            {
                for _ in 0..cfg.updates_per_round {
                    self.update();
                }
            }
            hook(&self.progress());
        }
        Ok(())
    }

    /// One batched update: every network on its own batch of `batch_size` tuples.
    fn update(&mut self) {
        let cfg = &self.cfg;
        let n = self.len();
        let b = cfg.batch_size;
        let s = self.actors[0].obs_size;
        let mut pairs = PairBatch {
            states: Vec::with_capacity(n * b * s),
            next_states: Vec::with_capacity(n * b * s),
            actions: Vec::with_capacity(n * b),
            rewards: Vec::with_capacity(n * b),
            bootstrap: Vec::with_capacity(n * b),
        };
        for i in 0..n {
            let positions = self.replays[i].sample(b, &mut self.rng);
            let batch = self.replays[i].nstep(&positions, cfg.n_step, cfg.gamma);
            let rewards = batch.relabel_specs(std::slice::from_ref(&self.compiled[i]));
            let p = crate::train::pair_batch(&self.actors[i], &batch, rewards);
            pairs.states.extend(p.states);
            pairs.next_states.extend(p.next_states);
            pairs.actions.extend(p.actions);
            pairs.rewards.extend(p.rewards);
            pairs.bootstrap.extend(p.bootstrap);
        }
        self.learner.set_lr(cfg.learning_rate(self.step));
        self.last_loss = Some(self.learner.update(&pairs));
        self.updates += 1;
        if self.updates.is_multiple_of(cfg.target_sync) {
            self.learner.sync_target();
        }
        self.acting = None;
    }

    /// Greedy policies (cell → action) of every baseline.
    pub fn policies(&self) -> Result<Vec<Vec<usize>>> {
        batched_policies(&self.learner.model(), &self.actors[0].env, &self.device)
    }

    /// Evaluates every baseline on its own specification with the oracle.
    pub fn evaluate(&self, oracle: &Oracle, episodes: usize, seed: u64) -> Result<Vec<EvalRecord>> {
        let policies = self.policies()?;
        score_policies(
            &self.actors[0].env,
            oracle,
            &self.specs,
            &policies,
            self.step,
            episodes,
            seed,
        )
    }

    /// Trains for `steps` steps and evaluates every `every` steps (and at the end), handing each
    /// evaluation to `on_eval`.
    pub fn run_evaluated(
        &mut self,
        steps: usize,
        every: usize,
        oracle: &Oracle,
        episodes: usize,
        on_eval: &mut dyn FnMut(&[EvalRecord]),
    ) -> Result<()> {
        let every = if every == 0 { steps.max(1) } else { every };
        let mut done = 0;
        while done < steps {
            let chunk = every.min(steps - done);
            self.run(chunk, &mut |_| {})?;
            done += chunk;
            let records = self.evaluate(oracle, episodes, self.cfg.seed)?;
            on_eval(&records);
        }
        Ok(())
    }
}
