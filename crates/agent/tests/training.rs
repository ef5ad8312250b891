//! Reproducibility and checkpoint/resume of the training loop under every conditioning (small runs
//! on the 5×5 world), and its checks on the environment.

use agent::learn::checkpoint::Checkpoint;
use agent::learn::config::{CurriculumConfig, SpecPriorityConfig, TrainConfig};
use agent::learn::train::{
    BaselineTrainer, Baselines, Linear, Logic, LogicTrainer, SingleSpec, Trainer,
};
use agent::nets::model::LogicQ;
use burn::tensor::Device;
use burn::tensor::{Tensor, TensorData};
use morl_env::{GridMap, MoEnv, NavEnv, ObsKind};
use spec_lang::{Spec, Vocab};

fn env() -> NavEnv {
    NavEnv::new(GridMap::builtin(5).unwrap(), 2, ObsKind::OneHot).unwrap()
}

fn specs() -> Vec<Spec> {
    spec_lang::spec_set(2, 300, 7).train
}

fn small_cfg(seed: u64) -> TrainConfig {
    TrainConfig {
        seed,
        total_steps: 2_000,
        learning_starts: 100,
        buffer_size: 1_000,
        eps_decay_steps: 500,
        target_sync: 20,
        n_step: 3,
        // The default 16 specs per batch: the target-encoding cache and the running episode's
        // encoding travel in the checkpoint, so the resumed run is bit for bit the same.
        specs_per_batch: 16,
        curriculum: CurriculumConfig {
            period: 100,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The observation of every cell, row-major `[n_cells × obs_size]`.
fn observation_table(env: &NavEnv) -> Vec<f32> {
    let s = env.obs_size();
    let mut obs = vec![0.0f32; env.n_cells() * s];
    for (c, row) in obs.chunks_exact_mut(s).enumerate() {
        env.observe_cell(c, row);
    }
    obs
}

/// Q-values of every cell under a few specs: equal weights give equal values, bit for bit.
fn fingerprint(m: LogicQ) -> Vec<f32> {
    let dev = Device::flex();
    let vocab = Vocab::new(2);
    let tokens: Vec<Vec<u32>> = specs()[..5]
        .iter()
        .map(|s| vocab.encode_spec(s).unwrap())
        .collect();
    m.q_values_pairs(states(&dev), m.encode_specs(&tokens, &dev))
}

fn states(dev: &Device) -> Tensor<2> {
    let e = env();
    Tensor::from_data(
        TensorData::new(observation_table(&e), [e.n_cells(), e.obs_size()]),
        dev,
    )
}

fn logic() -> Logic {
    Logic::new(&specs(), &Vocab::new(2)).unwrap()
}

fn run_logic(cfg: &TrainConfig, steps: usize) -> LogicTrainer<NavEnv> {
    let dev = Device::flex();
    let mut t = Trainer::new(&env(), logic(), cfg, &dev).unwrap();
    t.run(steps, &mut |_| {}).unwrap();
    t
}

#[test]
fn same_seed_same_run_different_seed_different_run() {
    let cfg = small_cfg(3);
    let a = run_logic(&cfg, 400);
    let b = run_logic(&cfg, 400);
    assert_eq!(a.progress(), b.progress());
    assert!(a.updates() > 0);
    assert!(
        fingerprint(a.model()) == fingerprint(b.model()),
        "same seed, different weights"
    );
    let c = run_logic(&small_cfg(4), 400);
    assert!(
        fingerprint(a.model()) != fingerprint(c.model()),
        "different seeds, same weights"
    );
}

#[test]
fn checkpoint_resumes_identically() {
    let cfg = small_cfg(5);
    let dev = Device::flex();
    // Uninterrupted: 417 + 300 steps (the checkpoint falls inside an episode).
    let full = run_logic(&cfg, 717);
    // Interrupted: 417 steps, checkpoint to bytes, resume, 300 more.
    let first = run_logic(&cfg, 417);
    let bytes = first.checkpoint(true).unwrap().to_bytes().unwrap();
    drop(first);
    let ck = Checkpoint::from_bytes(&bytes).unwrap();
    assert_eq!(ck.header.step, 417);
    let mut resumed = Trainer::resume(&env(), logic(), &ck, &dev).unwrap();
    assert_eq!(resumed.step(), 417);
    resumed.run(300, &mut |_| {}).unwrap();
    assert_eq!(resumed.progress(), full.progress());
    assert!(
        fingerprint(resumed.model()) == fingerprint(full.model()),
        "resumed run differs"
    );
}

#[test]
fn sampling_by_td_error_changes_the_run_and_resumes_identically() {
    let uniform = small_cfg(5);
    let cfg = TrainConfig {
        spec_priority: Some(SpecPriorityConfig {
            episodes: true,
            ..Default::default()
        }),
        ..uniform.clone()
    };
    let dev = Device::flex();
    let full = run_logic(&cfg, 717);
    assert!(
        fingerprint(full.model()) != fingerprint(run_logic(&uniform, 717).model()),
        "weighted sampling trained the uniform run"
    );
    let first = run_logic(&cfg, 417);
    let ck = Checkpoint::from_bytes(&first.checkpoint(true).unwrap().to_bytes().unwrap()).unwrap();
    assert_eq!(ck.header.spec_weights.len(), specs().len());
    // Some specifications have been scored (weights away from the initial score 1's).
    assert!(ck.header.spec_weights.iter().any(|&w| w != 1 << 20));
    let mut resumed = Trainer::resume(&env(), logic(), &ck, &dev).unwrap();
    resumed.run(300, &mut |_| {}).unwrap();
    assert_eq!(resumed.progress(), full.progress());
    assert!(
        fingerprint(resumed.model()) == fingerprint(full.model()),
        "resumed run differs"
    );
    // Weights the run's specifications do not fit are refused, not ignored.
    let mut bad = ck.clone();
    bad.header.spec_weights.pop();
    let err = Trainer::resume(&env(), logic(), &bad, &dev).err().unwrap();
    assert!(err.to_string().contains("specification weights"), "{err}");
}

#[test]
fn linear_and_dqn_trainers_are_reproducible() {
    let cfg = small_cfg(6);
    let dev = Device::flex();
    let run_lin = || {
        let mut t = Trainer::new(&env(), Linear::new(2), &cfg, &dev).unwrap();
        t.run(300, &mut |_| {}).unwrap();
        let w = Tensor::<2>::from_data(TensorData::new(vec![0.3f32, 0.7], [1, 2]), &dev);
        (t.progress(), t.model().q_values_pairs(states(&dev), w))
    };
    let (a, b) = (run_lin(), run_lin());
    assert!(a == b, "linear agent not reproducible");
    let spec = spec_lang::parse("o1 & o2").unwrap();
    let run_dqn = || {
        let mut t = Trainer::new(&env(), SingleSpec::new(&spec), &cfg, &dev).unwrap();
        let mut hooks = 0;
        t.run(300, &mut |_| hooks += 1).unwrap();
        assert_eq!(hooks, 300);
        (t.progress(), t.model().q_values(states(&dev)))
    };
    let (a, b) = (run_dqn(), run_dqn());
    assert!(a == b, "dqn not reproducible");
}

#[test]
fn linear_and_dqn_checkpoints_resume_identically() {
    let cfg = small_cfg(8);
    let dev = Device::flex();
    let w = || Tensor::<2>::from_data(TensorData::new(vec![0.6f32, 0.4], [1, 2]), &dev);

    let mut full = Trainer::new(&env(), Linear::new(2), &cfg, &dev).unwrap();
    full.run(613, &mut |_| {}).unwrap();
    let mut first = Trainer::new(&env(), Linear::new(2), &cfg, &dev).unwrap();
    first.run(313, &mut |_| {}).unwrap();
    let ck = Checkpoint::from_bytes(&first.checkpoint(true).unwrap().to_bytes().unwrap()).unwrap();
    assert_eq!(ck.header.kind, "linear");
    drop(first);
    let mut resumed = Trainer::resume(&env(), Linear::new(2), &ck, &dev).unwrap();
    resumed.run(300, &mut |_| {}).unwrap();
    assert_eq!(resumed.progress(), full.progress());
    assert!(resumed.progress().updates > 0);
    assert!(
        resumed.model().q_values_pairs(states(&dev), w())
            == full.model().q_values_pairs(states(&dev), w()),
        "resumed linear run differs"
    );

    let spec = spec_lang::parse("o1 >= .5 | !o2").unwrap();
    let mut full = Trainer::new(&env(), SingleSpec::new(&spec), &cfg, &dev).unwrap();
    full.run(613, &mut |_| {}).unwrap();
    let mut first = Trainer::new(&env(), SingleSpec::new(&spec), &cfg, &dev).unwrap();
    first.run(313, &mut |_| {}).unwrap();
    let ck = Checkpoint::from_bytes(&first.checkpoint(true).unwrap().to_bytes().unwrap()).unwrap();
    drop(first);
    // A checkpoint of one kind is refused by the other trainers.
    assert!(Trainer::resume(&env(), Linear::new(2), &ck, &dev).is_err());
    assert!(Trainer::resume(&env(), logic(), &ck, &dev).is_err());
    let mut resumed = Trainer::resume(&env(), SingleSpec::new(&spec), &ck, &dev).unwrap();
    resumed.run(300, &mut |_| {}).unwrap();
    assert_eq!(resumed.progress(), full.progress());
    assert!(
        resumed.model().q_values(states(&dev)) == full.model().q_values(states(&dev)),
        "resumed dqn run differs"
    );
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let dev = Device::flex();
    let bad = TrainConfig {
        gamma: 1.5,
        ..Default::default()
    };
    assert!(Trainer::new(&env(), logic(), &bad, &dev).is_err());
    assert!(Logic::new(&[], &Vocab::new(2)).is_err());
    // An objective beyond the environment's two.
    let o3 = vec![spec_lang::parse("o3").unwrap()];
    let three = Logic::new(&o3, &Vocab::new(3)).unwrap();
    assert!(Trainer::new(&env(), three, &TrainConfig::default(), &dev).is_err());
    assert!(Checkpoint::from_bytes(b"MORLCKPT garbage").is_err());
}

#[test]
fn batched_baselines_checkpoint_and_resume_identically() {
    let cfg = small_cfg(9);
    let dev = Device::flex();
    let specs: Vec<Spec> = ["o1", "o2 >= .5", "!o1 | o2"]
        .iter()
        .map(|t| spec_lang::parse(t).unwrap())
        .collect();
    let cond = || Baselines::new(&specs).unwrap();
    let mut full = Trainer::new(&env(), cond(), &cfg, &dev).unwrap();
    full.run(520, &mut |_| {}).unwrap();
    let mut first = Trainer::new(&env(), cond(), &cfg, &dev).unwrap();
    first.run(263, &mut |_| {}).unwrap();
    let ck = Checkpoint::from_bytes(&first.checkpoint(true).unwrap().to_bytes().unwrap()).unwrap();
    assert_eq!(ck.header.kind, "baselines");
    assert_eq!(ck.header.actors.len(), 3);
    drop(first);
    let mut resumed = Trainer::resume(&env(), cond(), &ck, &dev).unwrap();
    resumed.run(257, &mut |_| {}).unwrap();
    assert_eq!(resumed.progress(), full.progress());
    let q = |t: &BaselineTrainer<NavEnv>| {
        let s = states(&dev);
        let [cells, d] = s.dims();
        let all = Tensor::<3>::from_data(
            TensorData::new(
                (0..3)
                    .flat_map(|_| observation_table(&env()))
                    .collect::<Vec<f32>>(),
                [3, cells, d],
            ),
            &dev,
        );
        t.model().q_values(all)
    };
    assert!(q(&resumed) == q(&full), "resumed baselines differ");
    // Two baselines' checkpoint does not resume three.
    let two = Baselines::new(&specs[..2]).unwrap();
    assert!(Trainer::resume(&env(), two, &ck, &dev).is_err());
}

/// A world that breaks the contract: its second objective pays 1.5.
#[derive(Clone)]
struct TooRich;

impl MoEnv for TooRich {
    fn name(&self) -> String {
        "too-rich".into()
    }
    fn obs_dim(&self) -> usize {
        1
    }
    fn n_actions(&self) -> usize {
        2
    }
    fn n_objectives(&self) -> usize {
        2
    }
    fn horizon(&self) -> usize {
        5
    }
    fn reset(&mut self, _: Option<u64>, obs: &mut [f32]) {
        obs[0] = 0.0;
    }
    fn step(&mut self, _: usize, reward: &mut [f32], obs: &mut [f32]) -> (bool, bool) {
        reward[..2].copy_from_slice(&[0.5, 1.5]);
        obs[0] = 1.0;
        (true, false)
    }
}

#[test]
fn rewards_outside_the_unit_interval_stop_training_with_a_named_error() {
    let dev = Device::flex();
    let spec = spec_lang::parse("o1").unwrap();
    let mut t = Trainer::new(&TooRich, SingleSpec::new(&spec), &small_cfg(1), &dev).unwrap();
    let e = t.run(3, &mut |_| {}).unwrap_err().to_string();
    assert!(
        e.contains("too-rich") && e.contains("objective 2") && e.contains("1.5"),
        "{e}"
    );
}
