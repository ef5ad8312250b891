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

/// `c = op(a)·op(b)` (with `add`: `c += op(a)·op(b)`) on row-major host buffers, by faer's
/// sequential kernel. `[m, k, n]`: `op(a)` is `[m, k]` (with `ta`, `a` holds its transpose
/// `[k, m]`), `op(b)` is `[k, n]` (with `tb`, `b` holds `[n, k]`), `c` is `[m, n]`.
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
    let lhs = operand(a, ta, m, k);
    let rhs = operand(b, tb, k, n);
    let dst = MatMut::from_row_major_slice_mut(&mut c[..m * n], m, n);
    let accum = if add { Accum::Add } else { Accum::Replace };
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
