//! Tests that the agents learn (fixed seeds; the figures are asserted, measured with the exact oracle).

use agent::learn::config::{CurriculumConfig, TrainConfig};
use agent::learn::train::{Baselines, Logic, LogicTrainer, SingleSpec, Trainer};
use agent::score::record::summarise;
use agent::score::scoring::Scorer;
use burn::tensor::Device;
use morl_env::{GridMap, NavEnv, ObsKind};
use spec_lang::{Vocab, parse};

fn env5() -> NavEnv {
    NavEnv::new(GridMap::builtin(5).unwrap(), 2, ObsKind::OneHot).unwrap()
}

/// Settings for the small world (horizon 15): short schedules, the tuned DQN choices.
fn cfg5(seed: u64, steps: usize) -> TrainConfig {
    TrainConfig {
        seed,
        total_steps: steps,
        learning_starts: 500,
        buffer_size: 20_000,
        eps_decay_steps: steps / 4,
        curriculum: CurriculumConfig {
            period: steps / 40,
            ..Default::default()
        },
        ..Default::default()
    }
}

#[test]
fn single_spec_dqn_reaches_09_on_5x5() {
    let env = env5();
    let scorer = Scorer::new(env.clone()).unwrap();
    let dev = Device::flex();
    let texts = ["o1", "o2", "o1 >= .5 & o2", "!o1 | o2 <= .5"];
    let specs: Vec<_> = texts.iter().map(|t| parse(t).unwrap()).collect();
    let cfg = cfg5(11, 6_000);

    // Several baselines trained together (one batched network).
    let mut b = Trainer::new(&env, Baselines::new(&specs).unwrap(), &cfg, &dev).unwrap();
    b.run(cfg.total_steps, &mut |_| {}).unwrap();
    let policies = scorer.batched_policies(&b.model(), &dev).unwrap();
    let recs = scorer.score(&specs, &policies, b.step(), 50, 1).unwrap();
    for r in &recs {
        eprintln!(
            "baseline {:<20} normalised {:.3} (exact {:.2}, opt {:.2})",
            r.spec, r.normalised, r.exact, r.optimum
        );
    }
    assert!(recs.iter().all(|r| r.normalised >= 0.9), "{recs:?}");

    // The plain single-spec trainer on its own.
    let mut t = Trainer::new(&env, SingleSpec::new(&specs[2]), &cfg, &dev).unwrap();
    t.run(cfg.total_steps, &mut |_| {}).unwrap();
    let policy = scorer.plain_policy(&t.model(), &dev).unwrap();
    let s = &scorer
        .score(&specs[2..3], &[policy], t.step(), 0, 0)
        .unwrap()[0];
    eprintln!("dqn {} normalised {:.3}", specs[2], s.normalised);
    assert!(s.normalised >= 0.9, "{s:?}");
}

#[test]
fn logic_agent_generalises_to_unseen_specs_on_5x5() {
    let env = env5();
    let scorer = Scorer::new(env.clone()).unwrap();
    let dev = Device::flex();
    let vocab = Vocab::new(2);
    let set = spec_lang::spec_set(2, 5_000, 3);
    let test: Vec<_> = set.test.iter().take(50).cloned().collect();
    // A smaller encoder and Q-network than the paper's (the 2-objective language and 25 cells need
    // less), one update per step and γ 0.8 (15-step episodes).
    let cfg = TrainConfig {
        gamma: 0.8,
        update_every: 1,
        batch_size: 64,
        specs_per_batch: 8,
        enc_layers: 1,
        enc_hidden: 32,
        q_hidden: 64,
        eps_decay_steps: 4_000,
        curriculum: CurriculumConfig {
            period: 400,
            ..Default::default()
        },
        ..cfg5(5, 20_000)
    };
    let logic = Logic::new(&set.train, &vocab).unwrap();
    let mut t = Trainer::new(&env, logic, &cfg, &dev).unwrap();
    t.run(cfg.total_steps, &mut |_| {}).unwrap();
    let policies = scorer
        .logic_policies(&t.model(), &vocab, &test, &dev)
        .unwrap();
    let recs = scorer.score(&test, &policies, t.step(), 20, 9).unwrap();
    let s = summarise(&recs);
    eprintln!(
        "logic agent on {} unseen specs: mean {:.3} median {:.3} min {:.3}",
        s.n, s.mean, s.median, s.min
    );
    assert!(test.iter().all(|x| !set.train.contains(x)));
    assert!(s.mean >= 0.8, "{s:?}");

    // Warm start from the trained model on one spec keeps (or improves) its score.
    let spec = &test[0];
    let before = recs[0].normalised;
    let wcfg = TrainConfig {
        eps_start: 0.2,
        learning_starts: 200,
        ..cfg5(6, 2_000)
    };
    let mut w = LogicTrainer::warm_start(t.model(), &env, spec, &vocab, &wcfg, &dev).unwrap();
    w.run(2_000, &mut |_| {}).unwrap();
    let one = std::slice::from_ref(spec);
    let policies = scorer
        .logic_policies(&w.model(), &vocab, one, &dev)
        .unwrap();
    let after = scorer.score(one, &policies, w.step(), 0, 0).unwrap()[0].normalised;
    eprintln!("warm start on {spec}: {before:.3} -> {after:.3}");
    assert!(after >= 0.9_f64.min(before) - 0.05, "{before} -> {after}");
}
