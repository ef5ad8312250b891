//! Reproducibility and checkpoint/resume of the trainers (small runs on the 5×5 world).

use agent::checkpoint::Checkpoint;
use agent::config::{CurriculumConfig, TrainConfig};
use agent::eval::LogicEval;
use agent::model::LogicQ;
use agent::train::{DqnTrainer, LinearTrainer, LogicTrainer, observation_table};
use burn::tensor::Device;
use burn::tensor::{Tensor, TensorData};
use morl_env::{GridMap, NavEnv, ObsKind};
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

/// Q-values of every cell under a few specs: equal weights give equal values, bit for bit.
fn fingerprint(m: LogicQ) -> Vec<f32> {
    let ev = LogicEval::new(m, &env(), &Vocab::new(2), &Device::flex()).unwrap();
    ev.q_tables(&specs()[..5]).unwrap().concat()
}

fn states(dev: &Device) -> Tensor<2> {
    let e = env();
    Tensor::from_data(
        TensorData::new(observation_table(&e), [e.n_cells(), e.obs_size()]),
        dev,
    )
}

fn run_logic(cfg: &TrainConfig, steps: usize) -> LogicTrainer {
    let dev = Device::flex();
    let mut t = LogicTrainer::new(&env(), &specs(), &Vocab::new(2), cfg, &dev).unwrap();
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
    let mut resumed = LogicTrainer::resume(&env(), &specs(), &Vocab::new(2), &ck, &dev).unwrap();
    assert_eq!(resumed.step(), 417);
    resumed.run(300, &mut |_| {}).unwrap();
    assert_eq!(resumed.progress(), full.progress());
    assert!(
        fingerprint(resumed.model()) == fingerprint(full.model()),
        "resumed run differs"
    );
}

#[test]
fn linear_and_dqn_trainers_are_reproducible() {
    let cfg = small_cfg(6);
    let dev = Device::flex();
    let run_lin = || {
        let mut t = LinearTrainer::new(&env(), &cfg, &dev).unwrap();
        t.run(300, &mut |_| {}).unwrap();
        let w = Tensor::<2>::from_data(TensorData::new(vec![0.3f32, 0.7], [1, 2]), &dev);
        (t.progress(), t.model().q_values_pairs(states(&dev), w))
    };
    let (a, b) = (run_lin(), run_lin());
    assert!(a == b, "linear agent not reproducible");
    let spec = spec_lang::parse("o1 & o2").unwrap();
    let run_dqn = || {
        let mut t = DqnTrainer::new(&env(), &spec, &cfg, &dev).unwrap();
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

    let mut full = LinearTrainer::new(&env(), &cfg, &dev).unwrap();
    full.run(613, &mut |_| {}).unwrap();
    let mut first = LinearTrainer::new(&env(), &cfg, &dev).unwrap();
    first.run(313, &mut |_| {}).unwrap();
    let ck = Checkpoint::from_bytes(&first.checkpoint(true).unwrap().to_bytes().unwrap()).unwrap();
    assert_eq!(ck.header.kind, "linear");
    drop(first);
    let mut resumed = LinearTrainer::resume(&env(), &ck, &dev).unwrap();
    resumed.run(300, &mut |_| {}).unwrap();
    assert_eq!(resumed.progress(), full.progress());
    assert!(resumed.progress().updates > 0);
    assert!(
        resumed.model().q_values_pairs(states(&dev), w())
            == full.model().q_values_pairs(states(&dev), w()),
        "resumed linear run differs"
    );

    let spec = spec_lang::parse("o1 >= .5 | !o2").unwrap();
    let mut full = DqnTrainer::new(&env(), &spec, &cfg, &dev).unwrap();
    full.run(613, &mut |_| {}).unwrap();
    let mut first = DqnTrainer::new(&env(), &spec, &cfg, &dev).unwrap();
    first.run(313, &mut |_| {}).unwrap();
    let ck = Checkpoint::from_bytes(&first.checkpoint(true).unwrap().to_bytes().unwrap()).unwrap();
    drop(first);
    // A checkpoint of one kind is refused by the other trainers.
    assert!(LinearTrainer::resume(&env(), &ck, &dev).is_err());
    assert!(LogicTrainer::resume(&env(), &specs(), &Vocab::new(2), &ck, &dev).is_err());
    let mut resumed = DqnTrainer::resume(&env(), &spec, &ck, &dev).unwrap();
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
    assert!(LogicTrainer::new(&env(), &specs(), &Vocab::new(2), &bad, &dev).is_err());
    assert!(LogicTrainer::new(&env(), &[], &Vocab::new(2), &TrainConfig::default(), &dev).is_err());
    // An objective beyond the environment's two.
    let o3 = vec![spec_lang::parse("o3").unwrap()];
    assert!(LogicTrainer::new(&env(), &o3, &Vocab::new(3), &TrainConfig::default(), &dev).is_err());
    assert!(Checkpoint::from_bytes(b"MORLCKPT garbage").is_err());
}
