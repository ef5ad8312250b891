//! `bench`: throughput figures of the whole stack on this machine — environment steps (single and
//! vectorised), oracle solves, batched spec evaluation, full logic-agent training (environment
//! steps and gradient updates per second), and a chunk of `zero-shot`'s single-spec baselines
//! trained together (25 networks, batch 32 each, as `zero-shot` trains them), and the
//! successor-feature agent (training steps per second on 20x20, and the time to answer a new spec
//! in every state). Criterion benches (`cargo bench`) hold the detailed
//! per-crate measurements; this prints one table a person can compare across machines.
//! `--config FILE` trains with any [`TrainConfig`] (TOML or JSON, any subset of its fields, as the
//! `train` section of every experiment's configuration; unknown fields are refused).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use agent::learn::config::TrainConfig;
use agent::learn::train::{Baselines, Logic, SfGpi, Trainer};
use clap::Args;
use morl_env::{GridMap, NavEnv, ObsKind, Oracle, VecNavEnv};
use serde::{Deserialize, Serialize};
use spec_lang::{CompiledSpec, GeneratorConfig, Vocab};

use crate::inputs::specs;
use crate::run::settings::{self, CommonArgs, ExperimentConfig};
use crate::{CmdResult, Failure, backend};

/// `bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Environment steps of the timed training run (after the replay warm-up).
    #[arg(long, default_value_t = 5_000)]
    pub train_steps: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// A tiny scale (smoke test).
    #[arg(long)]
    pub quick: bool,
    /// A TOML or JSON file with any fields of the training configuration (`TrainConfig`, as in
    /// the `train` section of a run's `config.json`); the default is the experiments' default.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Let the learning step use a second thread (the encoder's two directions).
    #[arg(long)]
    pub parallel: bool,
    /// Environment steps of the successor-feature agent's timed run on 20x20 / 6 objectives
    /// (at the `zero-shot` defaults of its `[sf]` settings), whose model then answers new specs.
    #[arg(long, default_value_t = 20_000)]
    pub sf_steps: usize,
}

/// The training configuration of `bench`: a [`TrainConfig`] whose file may hold only its own
/// fields (TrainConfig itself ignores unknown ones; here a misspelt field is an input error).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(try_from = "serde_json::Value", into = "TrainConfig")]
struct BenchTrain(TrainConfig);

impl From<BenchTrain> for TrainConfig {
    fn from(b: BenchTrain) -> Self {
        b.0
    }
}

impl TryFrom<serde_json::Value> for BenchTrain {
    type Error = String;

    fn try_from(value: serde_json::Value) -> Result<Self, String> {
        // The defaults with the file's fields, every key checked (the optional sections' too).
        settings::overlaid(&TrainConfig::default(), &value).map(BenchTrain)
    }
}

impl ExperimentConfig for BenchTrain {
    const NAME: &'static str = "bench";

    fn quick() -> Self {
        BenchTrain(TrainConfig {
            learning_starts: 100,
            ..TrainConfig::default()
        })
    }

    fn apply(&mut self, seed: Option<u64>, _steps: Option<usize>) {
        if let Some(s) = seed {
            self.0.seed = s;
        }
    }

    fn validate(&self) -> Result<(), String> {
        self.0.validate().map_err(|e| e.to_string())
    }
}

#[derive(Serialize)]
struct Figures {
    backend: String,
    env_steps_per_s: f64,
    vec_env_steps_per_s: f64,
    oracle_solves_per_s: f64,
    spec_evals_per_s: f64,
    train_env_steps_per_s: f64,
    train_updates_per_s: f64,
    train_steps_timed: usize,
    train_batch_size: usize,
    train_specs_per_batch: usize,
    train_parallel: bool,
    baseline_networks: usize,
    baseline_env_steps_per_s: f64,
    baseline_updates_per_s: f64,
    sf_env_steps_per_s: f64,
    sf_steps_timed: usize,
    sf_policies: usize,
    sf_answer_ms_median: f64,
    sf_answer_ms_max: f64,
    sf_answers_timed: usize,
}

fn rate(n: usize, start: Instant) -> f64 {
    n as f64 / start.elapsed().as_secs_f64().max(1e-9)
}

/// Runs `bench`.
pub fn run(a: BenchArgs) -> CmdResult {
    let (device, backend_name) = backend::device().map_err(Failure::other)?;
    let scale = if a.quick { 100 } else { 1 };
    let map = GridMap::builtin(12).map_err(Failure::other)?;
    let env = NavEnv::new(map, 3, ObsKind::OneHot).map_err(Failure::other)?;

    // Single environment.
    let mut e = env.clone();
    let n = 5_000_000 / scale;
    let mut obs = vec![0.0f32; env.n_objectives()];
    e.reset(Some(0));
    let start = Instant::now();
    for i in 0..n {
        let (_, _, trunc) = e.step_into(i % 4, &mut obs);
        if trunc {
            e.reset(None);
        }
    }
    let env_rate = rate(n, start);

    // 64 environments in lockstep.
    let mut v = VecNavEnv::new(&env, 64, 0);
    v.reset_all();
    let actions: Vec<usize> = (0..64).map(|i| i % 4).collect();
    let rounds = 50_000 / scale;
    let start = Instant::now();
    for _ in 0..rounds {
        black_box(v.step_all(&actions));
    }
    let vec_rate = rate(rounds * 64, start);

    // Oracle solves.
    let oracle = Oracle::new(&env);
    let specs = spec_lang::generate_unique(&GeneratorConfig::new(3), 200, 1);
    let tables: Vec<Vec<f32>> = specs.iter().map(|s| oracle.spec_rewards(s)).collect();
    let solves = 20_000 / scale;
    let start = Instant::now();
    for i in 0..solves {
        black_box(oracle.optimum(&tables[i % tables.len()]));
    }
    let oracle_rate = rate(solves, start);

    // Batched spec evaluation: 10,000 specs × 1,000 reward vectors.
    let n_specs = 10_000 / scale;
    let many = spec_lang::generate_unique(&GeneratorConfig::new(3), n_specs, 2);
    let compiled: Vec<CompiledSpec> = many.iter().map(CompiledSpec::new).collect();
    let rewards: Vec<f32> = (0..3_000)
        .map(|i| ((i * 37) % 101) as f32 / 100.0)
        .collect();
    let start = Instant::now();
    black_box(spec_lang::eval_many(&compiled, &rewards, 3));
    let eval_rate = rate(n_specs * 1_000, start);

    // Full logic-agent training on 12x12 / 3 objectives, at the default configuration or the
    // file's (the schedules run over the warm-up and the timed steps).
    let base: BenchTrain = crate::run::settings::resolve(&CommonArgs {
        config: a.config.clone(),
        quick: a.quick,
        ..CommonArgs::default()
    })?;
    let (train, _) = specs::load_spec_set(3, specs::TENTHS)?;
    let vocab = Vocab::new(3);
    let steps = (a.train_steps / scale).max(200);
    let cfg = TrainConfig {
        total_steps: base.0.learning_starts + steps,
        ..base.0
    };
    let mut t = Trainer::new(&env, Logic::new(&train, &vocab)?, &cfg, &device)?;
    t.set_parallel(a.parallel);
    t.run(cfg.learning_starts, &mut |_| {})?;
    let updates0 = t.updates();
    let start = Instant::now();
    t.run(steps, &mut |_| {})?;
    let secs = start.elapsed().as_secs_f64().max(1e-9);
    let train_updates = t.updates() - updates0;

    // A chunk of single-spec baselines, as `zero-shot` trains them: `baseline_chunk` networks of
    // the same configuration with its baseline batch size, each on its own spec, in one learner.
    let zs = crate::run::config::ZeroShotConfig::default();
    let nets = zs.baseline_chunk;
    let bcfg = TrainConfig {
        batch_size: zs.baseline_batch_size,
        updates_per_round: zs.baseline_updates_per_round,
        ..cfg.clone()
    };
    let mut b = Trainer::new(
        &env,
        Baselines::new(&train[..nets.min(train.len())])?,
        &bcfg,
        &device,
    )?;
    b.run(bcfg.learning_starts, &mut |_| {})?;
    let b_updates0 = b.updates();
    let b_start = Instant::now();
    b.run(steps, &mut |_| {})?;
    let b_secs = b_start.elapsed().as_secs_f64().max(1e-9);

    let sf = sf_bench(&device, (a.sf_steps / scale).max(200))?;

    let figures = Figures {
        backend: backend_name.to_string(),
        env_steps_per_s: env_rate,
        vec_env_steps_per_s: vec_rate,
        oracle_solves_per_s: oracle_rate,
        spec_evals_per_s: eval_rate,
        train_env_steps_per_s: steps as f64 / secs,
        train_updates_per_s: train_updates as f64 / secs,
        train_steps_timed: steps,
        train_batch_size: cfg.batch_size,
        train_specs_per_batch: cfg.specs_per_batch,
        train_parallel: a.parallel,
        baseline_networks: nets,
        baseline_env_steps_per_s: steps as f64 / b_secs,
        baseline_updates_per_s: (b.updates() - b_updates0) as f64 / b_secs,
        sf_env_steps_per_s: sf.steps as f64 / sf.train_secs,
        sf_steps_timed: sf.steps,
        sf_policies: sf.policies,
        sf_answer_ms_median: sf.answer_ms[sf.answer_ms.len() / 2],
        sf_answer_ms_max: *sf.answer_ms.last().unwrap_or(&f64::NAN),
        sf_answers_timed: sf.answer_ms.len(),
    };
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&figures).map_err(Failure::other)?
        );
    } else {
        println!("backend: {}", figures.backend);
        println!(
            "environment steps/s (12x12, single):       {:>14.0}",
            figures.env_steps_per_s
        );
        println!(
            "environment steps/s (12x12, 64 in lockstep): {:>12.0}",
            figures.vec_env_steps_per_s
        );
        println!(
            "oracle solves/s (12x12, optimum):          {:>14.0}",
            figures.oracle_solves_per_s
        );
        println!(
            "spec evaluations/s (batched, 3 objectives): {:>13.0}",
            figures.spec_evals_per_s
        );
        println!(
            "logic-agent training: {:.0} env steps/s, {:.1} updates/s (batch {} x {} specs, {} steps timed{})",
            figures.train_env_steps_per_s,
            figures.train_updates_per_s,
            figures.train_batch_size,
            figures.train_specs_per_batch,
            figures.train_steps_timed,
            if a.parallel { ", 2 threads" } else { "" }
        );
        println!(
            "baseline chunk training: {:.0} env steps/s per network, {:.1} updates/s ({} networks of batch {} each)",
            figures.baseline_env_steps_per_s,
            figures.baseline_updates_per_s,
            figures.baseline_networks,
            bcfg.batch_size
        );
        println!(
            "successor-feature agent (20x20, 6 objectives, {} policies): {:.0} env steps/s ({} steps timed); a new spec answered in every state in {:.2} ms median, {:.2} ms max ({} specs)",
            figures.sf_policies,
            figures.sf_env_steps_per_s,
            figures.sf_steps_timed,
            figures.sf_answer_ms_median,
            figures.sf_answer_ms_max,
            figures.sf_answers_timed
        );
    }
    Ok(())
}

/// What the successor-feature part of `bench` measured.
struct SfFigures {
    steps: usize,
    train_secs: f64,
    policies: usize,
    /// Milliseconds per new spec answered, sorted.
    answer_ms: Vec<f64>,
}

/// The successor-feature agent on 20x20 / 6 objectives: `steps` timed training steps at the
/// `zero-shot` defaults, then 50 unseen test specs each answered with the greedy GPI action in
/// every one of the 400 states (fingerprint, GPI values, argmax), timed one by one.
fn sf_bench(device: &burn::tensor::Device, steps: usize) -> Result<SfFigures, Failure> {
    let env = NavEnv::new(
        GridMap::builtin(20).map_err(Failure::other)?,
        6,
        ObsKind::OneHot,
    )
    .map_err(Failure::other)?;
    let (train, test) = specs::load_spec_set(6, specs::TENTHS)?;
    let zs = crate::run::config::ZeroShotConfig::default();
    let cfg = TrainConfig {
        total_steps: steps,
        ..zs.sf.train_config(&zs.train)
    };
    let cond = SfGpi::new(&train, 6, &zs.sf)?;
    let mut t = Trainer::new(&env, cond, &cfg, device)?;
    let start = Instant::now();
    t.run(steps, &mut |_| {})?;
    let train_secs = start.elapsed().as_secs_f64().max(1e-9);
    let sf = t.learner().sf();
    let od = morl_env::MoEnv::obs_dim(&env);
    let mut rows = vec![0.0f32; env.n_cells() * od];
    for (s, row) in rows.chunks_exact_mut(od).enumerate() {
        morl_env::TabularModel::observe_state(&env, s, row);
    }
    let mut answer_ms: Vec<f64> = test
        .iter()
        .take(50)
        .map(|spec| {
            let start = Instant::now();
            let w = sf.fingerprint(&CompiledSpec::new(spec));
            let q = sf.gpi_values(std::slice::from_ref(&w), &rows);
            black_box(agent::nets::host::argmax_rows(&q, sf.n_actions()));
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    answer_ms.sort_by(f64::total_cmp);
    Ok(SfFigures {
        steps,
        train_secs,
        policies: sf.n_policies(),
        answer_ms,
    })
}
