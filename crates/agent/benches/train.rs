//! Throughput of the logic agent's learning step at the paper's sizes, on Flex (CPU).
//!
//! `cargo bench -p agent --bench train -- --warm-up-time 1 --measurement-time 3`
//!
//! Sizes: batch 32 tuples × 8 specs (256 rows), spec length 24 tokens (vocabulary of the
//! 3-objective language, 21 tokens), state = one-hot of the 12×12 grid (144), 4 actions,
//! Double DQN. The yardstick: the same update in PyTorch on 2 cores, 36 updates/s.
//!
//! Besides criterion's figures, the bench prints updates/s and the time of one update broken
//! down into its phases (from [`LogicLearner::update_timed`]), and the acting cost.

use std::hint::black_box;
use std::time::{Duration, Instant};

use agent::encoder::SpecEncoderConfig;
use agent::model::LogicQConfig;
use agent::update::{LogicLearner, PairBatch, UpdateConfig, UpdateTimings};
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

fn specs(rng: &mut ChaCha8Rng) -> Vec<Vec<u32>> {
    (0..M)
        .map(|_| (0..T).map(|_| rng.random_range(0..VOCAB as u32)).collect())
        .collect()
}

fn learner(device: &Device) -> LogicLearner {
    let cfg = LogicQConfig::new(SpecEncoderConfig::new(VOCAB), STATE, 4);
    LogicLearner::new(&cfg, &UpdateConfig::new(), device, 0)
}

fn ms(d: Duration, n: u32) -> f64 {
    d.as_secs_f64() * 1e3 / f64::from(n)
}

/// Prints updates/s and the per-phase breakdown over `n` updates.
fn report(device: &Device) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut l = learner(device);
    let data: Vec<_> = (0..16).map(|_| (batch(&mut rng), specs(&mut rng))).collect();
    for (b, s) in data.iter().take(5) {
        l.update(b, s);
    }
    let n = 60u32;
    let mut tm = UpdateTimings::default();
    let start = Instant::now();
    for i in 0..n as usize {
        let (b, s) = &data[i % data.len()];
        tm += l.update_timed(b, s).1;
    }
    let wall = start.elapsed();
    println!(
        "logic update (B={B} × M={M}, T={T}): {:.1} updates/s ({:.2} ms; {:.2}× PyTorch's 36/s)",
        f64::from(n) / wall.as_secs_f64(),
        ms(wall, n),
        f64::from(n) / wall.as_secs_f64() / 36.0
    );
    println!(
        "  encoder fwd {:.2} ms | target encoder {:.2} ms | Q fwd {:.2} ms | target Q {:.2} ms | \
         backward {:.2} ms | optimiser {:.2} ms",
        ms(tm.encoder, n),
        ms(tm.target_encoder, n),
        ms(tm.q_forward, n),
        ms(tm.target_q, n),
        ms(tm.backward, n),
        ms(tm.optimizer, n)
    );

    // Acting: greedy action for one state under a precomputed encoding, and one encoding.
    let model = l.model();
    let enc = model.encode_specs(&data[0].1[..1], device);
    let state: Tensor<2> = Tensor::from_data(TensorData::new(data[0].0.states[..STATE].to_vec(), [1, STATE]), device);
    let reps = 200u32;
    let t0 = Instant::now();
    for _ in 0..reps {
        black_box(model.greedy(state.clone(), enc.clone()));
    }
    let act = t0.elapsed();
    let t0 = Instant::now();
    for _ in 0..reps / 10 {
        black_box(model.encode_specs(&data[0].1[..1], device));
    }
    let encode_one = t0.elapsed();
    println!(
        "  acting: greedy action for 1 state {:.1} µs | encoding 1 spec {:.2} ms",
        act.as_secs_f64() * 1e6 / f64::from(reps),
        ms(encode_one, reps / 10)
    );
}

fn bench(c: &mut Criterion) {
    let device = Device::flex();
    report(&device);

    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let data: Vec<_> = (0..8).map(|_| (batch(&mut rng), specs(&mut rng))).collect();
    let mut l = learner(&device);
    let mut i = 0;
    c.bench_function("logic_update_32x8", |bch| {
        bch.iter(|| {
            let (b, s) = &data[i % data.len()];
            i += 1;
            black_box(l.update(b, s))
        })
    });

    let model = l.model();
    let enc = model.encode_specs(&data[0].1[..1], &device);
    let state: Tensor<2> = Tensor::from_data(TensorData::new(data[0].0.states[..STATE].to_vec(), [1, STATE]), &device);
    c.bench_function("greedy_1_state", |bch| {
        bch.iter(|| black_box(model.greedy(state.clone(), enc.clone())))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
