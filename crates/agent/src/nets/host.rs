//! The host maths the networks and the optimiser share: parameter values and gradients as host
//! vectors, where the host passes read them from, seeded initialisation, and the matrix product.

use std::collections::HashMap;
use std::sync::Arc;

use burn::module::{Param, ParamId};
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// A seeded parameter initialiser (uniform `±bound`), shared by the agent's modules.
pub(crate) struct ParamInit {
    rng: ChaCha8Rng,
}

impl ParamInit {
    /// A stream fixed by `seed`.
    pub(crate) fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// A stream from a fresh random seed (for the configs' plain `init`).
    pub(crate) fn random() -> Self {
        Self::new(rand::random::<u64>())
    }

    /// `n` values uniform in `[-bound, bound)`.
    pub(crate) fn uniform_vec(&mut self, n: usize, bound: f32) -> Vec<f32> {
        (0..n)
            .map(|_| {
                if bound > 0.0 {
                    self.rng.random_range(-bound..bound)
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// A parameter of the given shape, uniform in `±bound`.
    pub(crate) fn uniform<const D: usize>(
        &mut self,
        shape: [usize; D],
        bound: f32,
        device: &Device,
    ) -> Param<Tensor<D>> {
        let n = shape.iter().product();
        let values = self.uniform_vec(n, bound);
        Param::from_tensor(Tensor::from_data(TensorData::new(values, shape), device))
    }

    /// A PyTorch-style linear layer `[d_in → d_out]` (weight `[d_in, d_out]`).
    pub(crate) fn linear(
        &mut self,
        d_in: usize,
        d_out: usize,
        bias: bool,
        fan_in: usize,
        device: &Device,
    ) -> Linear {
        let bound = 1.0 / (fan_in.max(1) as f32).sqrt();
        let weight = self.uniform([d_in, d_out], bound, device);
        let bias = bias.then(|| self.uniform([d_out], bound, device));
        Linear { weight, bias }
    }
}

/// Host copy of a float tensor (row-major).
pub fn to_host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data_as::<f32>()
        .try_into_vec::<f32>()
        .unwrap_or_default()
}

/// A parameter's values on the host (row-major), shared between the optimiser, which wrote them,
/// and the host passes that read them (see [`HostValues`]).
pub(crate) type HostParam = Arc<Vec<f32>>;

/// Parameter gradients on the host, by parameter (row-major, the parameter's shape).
pub type HostGrads = HashMap<ParamId, Vec<f32>>;

/// Where the host passes read a parameter's values: from the learner's optimiser, which keeps
/// the values its last step wrote (`HostAdam`), or else from the backend (`into_data`, three
/// copies on Flex). Only the online model's parameters may be read from the optimiser: the
/// target is a copy with the same parameter ids and other values.
#[derive(Clone, Copy, Default)]
pub struct HostValues<'a> {
    values: Option<&'a HashMap<ParamId, HostParam>>,
}

impl<'a> HostValues<'a> {
    /// Every value read from the backend.
    pub fn backend() -> Self {
        Self::default()
    }

    /// The values in `values` (an optimiser's, see `HostAdam::host_values`), the others from
    /// the backend.
    pub fn of(values: &'a HashMap<ParamId, HostParam>) -> Self {
        Self {
            values: Some(values),
        }
    }

    /// The values of `p` (row-major), shared with the optimiser where it holds them.
    pub(crate) fn read<const D: usize>(&self, p: &Param<Tensor<D>>) -> HostParam {
        match self.values.and_then(|v| v.get(&p.id)) {
            Some(v) => Arc::clone(v),
            None => Arc::new(to_host(p.val().inner())),
        }
    }
}

/// Greedy actions from Q-values `[…, A]` flattened to rows of `A` (the first largest of each).
pub(crate) fn greedy_rows<const D: usize>(q: Tensor<D>) -> Vec<usize> {
    let a = q.dims()[D - 1];
    argmax_rows(&to_host(q), a)
}

/// Index of the largest value of each row of a row-major `[rows × cols]` host buffer.
pub fn argmax_rows(values: &[f32], cols: usize) -> Vec<usize> {
    if cols == 0 {
        return Vec::new();
    }
    values
        .chunks(cols)
        .map(|row| {
            let mut best = 0;
            for (i, v) in row.iter().enumerate() {
                if *v > row[best] {
                    best = i;
                }
            }
            best
        })
        .collect()
}

/// The `[rows, cols]` operand `op(x)` of [`gemm`]: `x` row-major, or with `t` the row-major
/// `[cols, rows]` matrix whose transpose it is.
fn operand(x: &[f32], t: bool, rows: usize, cols: usize) -> MatRef<'_, f32> {
    if t {
        MatRef::from_row_major_slice(&x[..cols * rows], cols, rows)
            .transpose()
            .as_dyn_stride()
    } else {
        MatRef::from_row_major_slice(&x[..rows * cols], rows, cols).as_dyn_stride()
    }
}

/// The most terms of a sum that one matrix-product call adds in one run (see [`gemm`]).
const K_BLOCK: usize = 512;

/// The run length [`gemm`] splits `k` into for a `[m, k] · [k, n]` product: `gemm-common` (0.19)
/// adds each entry's terms in order, one fused multiply-add each, in runs of `kc` terms whose sums
/// are then added in order. For most shapes it sizes `kc` from the CPU's L1 cache and its
/// kernel's tile (at least 512: 512 with the AVX2 kernels on a 32 KiB, 8-way L1d, 1024 on a
/// 48 KiB, 12-way one), then evens the runs out (`⌈k / ⌈k / kc⌉⌉` terms each). Those products are
/// split here the way a 512-term `kc` splits them, one call per run, each short enough to be one
/// run on every machine. Small products (both sides at most 64, at most 256 entries, or a single
/// row or column) are left to it whole, as before: it sums those with fixed runs (512 terms when
/// both sides are at most 64) or by other kernels, not by the cache sizes.
fn k_run(m: usize, k: usize, n: usize) -> usize {
    let fixed = (m <= 64 && n <= 64) || m * n <= 256 || m.min(n) <= 1;
    if k <= K_BLOCK || fixed {
        k
    } else {
        k.div_ceil(k.div_ceil(K_BLOCK))
    }
}

/// `c = op(a)·op(b)` (with `add`: `c += op(a)·op(b)`) on row-major host buffers, by faer's
/// sequential kernel. `[m, k, n]`: `op(a)` is `[m, k]` (with `ta`, `a` holds its transpose
/// `[k, m]`), `op(b)` is `[k, n]` (with `tb`, `b` holds `[n, k]`), `c` is `[m, n]`. Long sums are
/// split so that their rounding does not depend on the CPU's caches (see [`k_run`]).
pub(crate) fn gemm(
    c: &mut [f32],
    a: &[f32],
    ta: bool,
    b: &[f32],
    tb: bool,
    [m, k, n]: [usize; 3],
    add: bool,
) {
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !add {
            c[..m * n].fill(0.0);
        }
        return;
    }
    let lhs = operand(a, ta, m, k);
    let rhs = operand(b, tb, k, n);
    let run = k_run(m, k, n);
    for start in (0..k).step_by(run) {
        let len = run.min(k - start);
        let (lhs, rhs) = (lhs.subcols(start, len), rhs.subrows(start, len));
        let dst = MatMut::from_row_major_slice_mut(&mut c[..m * n], m, n);
        let accum = if add || start > 0 {
            Accum::Add
        } else {
            Accum::Replace
        };
        if m < n {
            // The kernels tile the destination's rows by 16: with few rows (the recurrence's
            // k ≤ batch sequences) most of each tile is wasted, so compute `cᵀ = op(b)ᵀ·op(a)ᵀ`,
            // whose rows are the long side (the same sums, transposed views only).
            matmul(
                dst.transpose_mut(),
                accum,
                rhs.transpose(),
                lhs.transpose(),
                1.0f32,
                Par::Seq,
            );
        } else {
            matmul(dst, accum, lhs, rhs, 1.0f32, Par::Seq);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `op(a)·op(b)` summed by hand: each entry's terms in runs of `run`, each run's terms added
    /// in order by fused multiply-adds from zero, the runs' sums added in order.
    fn by_runs(a: &[f32], b: &[f32], [m, k, n]: [usize; 3], run: usize) -> Vec<f32> {
        let mut c = vec![0.0f32; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut total = 0.0f32;
                for start in (0..k).step_by(run) {
                    let mut acc = 0.0f32;
                    for p in start..(start + run).min(k) {
                        acc = a[i * k + p].mul_add(b[p * n + j], acc);
                    }
                    total = if start == 0 { acc } else { total + acc };
                }
                c[i * n + j] = total;
            }
        }
        c
    }

    /// The products have the bits [`by_runs`] gives with runs evened out to at most 512 terms,
    /// whatever the CPU's caches (with `kc` sized by the machine, the long sums would not on a CPU
    /// whose `kc` is not 512), also transposed and accumulated; small products, which
    /// `gemm-common` sums in fixed runs of 512 on every machine, keep those.
    #[test]
    fn products_are_the_fixed_runs_sums_on_every_machine() {
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for [m, k, n] in [
            [128, 64, 128],
            [20, 512, 128],
            [128, 513, 24],
            [128, 1000, 128],
            [128, 1344, 128],
            [40, 2100, 130],
            [1344, 128, 128],
        ] {
            let a: Vec<f32> = (0..m * k)
                .map(|i| ((i * 7919 % 1000) as f32 - 500.0) * 1e-3)
                .collect();
            let b: Vec<f32> = (0..k * n)
                .map(|i| ((i * 104_729 % 997) as f32 - 498.0) * 1e-3)
                .collect();
            let want = by_runs(&a, &b, [m, k, n], k.div_ceil(k.div_ceil(512)));
            let mut c = vec![f32::NAN; m * n];
            gemm(&mut c, &a, false, &b, false, [m, k, n], false);
            assert_eq!(bits(&c), bits(&want), "[{m}, {k}, {n}]");
            // Transposed operands: the same sums.
            let at: Vec<f32> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect();
            let bt: Vec<f32> = (0..n * k).map(|i| b[(i % k) * n + i / k]).collect();
            let mut ct = vec![0.0f32; m * n];
            gemm(&mut ct, &at, true, &bt, true, [m, k, n], false);
            assert_eq!(bits(&ct), bits(&want), "transposed [{m}, {k}, {n}]");
            // Accumulating adds the product to what `c` holds.
            let mut acc = vec![1.0f32; m * n];
            gemm(&mut acc, &a, false, &b, false, [m, k, n], true);
            let mut run_sums = want.clone();
            for x in &mut run_sums {
                *x += 1.0;
            }
            assert_eq!(acc.len(), run_sums.len());
            let close = acc
                .iter()
                .zip(&run_sums)
                .all(|(x, y)| (x - y).abs() <= 1e-4 * y.abs().max(1.0));
            assert!(close, "accumulated [{m}, {k}, {n}]");
        }
        // Both sides at most 64: runs of 512, the last shorter (1344 = 512 + 512 + 320).
        let [m, k, n] = [64, 1344, 48];
        let a: Vec<f32> = (0..m * k)
            .map(|i| ((i * 31 % 101) as f32 - 50.0) * 1e-2)
            .collect();
        let b: Vec<f32> = (0..k * n)
            .map(|i| ((i * 17 % 89) as f32 - 44.0) * 1e-2)
            .collect();
        let mut c = vec![0.0f32; m * n];
        gemm(&mut c, &a, false, &b, false, [m, k, n], false);
        assert_eq!(bits(&c), bits(&by_runs(&a, &b, [m, k, n], 512)));
        assert_eq!(k_run(m, k, n), k);
        // No terms: zeros, or `c` as it was.
        let mut c = vec![3.0f32; 4];
        gemm(&mut c, &[], false, &[], false, [2, 0, 2], true);
        assert_eq!(c, [3.0; 4]);
        gemm(&mut c, &[], false, &[], false, [2, 0, 2], false);
        assert_eq!(c, [0.0; 4]);
    }
}
