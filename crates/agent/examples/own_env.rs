//! Your own environment: a small world of its own implementing `MoEnv` (and, for exact scores,
//! `TabularModel`), and the paper's logic agent trained on it with the same loop as the grids.
//!
//! ```text
//! cargo run --release -p agent --example own_env
//! ```
//!
//! The world is a corridor of 9 cells with a coin at each end. Objective 1 pays 1 for reaching
//! the left end, objective 2 for the right end; reaching either end terminates the episode; the
//! time limit is 12 steps and the agent starts in a uniformly random inner cell. So `o1 | o2`
//! asks for the nearer end, `o1 & !o2` for the left end, and `!o1 & !o2` for staying in the
//! corridor until the time runs out. The example trains on 80% of 2-objective specs and prints
//! exact normalised scores (1 optimal, 0 uniform-random) on specs it never saw.

use std::time::Instant;

use agent::learn::config::{CurriculumConfig, TrainConfig};
use agent::learn::train::{Logic, Trainer};
use agent::score::record::summarise;
use agent::score::scoring::Scorer;
use burn::tensor::Device;
use morl_env::{MoEnv, Outcome, TabularModel};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spec_lang::Vocab;

const CELLS: usize = 9;
const HORIZON: usize = 12;

/// The corridor: actions 0 left, 1 right, 2 stay. The observation is the one-hot cell.
#[derive(Clone, Debug)]
struct Corridor {
    cell: usize,
    t: usize,
    rng: ChaCha8Rng,
}

impl Corridor {
    fn new() -> Self {
        Self {
            cell: CELLS / 2,
            t: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }

    /// Where `action` leads from `cell`, the reward vector for it, and whether it ends the episode.
    fn transition(cell: usize, action: usize) -> (usize, [f32; 2], bool) {
        let next = match action {
            0 => cell.saturating_sub(1),
            1 => (cell + 1).min(CELLS - 1),
            _ => cell,
        };
        let reward = [
            f32::from(u8::from(next == 0)),
            f32::from(u8::from(next == CELLS - 1)),
        ];
        (next, reward, next == 0 || next == CELLS - 1)
    }
}

impl MoEnv for Corridor {
    fn name(&self) -> String {
        "corridor".into()
    }
    fn obs_dim(&self) -> usize {
        CELLS
    }
    fn n_actions(&self) -> usize {
        3
    }
    fn n_objectives(&self) -> usize {
        2
    }
    fn horizon(&self) -> usize {
        HORIZON
    }
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        self.cell = self.rng.random_range(1..CELLS - 1);
        self.t = 0;
        self.observe_state(self.cell, obs);
    }
    fn step(&mut self, action: usize, reward: &mut [f32], obs: &mut [f32]) -> (bool, bool) {
        let (next, r, terminated) = Self::transition(self.cell, action);
        self.cell = next;
        self.t += 1;
        reward[..2].copy_from_slice(&r);
        self.observe_state(next, obs);
        (terminated, self.t >= HORIZON)
    }
}

/// The exact model, so that every score is a fraction of the true optimum.
impl TabularModel for Corridor {
    fn n_states(&self) -> usize {
        CELLS
    }
    fn start_distribution(&self, out: &mut Vec<(usize, f64)>) {
        let p = 1.0 / (CELLS - 2) as f64;
        out.extend((1..CELLS - 1).map(|c| (c, p)));
    }
    fn outcomes(
        &self,
        state: usize,
        action: usize,
        out: &mut Vec<Outcome>,
        rewards: &mut Vec<f32>,
    ) {
        let (next, r, terminated) = Self::transition(state, action);
        out.push(Outcome::certain(next, terminated));
        rewards.extend_from_slice(&r);
    }
    fn observe_state(&self, state: usize, obs: &mut [f32]) {
        obs[..CELLS].fill(0.0);
        obs[state] = 1.0;
    }
    fn state(&self) -> usize {
        self.cell
    }
}

fn main() {
    let start = Instant::now();
    let env = Corridor::new();
    let set = spec_lang::spec_set(2, 2_000, 1);
    let test = &set.test[..40];
    let cfg = TrainConfig {
        total_steps: 15_000,
        learning_starts: 500,
        buffer_size: 20_000,
        eps_decay_steps: 4_000,
        batch_size: 64,
        specs_per_batch: 8,
        update_every: 2,
        enc_layers: 1,
        enc_hidden: 32,
        q_hidden: 64,
        eval_every: 5_000,
        curriculum: CurriculumConfig {
            period: 300,
            ..Default::default()
        },
        ..Default::default()
    };
    let device = Device::flex();
    let vocab = Vocab::new(2);
    let scorer = Scorer::new(env.clone()).expect("a consistent model");
    let logic = Logic::new(&set.train, &vocab).expect("specs in the vocabulary");
    let mut trainer = Trainer::new(&env, logic, &cfg, &device).expect("a valid configuration");
    trainer
        .run_schedule(cfg.total_steps, &[], &mut |_| {}, &mut |t, stop| {
            let policies = scorer.logic_policies(&t.model(), &vocab, test, &device)?;
            let s = summarise(&scorer.score(test, &policies, stop.step, 0, 0)?);
            println!(
                "step {:>6}: normalised mean {:.3}, median {:.3} on {} unseen specs",
                stop.step, s.mean, s.median, s.n
            );
            Ok::<(), agent::Error>(())
        })
        .expect("training");
    for text in ["o1 | o2", "o1 & !o2", "!o1 & !o2"] {
        let spec = spec_lang::parse(text).expect("a spec");
        let policy = scorer
            .logic_policies(
                &trainer.model(),
                &vocab,
                std::slice::from_ref(&spec),
                &device,
            )
            .expect("a policy");
        let r = &scorer
            .score(&[spec], &policy, trainer.step(), 0, 0)
            .expect("scores")[0];
        let arrows: String = (1..CELLS - 1)
            .map(|c| match policy[0].action(c) {
                Some(0) => '←',
                Some(1) => '→',
                _ => '·',
            })
            .collect();
        println!(
            "{text:<10} policy on the inner cells {arrows}  exact {:.3} of optimum {:.3} (normalised {:.3})",
            r.exact, r.optimum, r.normalised
        );
    }
    println!("{:.1} s", start.elapsed().as_secs_f64());
}
