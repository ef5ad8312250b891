//! Batched evaluation: 10,000 generated specs × 1,000 random reward vectors over 3 objectives.
//!
//! Run: `cargo bench -p spec-lang --bench eval -- --warm-up-time 1 --measurement-time 3`.
//! Throughput is reported in elements = specs·vectors per second.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spec_lang::{CompiledSpec, GeneratorConfig, eval, eval_many, generate_unique};
use std::hint::black_box;

const N_SPECS: usize = 10_000;
const N_VECTORS: usize = 1_000;
const N_OBJ: usize = 3;

fn bench(c: &mut Criterion) {
    let specs = generate_unique(&GeneratorConfig::new(N_OBJ), N_SPECS, 0);
    let compiled: Vec<CompiledSpec> = specs.iter().map(CompiledSpec::new).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let rewards: Vec<f32> = (0..N_VECTORS * N_OBJ)
        .map(|_| rng.random_range(0.0..=1.0))
        .collect();

    let mut g = c.benchmark_group("eval");
    g.throughput(Throughput::Elements((N_SPECS * N_VECTORS) as u64));
    g.sample_size(10);
    g.bench_function("eval_many_10k_specs_x_1k_vectors", |b| {
        b.iter(|| eval_many(black_box(&compiled), black_box(&rewards), N_OBJ))
    });
    let mut out = vec![0.0f32; N_VECTORS];
    g.bench_function("eval_batch_10k_specs_x_1k_vectors", |b| {
        b.iter(|| {
            for c in &compiled {
                c.eval_batch(black_box(&rewards), N_OBJ, &mut out);
                black_box(&out);
            }
        })
    });
    g.bench_function("tree_eval_10k_specs_x_1k_vectors", |b| {
        b.iter(|| {
            let mut acc = 0.0f32;
            for s in &specs {
                for r in rewards.chunks_exact(N_OBJ) {
                    acc += eval(s, r);
                }
            }
            black_box(acc)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
