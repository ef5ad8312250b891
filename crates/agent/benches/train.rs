//! Throughput of the logic agent's and the single-spec baselines' learning steps at the paper's
//! sizes, on Flex (CPU).
//!
//! `cargo bench -p agent --bench train -- --warm-up-time 1 --measurement-time 3`
//!
//! Sizes: batch 32 tuples × 8 specs (256 rows), spec length 24 tokens (vocabulary of the
//! 3-objective language, 21 tokens), state = one-hot of the 12×12 grid (144), 4 actions,
//! Double DQN; with one thread and with two (the encoder's directions side by side). The
//! yardstick: `shared/bench/torch_ref.py` (the same update in PyTorch), run in the same minute.
//!
//! Baselines: 25 single-spec networks in one batched network (one `zero-shot` baseline chunk),
//! each on its own 32 one-hot states of the 12×12 grid, Double DQN, gradient clipping 10.
//!
//! Besides criterion's figures, the bench prints updates/s and the time of one update broken
//! down into its phases (from [`Learner::update_timed`]), and the acting cost.

use std::hint::black_box;
use std::time::{Duration, Instant};

use agent::learn::update::{Learner, PairBatch, UpdateConfig, UpdateTimings};
use agent::nets::encoder::SpecEncoderConfig;
use agent::nets::model::{BatchedQ, BatchedQConfig, LogicQ, LogicQConfig};
use burn::tensor::{Device, Tensor, TensorData};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

const VOCAB: usize = 21;
const STATE: usize = 144;
const B: usize = 32;
const M: usize = 8;
const T: usize = 24;
/// Baselines per chunk (`zero-shot`'s `baseline_chunk`).
const NETS: usize = 25;

fn batch(rng: &mut ChaCha8Rng) -> PairBatch {
    let one_hot = |rng: &mut ChaCha8Rng| {
        let mut v = vec![0.0f32; STATE];
        v[rng.random_range(0..STATE)] = 1.0;
        v
    };
    PairBatch {
        states: (0..B).flat_map(|_| one_hot(rng)).collect(),
        next_states: (0..B).flat_map(|_| one_hot(rng)).collect(),
        actions: (0..B).map(|_| rng.random_range(0..4)).collect(),
        rewards: (0..M * B).map(|_| rng.random_range(0.0..1.0)).collect(),
        bootstrap: (0..B).map(|_| 0.95).collect(),
    }
}

/// `NETS` networks' batches of `B` one-hot states each, network-major (rewards and bootstraps
/// per row).
fn batched_batch(rng: &mut ChaCha8Rng) -> PairBatch {
    let mut states = Vec::with_capacity(NETS * B * STATE);
    let mut next_states = Vec::with_capacity(NETS * B * STATE);
    for _ in 0..NETS * B {
        for v in [&mut states, &mut next_states] {
            let at = v.len() + rng.random_range(0..STATE);
            v.resize(v.len() + STATE, 0.0);
            v[at] = 1.0;
        }
    }
    PairBatch {
        states,
        next_states,
        actions: (0..NETS * B).map(|_| rng.random_range(0..4)).collect(),
        rewards: (0..NETS * B).map(|_| rng.random_range(0.0..1.0)).collect(),
        bootstrap: (0..NETS * B).map(|_| 0.8).collect(),
    }
}

fn batched_learner(device: &Device) -> Learner<BatchedQ> {
    let cfg = UpdateConfig::new().with_lr(2e-3);
    Learner::new(&cfg, device, |ad| {
        BatchedQConfig::new(NETS, STATE, 4).init_seeded(ad, 0)
    })
}

/// `n` updates by `update(i)`: their wall time, CPU time and summed phases.
fn timed_updates(
    n: u32,
    mut update: impl FnMut(usize) -> UpdateTimings,
) -> (Duration, Duration, UpdateTimings) {
    let mut tm = UpdateTimings::default();
    let cpu0 = cpu_time();
    let start = Instant::now();
    for i in 0..n as usize {
        tm += update(i);
    }
    let wall = start.elapsed();
    let cpu = cpu0.zip(cpu_time()).map(|(a, b)| b - a).unwrap_or_default();
    (wall, cpu, tm)
}

/// Updates/s of the batched baselines and the time of one update by phase (target synced every
/// 100 updates, as the loop does).
fn batched_report(device: &Device, n: u32) {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut l = batched_learner(device);
    let batches: Vec<PairBatch> = (0..16).map(|_| batched_batch(&mut rng)).collect();
    for b in batches.iter().take(5) {
        l.update(b, &());
    }
    l.sync_target();
    let (wall, cpu, tm) = timed_updates(n, |i| {
        if i > 0 && i % 100 == 0 {
            l.sync_target();
        }
        l.update_timed(&batches[i % batches.len()], &()).1
    });
    println!(
        "baselines update, {NETS} networks × B={B}, Double DQN, Flex: {:.1} updates/s ({:.2} ms \
         wall, {:.2} ms CPU per update)",
        f64::from(n) / wall.as_secs_f64(),
        ms(wall, n),
        ms(cpu, n),
    );
    println!(
        "    Q fwd {:.2} | target Q + online Q(s') {:.2} | backward {:.2} | optimiser {:.2} ms",
        ms(tm.q_forward, n),
        ms(tm.target_q, n),
        ms(tm.backward, n),
        ms(tm.optimizer, n)
    );
}

fn specs(rng: &mut ChaCha8Rng) -> Vec<Vec<u32>> {
    (0..M)
        .map(|_| (0..T).map(|_| rng.random_range(0..VOCAB as u32)).collect())
        .collect()
}

fn learner(device: &Device, parallel: bool) -> Learner<LogicQ> {
    let cfg = LogicQConfig::new(SpecEncoderConfig::new(VOCAB), STATE, 4);
    let mut l = Learner::new(&UpdateConfig::new(), device, |ad| cfg.init_seeded(ad, 0));
    l.set_parallel(parallel);
    l
}

fn ms(d: Duration, n: u32) -> f64 {
    d.as_secs_f64() * 1e3 / f64::from(n)
}

/// CPU time of this process so far (all threads, user + system), from `/proc/self/stat`.
fn cpu_time() -> Option<Duration> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: u64 = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    Some(Duration::from_millis(ticks * 10)) // USER_HZ = 100
}

/// One timed run of `n` updates. `pool`: specs are drawn from this many (0: fresh random specs
/// every update, so the target-encoding cache never hits); `sync`: target period.
fn run(device: &Device, pool: usize, sync: usize, n: u32, parallel: bool) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut l = learner(device, parallel);
    let pool_specs: Vec<Vec<u32>> = (0..pool)
        .map(|_| (0..T).map(|_| rng.random_range(0..VOCAB as u32)).collect())
        .collect();
    let batches: Vec<PairBatch> = (0..16).map(|_| batch(&mut rng)).collect();
    let draw = |rng: &mut ChaCha8Rng| -> Vec<Vec<u32>> {
        if pool == 0 {
            specs(rng)
        } else {
            let mut out: Vec<Vec<u32>> = Vec::with_capacity(M);
            while out.len() < M {
                let s = &pool_specs[rng.random_range(0..pool)];
                if !out.contains(s) {
                    out.push(s.clone());
                }
            }
            out
        }
    };
    for b in batches.iter().take(5) {
        let s = draw(&mut rng);
        l.update(b, &s);
    }
    l.sync_target();
    let (wall, cpu, tm) = timed_updates(n, |i| {
        if i > 0 && i % sync == 0 {
            l.sync_target();
        }
        let s = draw(&mut rng);
        l.update_timed(&batches[i % batches.len()], &s).1
    });
    let rate = f64::from(n) / wall.as_secs_f64();
    println!(
        "{} thread{}, specs {}, target sync {}: {rate:.1} updates/s ({:.2} ms wall, {:.2} ms CPU \
         per update)",
        if parallel { 2 } else { 1 },
        if parallel { "s" } else { "" },
        if pool == 0 {
            "fresh each update".to_string()
        } else {
            format!("from a pool of {pool}")
        },
        if sync == usize::MAX {
            "never (no cache hits)".to_string()
        } else {
            format!("every {sync}")
        },
        ms(wall, n),
        ms(cpu, n),
    );
    println!(
        "    encoder fwd {:.2} | Q fwd {:.2} | Q backward {:.2} | encoder backward {:.2} | optimiser {:.2} ms",
        ms(tm.encoder, n),
        ms(tm.q_forward, n),
        ms(tm.backward, n),
        ms(tm.encoder_backward, n),
        ms(tm.optimizer, n)
    );
    println!(
        "    target side: target encoder {:.2} | target Q + online Q(s') {:.2} ms",
        ms(tm.target_encoder, n),
        ms(tm.target_q, n),
    );
}

/// Prints updates/s and the per-phase breakdown, and the acting cost.
fn report(device: &Device) {
    batched_report(device, 300);
    println!("logic update, B={B} tuples × M={M} specs, T={T} tokens, Double DQN, Flex:");
    for parallel in [false, true] {
        run(device, 0, usize::MAX, 200, parallel);
        run(device, 400, 250, 500, parallel);
    }

    // Acting: greedy action for one state under a precomputed encoding, and one encoding.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let model = learner(device, false).model();
    let spec = specs(&mut rng);
    let enc = model.encode_specs(&spec[..1], device);
    let b = batch(&mut rng);
    let state: Tensor<2> = Tensor::from_data(
        TensorData::new(b.states[..STATE].to_vec(), [1, STATE]),
        device,
    );
    let reps = 200u32;
    let t0 = Instant::now();
    for _ in 0..reps {
        black_box(model.greedy(state.clone(), enc.clone()));
    }
    let act = t0.elapsed();
    let t0 = Instant::now();
    for _ in 0..reps / 10 {
        black_box(model.encode_specs(&spec[..1], device));
    }
    let encode_one = t0.elapsed();
    println!(
        "acting: greedy action for 1 state {:.1} µs | encoding 1 spec {:.2} ms",
        act.as_secs_f64() * 1e6 / f64::from(reps),
        ms(encode_one, reps / 10)
    );
}

fn bench(c: &mut Criterion) {
    let device = Device::flex();
    report(&device);

    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let data: Vec<_> = (0..8).map(|_| (batch(&mut rng), specs(&mut rng))).collect();
    for (name, parallel) in [
        ("logic_update_32x8", false),
        ("logic_update_32x8_2_threads", true),
    ] {
        let mut l = learner(&device, parallel);
        let mut i = 0;
        c.bench_function(name, |bch| {
            bch.iter(|| {
                let (b, s) = &data[i % data.len()];
                i += 1;
                black_box(l.update(b, s))
            })
        });
    }

    let mut bl = batched_learner(&device);
    let bdata: Vec<PairBatch> = (0..8).map(|_| batched_batch(&mut rng)).collect();
    let mut i = 0;
    c.bench_function("baselines_update_25x32", |bch| {
        bch.iter(|| {
            i += 1;
            if i % 100 == 0 {
                bl.sync_target();
            }
            black_box(bl.update(&bdata[i % bdata.len()], &()))
        })
    });

    let model = learner(&device, false).model();
    let enc = model.encode_specs(&data[0].1[..1], &device);
    let state: Tensor<2> = Tensor::from_data(
        TensorData::new(data[0].0.states[..STATE].to_vec(), [1, STATE]),
        &device,
    );
    c.bench_function("greedy_1_state", |bch| {
        bch.iter(|| black_box(model.greedy(state.clone(), enc.clone())))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
