//! Environment steps per second (single and vectorised) and oracle solves per second, 12×12;
//! the generic tabular oracle beside the nav oracle on 12×12 (3 objectives) and 20×20 (6).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use morl_env::{GridMap, NavEnv, ObsKind, Oracle, TabularOracle, VecNavEnv};
use spec_lang::{CompiledSpec, Spec};

const STEPS: usize = 10_000;

fn env12() -> NavEnv {
    NavEnv::new(GridMap::builtin(12).unwrap(), 3, ObsKind::OneHot).unwrap()
}

fn bench_env(c: &mut Criterion) {
    let mut g = c.benchmark_group("env_12x12");
    g.throughput(Throughput::Elements(STEPS as u64));

    let mut env = env12();
    env.reset(Some(1));
    g.bench_function("single_step_into", |b| {
        let mut reward = [0.0f32; 3];
        b.iter(|| {
            for t in 0..STEPS {
                let (_, _, truncated) = env.step_into(t & 3, &mut reward);
                if truncated {
                    env.reset(None);
                }
            }
            black_box(reward)
        })
    });

    let mut env = env12();
    env.reset(Some(1));
    g.bench_function("single_step_alloc", |b| {
        b.iter(|| {
            for t in 0..STEPS {
                let s = env.step(t & 3);
                if s.truncated {
                    env.reset(None);
                }
                black_box(&s);
            }
        })
    });

    let n = 64;
    let mut venv = VecNavEnv::new(&env12(), n, 1);
    venv.reset_all();
    let actions: Vec<usize> = (0..n).map(|i| i % 4).collect();
    g.bench_function("vec64_step_all", |b| {
        b.iter(|| {
            for _ in 0..STEPS / n {
                let s = venv.step_all(&actions);
                black_box(s.rewards);
            }
        })
    });
    g.finish();

    let env = env12();
    let oracle = Oracle::new(&env);
    let spec = Spec::And(Box::new(Spec::Ge(1, 0.8)), Box::new(Spec::Le(3, 0.6)));
    let r = oracle.spec_rewards(&spec);
    let policy = oracle.optimum(&r).policy;
    let mut g = c.benchmark_group("oracle_12x12");
    g.throughput(Throughput::Elements(1));
    g.bench_function("optimum", |b| b.iter(|| black_box(oracle.optimum(&r))));
    g.bench_function("random", |b| b.iter(|| black_box(oracle.random(&r))));
    g.bench_function("evaluate", |b| {
        b.iter(|| black_box(oracle.evaluate(&r, &policy)))
    });
    g.bench_function("spec_rewards", |b| {
        b.iter(|| black_box(oracle.spec_rewards(&spec)))
    });
    g.bench_function("q_discounted_0.99", |b| {
        b.iter(|| black_box(oracle.q_discounted(&r, 0.99)))
    });
    g.finish();
}

fn bench_tabular(c: &mut Criterion) {
    let spec = Spec::And(Box::new(Spec::Ge(1, 0.8)), Box::new(Spec::Le(3, 0.6)));
    let compiled = CompiledSpec::new(&spec);
    for (size, k) in [(12, 3), (20, 6)] {
        let env = NavEnv::new(GridMap::builtin(size).unwrap(), k, ObsKind::OneHot).unwrap();
        let mut g = c.benchmark_group(format!("tabular_{size}x{size}_{k}obj"));
        g.throughput(Throughput::Elements(1));
        g.bench_function("new", |b| {
            b.iter(|| black_box(TabularOracle::new(black_box(&env)).unwrap()))
        });
        let tab = TabularOracle::new(&env).unwrap();
        g.bench_function("optimum", |b| b.iter(|| black_box(tab.optimum(&compiled))));
        g.bench_function("random", |b| b.iter(|| black_box(tab.random(&compiled))));
        let nav = Oracle::new(&env);
        let r = nav.spec_rewards(&spec);
        let table = nav.optimum(&r).policy;
        let mut query = |pairs: &[(usize, usize)]| pairs.iter().map(|&(_, s)| table[s]).collect();
        g.bench_function("reach", |b| {
            b.iter(|| black_box(tab.reach(1, &mut query).unwrap()))
        });
        let policy = tab.reach(1, &mut query).unwrap().pop().unwrap();
        g.bench_function("evaluate", |b| {
            b.iter(|| black_box(tab.evaluate(&compiled, &policy)))
        });
        g.bench_function("nav_oracle_optimum", |b| {
            b.iter(|| black_box(nav.optimum(&nav.spec_rewards(&spec))))
        });
        g.finish();
    }
}

criterion_group!(benches, bench_env, bench_tabular);
criterion_main!(benches);
