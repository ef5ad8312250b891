//! The successor-feature GPI agent (issue 27): its learned features converge to the exact ones on
//! a tiny world, its runs resume bit for bit, its alphabet cap is enforced, and its GPI values and
//! fingerprints keep their laws.

use std::sync::OnceLock;

use agent::Error;
use agent::learn::checkpoint::Checkpoint;
use agent::learn::config::TrainConfig;
use agent::learn::successor::SfGpiConfig;
use agent::learn::train::{Linear, SfGpi, SfGpiTrainer, Trainer};
use agent::nets::successor::SfModel;
use agent::nets::successor_compact;
use burn::tensor::Device;
use morl_env::{DiscountedModel, GridMap, MoEnv, NavEnv, ObsKind, RewardAlphabet, fingerprint};
use proptest::prelude::*;
use spec_lang::{CompiledSpec, GeneratorConfig, Spec};

/// A 4×4 world with one road and one hazard cell; with four objectives (road, hazard, right,
/// up) every cell has its own reward vector.
const TINY: &str = ".#..\n....\n..H.\n....\n";

fn tiny(slip: f64) -> NavEnv {
    NavEnv::new(GridMap::parse(TINY).unwrap(), 4, ObsKind::OneHot)
        .unwrap()
        .with_slip(slip)
        .unwrap()
}

fn nav5() -> NavEnv {
    NavEnv::new(GridMap::builtin(5).unwrap(), 2, ObsKind::OneHot).unwrap()
}

fn parse_all(texts: &[&str]) -> Vec<Spec> {
    texts.iter().map(|t| spec_lang::parse(t).unwrap()).collect()
}

/// The agent's settings with `policies` policies and discount `gamma` (the rest the defaults).
fn sf_cfg(policies: usize, gamma: f64) -> SfGpiConfig {
    SfGpiConfig {
        policies,
        gamma,
        ..SfGpiConfig::default()
    }
}

/// The loop's settings of a successor-feature run, as `zero-shot` makes them: the features'
/// discount, batch size, update period and TD window are `sf`'s; ε falls from 1 to `eps_end`.
fn loop_cfg(seed: u64, sf: &SfGpiConfig, eps_end: f64) -> TrainConfig {
    TrainConfig {
        seed,
        learning_starts: 50,
        buffer_size: 2_000,
        eps_start: 1.0,
        eps_end,
        eps_decay_steps: 300,
        ..sf.train_config(&TrainConfig::default())
    }
}

/// A fresh sf-gpi trainer of `specs` (its policies the first `sf.policies`) in `env`.
fn trainer<E: MoEnv + Clone>(
    env: &E,
    specs: &[Spec],
    sf: &SfGpiConfig,
    cfg: &TrainConfig,
) -> SfGpiTrainer<E> {
    let cond = SfGpi::new(specs, env.n_objectives(), sf).unwrap();
    Trainer::new(env, cond, cfg, &Device::flex()).unwrap()
}

/// [`trainer`] after `steps` steps.
fn trained<E: MoEnv + Clone>(
    env: &E,
    specs: &[Spec],
    sf: &SfGpiConfig,
    cfg: &TrainConfig,
    steps: usize,
) -> SfGpiTrainer<E> {
    let mut t = trainer(env, specs, sf, cfg);
    t.run(steps, &mut |_| {}).unwrap();
    t
}

/// `ψ_k(s, a)[j]` of a model's row (0 for a symbol met after the row was last written).
fn feature(m: &SfModel, row: usize, j: usize, a: usize, k: usize) -> f32 {
    let ka = m.n_policies() * m.n_actions();
    m.psi(row)
        .get(j * ka + a * m.n_policies() + k)
        .copied()
        .unwrap_or(0.0)
}

/// `ψ_k(s, a) · w` of a model's row, in `f64`, over the symbols `w` and the row both have.
fn dot(m: &SfModel, row: usize, a: usize, k: usize, w: &[f32]) -> f64 {
    w.iter()
        .enumerate()
        .map(|(j, &x)| f64::from(feature(m, row, j, a, k)) * f64::from(x))
        .sum()
}

/// The best action of reachable state `s` under the values `q` (`[state × action]`) and its lead
/// over every action of other outcomes (infinite when all actions have its outcomes): where the
/// lead is clear, the greedy action is determined.
fn best_and_lead(model: &DiscountedModel, q: &[f64], s: usize) -> (usize, f64) {
    let n = model.n_actions();
    let qs = &q[s * n..(s + 1) * n];
    let best = (0..n).fold(0, |b, a| if qs[a] > qs[b] { a } else { b });
    let lead = (0..n)
        .filter(|&a| model.outcomes(s, a) != model.outcomes(s, best))
        .map(|a| qs[best] - qs[a])
        .fold(f64::INFINITY, f64::min);
    (best, lead)
}

/// Whether every state reached after taking `a` in `s` and then following `policy` (outcomes of
/// non-zero probability) is marked in `clear`.
fn reaches_only(
    model: &DiscountedModel,
    policy: &[usize],
    clear: &[bool],
    s: usize,
    a: usize,
) -> bool {
    let next = |s: usize, a: usize| {
        model
            .outcomes(s, a)
            .iter()
            .filter(|t| !t.terminated())
            .map(|t| t.next as usize)
            .collect::<Vec<_>>()
    };
    let mut seen = vec![false; model.n_reached()];
    let mut todo = next(s, a);
    while let Some(x) = todo.pop() {
        if !std::mem::replace(&mut seen[x], true) {
            if !clear[x] {
                return false;
            }
            todo.extend(next(x, policy[x]));
        }
    }
    true
}

/// The policies of the tiny world's tests: specs whose optimal policies meet few ties between
/// actions of different outcomes there.
const TINY_SPECS: [&str; 4] = [
    "!o1 & o4",
    "!o2 & o4",
    "o1 <= 1 & (o1 | o4 <= .9 & o2 <= .8) & !o4",
    "(!o3 & o2 | !o3 | o3 <= .3 & o2 >= .4) & (!o2 | o1 >= .1)",
];

/// A trainer of [`TINY_SPECS`] on the 4×4 world with `slip` after `steps` steps of uniformly
/// random behaviour: every policy learns off-policy from the same transitions, each `(s, a)`
/// replayed about `steps / 2` times.
fn tiny_trained(slip: f64, steps: usize) -> (NavEnv, SfGpiTrainer<NavEnv>) {
    let env = tiny(slip);
    let sf = sf_cfg(TINY_SPECS.len(), 0.9);
    let t = trained(
        &env,
        &parse_all(&TINY_SPECS),
        &sf,
        &loop_cfg(11, &sf, 1.0),
        steps,
    );
    (env, t)
}

/// Checks a tiny-world run against the exact solution (γ = 0.9, the features' discount; value
/// iteration and `DiscountedModel::successor_features` to 1e-10), for each policy and every cell
/// and action:
/// - the value `ψ_k(s, a)·w_k` is within `q_tol` of the exact optimal `Q*_k(s, a)`;
/// - wherever the exact optimal action leads every action of other outcomes by more than
///   `2·q_tol` (a *clear* choice), the learned greedy action (on the learner's own values
///   `SfModel::own_q`) has the optimal action's outcomes;
/// - each feature `ψ_k(s, a)[j]` is within `psi_tol` of the exact successor features of the
///   learned greedy policy (one step of lookahead by `sf_q` with a one-hot weight), for every
///   `(s, a)` from which that policy meets clear choices only (where actions of other outcomes
///   tie, the tied policies' features differ while their values do not, and a learner may hold
///   any mixture of them).
///
/// Returns how many choices were clear and how many `(policy, s, a)` had their features compared.
fn check_against_the_exact_solution(
    env: &NavEnv,
    specs: &[Spec],
    learned: &SfModel,
    q_tol: f64,
    psi_tol: f64,
) -> (usize, usize) {
    let exact = DiscountedModel::new(env, 64).unwrap();
    let alphabet = exact.alphabet();
    assert_eq!(
        learned.alphabet().len(),
        alphabet.len(),
        "every symbol is met"
    );
    // The learned symbols' indices in the exact alphabet.
    let to_exact: Vec<usize> = learned
        .alphabet()
        .vectors()
        .map(|v| alphabet.index_of(v).expect("a symbol of the world"))
        .collect();
    let (gamma, tol) = (0.9, 1e-10);
    let (n_s, n_a) = (exact.n_reached(), env.n_actions());
    let mut obs = vec![0.0; env.obs_dim()];
    let rows: Vec<usize> = exact
        .states()
        .iter()
        .map(|&cell| {
            env.observe_cell(cell, &mut obs);
            learned.row(&obs).expect("every cell is met")
        })
        .collect();
    let (mut decided, mut compared) = (0, 0);
    let (mut q_err, mut psi_err) = (0f64, 0f64);
    for (k, spec) in specs.iter().enumerate() {
        let at = |s: usize| format!("{spec}, cell {}", exact.states()[s]);
        let w = fingerprint(&CompiledSpec::new(spec), alphabet);
        let v = exact.optimal_values(&w, gamma, tol).unwrap();
        let mut q_star = Vec::new();
        for s in 0..n_s {
            q_star.extend((0..n_a).map(|a| exact.lookahead(s, a, &w, &v, gamma)));
        }
        let own = |s: usize, a: usize| learned.own_q(rows[s])[k * n_a + a];
        let greedy: Vec<usize> = (0..n_s)
            .map(|s| (0..n_a).fold(0, |b, a| if own(s, a) > own(s, b) { a } else { b }))
            .collect();
        let mut clear = vec![false; n_s];
        for s in 0..n_s {
            for a in 0..n_a {
                let got = dot(learned, rows[s], a, k, learned.policy_weights(k));
                let want = q_star[s * n_a + a];
                q_err = q_err.max((got - want).abs());
                assert!(
                    (got - want).abs() <= q_tol,
                    "{}, action {a}: value {got} vs exact {want}",
                    at(s)
                );
            }
            let (best, lead) = best_and_lead(&exact, &q_star, s);
            if lead > 2.0 * q_tol {
                clear[s] = true;
                decided += 1;
                assert_eq!(
                    exact.outcomes(s, greedy[s]),
                    exact.outcomes(s, best),
                    "{}: the learned greedy action is not optimal",
                    at(s)
                );
            }
        }
        let sf_exact = exact.successor_features(&greedy, gamma, tol).unwrap();
        for (s, &row) in rows.iter().enumerate() {
            for a in (0..n_a).filter(|&a| reaches_only(&exact, &greedy, &clear, s, a)) {
                compared += 1;
                for (j, &jx) in to_exact.iter().enumerate() {
                    let mut onehot = vec![0.0; alphabet.len()];
                    onehot[jx] = 1.0;
                    let want = exact.sf_q(&sf_exact, s, a, &onehot);
                    let got = f64::from(feature(learned, row, j, a, k));
                    psi_err = psi_err.max((got - want).abs());
                    assert!(
                        (got - want).abs() <= psi_tol,
                        "{}, action {a}, symbol {j}: feature {got} vs exact {want}",
                        at(s)
                    );
                }
            }
        }
    }
    let all = specs.len() * n_s;
    eprintln!(
        "{decided} clear choices of {all}, {compared} features compared of {}; largest errors: \
         value {q_err}, feature {psi_err}",
        all * n_a
    );
    (decided, compared)
}

/// Learned successor features converge to the exact ones in a deterministic world: after 6000
/// steps on the 4×4 world with slip 0, the values to within 1e-3 and the features to within 1e-3
/// ([`check_against_the_exact_solution`]), most choices clear and most features compared (a test
/// of the policies and the features, not only of the values). The features are bounded by
/// `1/(1−γ)` = 10, so both tolerances are 1e-4 of their range: a sound TD learner reaches them
/// in a deterministic world whatever its step sizes, as long as they do not fall below a few
/// hundredths.
#[test]
fn learned_features_converge_to_the_exact_ones_on_a_tiny_world() {
    let (env, t) = tiny_trained(0.0, 6_000);
    let (decided, compared) = check_against_the_exact_solution(
        &env,
        t.conditioning().policies(),
        t.learner().sf(),
        1e-3,
        1e-3,
    );
    let all = TINY_SPECS.len() * env.n_cells();
    assert!(2 * decided > all, "{decided} clear choices of {all}");
    assert!(
        2 * compared > all * 4,
        "{compared} features compared of {}",
        all * 4
    );
}

/// The same in the stochastic world (slip 0.1), after 100 000 steps (each pair experienced some
/// 1500 times): the values to within 0.15 (1.5e-2 of their range: what the sampling error of the
/// outcomes experienced allows, about `1/√1500` of a value's spread between neighbours, amplified
/// by `γ/(1−γ)`), and most choices (those led by more than 0.3) optimal. Every state is reachable
/// from every pair when moves slip, so the features are compared only for policies with clear
/// choices everywhere (the deterministic world checks them).
#[test]
fn learned_values_converge_to_the_exact_ones_on_a_slippery_tiny_world() {
    let (env, t) = tiny_trained(0.1, 100_000);
    let (decided, _) = check_against_the_exact_solution(
        &env,
        t.conditioning().policies(),
        t.learner().sf(),
        0.15,
        0.15,
    );
    let all = TINY_SPECS.len() * env.n_cells();
    assert!(2 * decided > all, "{decided} clear choices of {all}");
}

/// An agent file's compact form of a learned model (its counted outcomes and greedy policies,
/// `nets::successor_compact`) rebuilds features that pass the same checks against the exact
/// solution as the learned ones, in the deterministic world and the slippery one; it is a small
/// fraction of the full model's bytes.
#[test]
fn compact_models_rebuild_features_that_match_the_exact_solution() {
    for (slip, steps, tol) in [(0.0, 6_000, 1e-3), (0.1, 100_000, 0.15)] {
        let (env, t) = tiny_trained(slip, steps);
        let full = t.learner().sf();
        let bytes = successor_compact::encode(full, 0.9).unwrap();
        assert!(bytes.len() * 4 < full.to_bytes().len());
        let back = successor_compact::decode(&bytes).unwrap();
        let (decided, _) =
            check_against_the_exact_solution(&env, t.conditioning().policies(), &back, tol, tol);
        let all = TINY_SPECS.len() * env.n_cells();
        assert!(2 * decided > all, "{decided} clear choices of {all}");
    }
}

/// The behaviour tries every action at an observation before repeating one (`try_untried`, on by
/// default): with no exploration at all (ε = 0), every observation met more than `A` times as
/// the start of a step has every action experienced. Off, greedy steps repeat an action there
/// for good, and some observation is left with an action never taken.
#[test]
fn untried_actions_are_taken_first() {
    let env = nav5();
    let untried_after_visits = |try_untried: bool| {
        let sf = SfGpiConfig {
            try_untried,
            ..sf_cfg(4, 0.95)
        };
        let cfg = TrainConfig {
            eps_start: 0.0,
            eps_end: 0.0,
            ..loop_cfg(7, &sf, 0.0)
        };
        let t = trained(&env, &nav5_specs(), &sf, &cfg, 1_500);
        let m = t.learner().sf();
        let a = m.n_actions();
        (0..m.n_observations())
            .filter(|&row| {
                let visits: u32 = (0..a).map(|x| m.seen(row, x).1).sum();
                visits as usize > a && (0..a).any(|x| m.seen(row, x).1 == 0)
            })
            .count()
    };
    assert!(SfGpiConfig::default().try_untried);
    assert_eq!(untried_after_visits(true), 0);
    assert!(untried_after_visits(false) > 0);
}

/// Policy `k`'s own values stay its features' values under its fingerprint: after a long run
/// (20 000 steps on the slippery tiny world, each `(s, a)` updated about 10 000 times, long after
/// the features settled), `Q_k(s, a)` kept beside the features agrees with `ψ_k(s, a)·w_k` to within
/// 1e-4 of `max(1, |Q|)` on every row (what rounding in other orders of summation allows; the own
/// values pick the greedy actions the features bootstrap from, the features' values are what
/// GPI ranks).
#[test]
fn own_values_stay_the_features_values_over_a_long_run() {
    let (_, t) = tiny_trained(0.1, 20_000);
    let m = t.learner().sf();
    let n_a = m.n_actions();
    let mut worst = (0f64, String::new());
    for row in 0..m.n_observations() {
        for k in 0..m.n_policies() {
            for a in 0..n_a {
                let q = f64::from(m.own_q(row)[k * n_a + a]);
                let by_psi = dot(m, row, a, k, m.policy_weights(k));
                let off = (q - by_psi).abs() / q.abs().max(1.0);
                if off > worst.0 {
                    worst = (
                        off,
                        format!("row {row}, policy {k}, action {a}: {q} vs {by_psi}"),
                    );
                }
            }
        }
    }
    assert!(
        worst.0 <= 1e-4,
        "own values drift from the features' values: {}",
        worst.1
    );
}

/// A model learned on the 5×5 world (slip 0.1) with four policies, ε falling to 0.05 (so that the
/// policies act by GPI): what the property tests read.
fn learned_model() -> &'static SfModel {
    static MODEL: OnceLock<SfModel> = OnceLock::new();
    MODEL.get_or_init(|| {
        let sf = sf_cfg(4, 0.95);
        let t = trained(&nav5(), &nav5_specs(), &sf, &loop_cfg(3, &sf, 0.05), 1_500);
        t.learner().sf().clone()
    })
}

/// The training specifications of the 5×5 runs.
fn nav5_specs() -> Vec<Spec> {
    spec_lang::spec_set(2, 40, 7).train
}

/// The sf-gpi trainer resumes bit for bit: a run checkpointed (with its replay) at step 417,
/// inside an episode, written to bytes, read back and resumed for 300 steps ends with the same
/// progress, the same model bytes and the same checkpoint bytes as the uninterrupted run of 717
/// steps; the checkpoint is refused by another conditioning and by other policies.
#[test]
fn an_sf_gpi_run_resumes_bit_for_bit() {
    let env = nav5();
    let specs = nav5_specs();
    let sf = sf_cfg(4, 0.95);
    let cfg = loop_cfg(5, &sf, 0.05);
    let dev = Device::flex();
    let full = trained(&env, &specs, &sf, &cfg, 717);
    let first = trained(&env, &specs, &sf, &cfg, 417);
    assert_ne!(417 % env.horizon(), 0, "the cut falls inside an episode");
    let bytes = first.checkpoint(true).unwrap().to_bytes().unwrap();
    drop(first);
    let ck = Checkpoint::from_bytes(&bytes).unwrap();
    assert_eq!((ck.header.kind.as_str(), ck.header.step), ("sf-gpi", 417));
    let cond = || SfGpi::new(&specs, 2, &sf).unwrap();
    let mut resumed = Trainer::resume(&env, cond(), &ck, &dev).unwrap();
    assert_eq!(resumed.step(), 417);
    resumed.run(300, &mut |_| {}).unwrap();
    assert_eq!(resumed.progress(), full.progress());
    assert!(full.progress().updates > 0);
    assert!(
        resumed.learner().sf().to_bytes() == full.learner().sf().to_bytes(),
        "the resumed run's successor features differ"
    );
    assert!(
        resumed.checkpoint(true).unwrap().to_bytes().unwrap()
            == full.checkpoint(true).unwrap().to_bytes().unwrap(),
        "the resumed run's checkpoint differs"
    );
    // Another conditioning, or other policies, do not resume it.
    assert!(Trainer::resume(&env, Linear::new(2), &ck, &dev).is_err());
    let others = SfGpi::new(&specs[1..], 2, &sf).unwrap();
    let e = Trainer::resume(&env, others, &ck, &dev).err().unwrap();
    assert!(matches!(e, Error::Checkpoint(_)), "{e}");
    // Nor do other agent settings that the loop's configuration does not hold: the error names
    // each of them.
    let other_sf = SfGpiConfig {
        step_size: 0.5,
        try_untried: !sf.try_untried,
        ..sf.clone()
    };
    let e = Trainer::resume(&env, SfGpi::new(&specs, 2, &other_sf).unwrap(), &ck, &dev)
        .err()
        .unwrap();
    let msg = e.to_string();
    assert!(
        matches!(e, Error::Checkpoint(_))
            && msg.contains("step_size")
            && msg.contains("try_untried"),
        "{msg}"
    );
}

/// A warm start gains the spec as one more policy and keeps the rest: before training, every
/// other policy's features and own values and every count are the loaded model's, the new
/// policy's features and values zero; training on the spec learns its values from the counts
/// and new experience; the warm run resumes bit for bit; a spec beyond the world's objectives
/// is refused.
#[test]
fn a_warm_start_adds_the_spec_as_one_more_policy() {
    let env = nav5();
    let base = learned_model();
    let spec = spec_lang::parse("o2 >= .5 & !o1").unwrap();
    let m = base.with_policy(&spec).unwrap();
    let (k, a) = (base.n_policies(), base.n_actions());
    assert_eq!(m.n_policies(), k + 1);
    assert_eq!(m.policy_specs()[k], spec);
    for row in 0..base.n_observations() {
        for j in 0..base.alphabet().len() {
            for x in 0..a {
                for p in 0..k {
                    assert_eq!(
                        feature(&m, row, j, x, p).to_bits(),
                        feature(base, row, j, x, p).to_bits()
                    );
                }
                assert_eq!(feature(&m, row, j, x, k), 0.0);
            }
        }
        for x in 0..a {
            assert_eq!(m.seen(row, x), base.seen(row, x));
            assert_eq!(m.own_q(row)[k * a + x], 0.0);
            for p in 0..k {
                assert_eq!(m.own_q(row)[p * a + x], base.own_q(row)[p * a + x]);
            }
        }
    }
    let sf = sf_cfg(4, 0.95);
    let cfg = loop_cfg(9, &sf, 0.05);
    let dev = Device::flex();
    let warm = |steps: usize| {
        let mut t = Trainer::warm_start_sf(base, &env, &spec, &cfg, &sf, &dev).unwrap();
        t.run(steps, &mut |_| {}).unwrap();
        t
    };
    let full = warm(500);
    let learned = full.learner().sf();
    assert_eq!(learned.n_policies(), k + 1);
    let valued = (0..learned.n_observations())
        .filter(|&row| learned.own_q(row)[k * a..].iter().any(|&q| q != 0.0))
        .count();
    assert!(
        2 * valued > learned.n_observations(),
        "the new policy learned values at {valued} of {} observations",
        learned.n_observations()
    );
    // Resumed as a killed job is (`train_run`): a fresh warm start restored from the checkpoint.
    let first = warm(300);
    let ck = Checkpoint::from_bytes(&first.checkpoint(true).unwrap().to_bytes().unwrap()).unwrap();
    drop(first);
    let mut resumed = Trainer::warm_start_sf(base, &env, &spec, &cfg, &sf, &dev).unwrap();
    resumed.restore(&ck).unwrap();
    assert_eq!(resumed.step(), 300);
    resumed.run(200, &mut |_| {}).unwrap();
    assert_eq!(resumed.progress(), full.progress());
    assert!(resumed.learner().sf().to_bytes() == full.learner().sf().to_bytes());
    assert!(
        resumed.checkpoint(true).unwrap().to_bytes().unwrap()
            == full.checkpoint(true).unwrap().to_bytes().unwrap(),
        "the resumed warm run's checkpoint differs"
    );
    // The settings a warm start overrides (its policies, its episodes' specs) do not stop a
    // resume; one it acts on does.
    let moot = SfGpiConfig {
        policies: sf.policies + 7,
        policy_episodes: 0.25,
        ..sf.clone()
    };
    let mut again = Trainer::warm_start_sf(base, &env, &spec, &cfg, &moot, &dev).unwrap();
    again.restore(&ck).unwrap();
    let other = SfGpiConfig {
        step_size: sf.step_size / 2.0,
        ..sf.clone()
    };
    let mut refused = Trainer::warm_start_sf(base, &env, &spec, &cfg, &other, &dev).unwrap();
    let e = refused.restore(&ck).err().unwrap();
    assert!(e.to_string().contains("step_size"), "{e}");
    let beyond = spec_lang::parse("o3").unwrap();
    assert!(base.with_policy(&beyond).is_err());
}

/// A world emitting more distinct reward vectors than `alphabet_cap` stops training with an input
/// error naming the cap and the count; a cap of exactly the world's alphabet trains.
#[test]
fn a_world_beyond_the_alphabet_cap_is_refused_naming_the_cap_and_the_count() {
    let env = tiny(0.0);
    let n = RewardAlphabet::of_model(&env, 1_000).unwrap().len();
    assert!(n > 3, "{n}");
    let specs = parse_all(&["o1", "o2"]);
    let capped = |cap: usize| SfGpiConfig {
        alphabet_cap: cap,
        ..sf_cfg(2, 0.9)
    };
    let sf = capped(2);
    let mut t = trainer(&env, &specs, &sf, &loop_cfg(1, &sf, 1.0));
    let e = t.run(500, &mut |_| {}).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, Error::Input(_)), "{text}");
    assert!(
        text.contains("3 distinct reward vectors") && text.contains("cap of 2"),
        "{text}"
    );
    let sf = capped(n);
    let t = trained(&env, &specs, &sf, &loop_cfg(1, &sf, 1.0), 2_000);
    assert_eq!(t.learner().sf().alphabet().len(), n);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// GPI's value of every action at every met observation is the best of the policies' own
    /// values `ψ_k(s, a)·w` for any fingerprint `w` (of the whole alphabet, a prefix, or longer):
    /// never below any of them, and equal to the largest (both to within 1e-5 of `max(1, |v|)`,
    /// the rounding of `f32` sums in another order).
    #[test]
    fn gpi_values_are_the_best_policys_values(
        w in prop::collection::vec(-2.0f32..2.0, 1..40),
    ) {
        let m = learned_model();
        let (n_a, n_k) = (m.n_actions(), m.n_policies());
        let mut out = vec![0.0; n_a];
        let mut scratch = Vec::new();
        for row in 0..m.n_observations() {
            m.gpi_q(Some(row), &w, &mut out, &mut scratch);
            for (a, &g) in out.iter().enumerate() {
                let g = f64::from(g);
                let own: Vec<f64> = (0..n_k).map(|k| dot(m, row, a, k, &w)).collect();
                let best = own.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let tol = 1e-5 * best.abs().max(1.0);
                for (k, &v) in own.iter().enumerate() {
                    prop_assert!(g >= v - tol, "row {}, action {}: GPI {} < policy {}'s {}", row, a, g, k, v);
                }
                prop_assert!((g - best).abs() <= tol, "row {}, action {}: GPI {} vs best {}", row, a, g, best);
            }
        }
    }

    /// Specs the rewriter calls equivalent have equal fingerprints in the agent's model (bit for
    /// bit), equal to the exact fingerprint of `morl_env` on the same alphabet (the 12×12 world
    /// with three objectives), and a policy's weights are its spec's fingerprint.
    #[test]
    fn equivalent_specs_have_equal_agent_fingerprints(seed in any::<u64>()) {
        let env = NavEnv::new(GridMap::builtin(12).unwrap(), 3, ObsKind::OneHot).unwrap();
        let alphabet = RewardAlphabet::of_model(&env, 1_000).unwrap();
        let specs = spec_lang::generate_unique(&GeneratorConfig::new(3), 4, seed);
        let mut m = SfModel::new(3, 4, env.obs_dim(), &specs, 1_000).unwrap();
        for v in alphabet.vectors() {
            m.symbol(v).unwrap();
        }
        for (i, spec) in specs.iter().enumerate() {
            let want = m.fingerprint(&CompiledSpec::new(spec));
            prop_assert_eq!(m.policy_weights(i), &want[..]);
            let exact = fingerprint(&CompiledSpec::new(spec), &alphabet);
            let widened: Vec<f64> = want.iter().map(|&x| f64::from(x)).collect();
            prop_assert_eq!(&widened, &exact, "{}", spec);
            let variants = spec_lang::equivalent_variants(spec, 6, seed ^ i as u64);
            prop_assert!(!variants.is_empty(), "{}", spec);
            for text in variants {
                let v = CompiledSpec::new(&spec_lang::parse(&text).unwrap());
                prop_assert_eq!(m.fingerprint(&v), want.clone(), "{} vs {}", spec, text);
            }
        }
    }
}
