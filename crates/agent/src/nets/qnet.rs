//! The UVFA Q-network: `[state, condition] → 4 linear layers (hidden 128, ReLU) → one Q-value per action`.
//!
//! The first layer is split as `W_s·s + W_c·c + b`, so that [`QNetwork::forward_pairs`] (every
//! condition paired with every state) costs `B + M` rows in the first layer instead of `B·M`.
//! The host passes ([`HostQNet`]) run on the batch's distinct states only ([`DistinctRows`]).
//!
//! Parameters are initialised like PyTorch's `nn.Linear` (uniform in `±1/sqrt(fan_in)`), from a
//! seeded ChaCha8 stream, so that a seed fixes the initial weights on every backend.

use std::collections::HashMap;
use std::collections::hash_map::Entry;
use std::hash::{BuildHasherDefault, Hasher};

use burn::config::Config;
use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

use crate::nets::host::{HostGrads, HostParam, HostValues, ParamInit, gemm, greedy_rows, to_host};
use crate::nets::simd::widened;

/// Configuration of a [`QNetwork`].
#[derive(Config, Debug)]
pub struct QNetworkConfig {
    /// Size of the state input.
    pub state_dim: usize,
    /// Size of the conditioning input (spec encoding or weight vector); 0 for none.
    pub cond_dim: usize,
    /// Number of actions (outputs).
    pub n_actions: usize,
    /// Hidden width.
    #[config(default = 128)]
    pub hidden: usize,
    /// Number of linear layers (at least 1; the last maps to `n_actions`).
    #[config(default = 4)]
    pub layers: usize,
}

impl QNetworkConfig {
    /// A network with random initial weights.
    pub fn init(&self, device: &Device) -> QNetwork {
        self.init_with(&mut ParamInit::random(), device)
    }

    /// A network whose initial weights are fixed by `seed`.
    pub fn init_seeded(&self, device: &Device, seed: u64) -> QNetwork {
        self.init_with(&mut ParamInit::new(seed), device)
    }

    pub(crate) fn init_with(&self, init: &mut ParamInit, device: &Device) -> QNetwork {
        let layers = self.layers.max(1);
        let fan_in = self.state_dim + self.cond_dim;
        let first_out = if layers == 1 {
            self.n_actions
        } else {
            self.hidden
        };
        let first_state = init.linear(self.state_dim, first_out, true, fan_in, device);
        let first_cond = (self.cond_dim > 0)
            .then(|| init.linear(self.cond_dim, first_out, false, fan_in, device));
        let mut rest = Vec::new();
        for l in 1..layers {
            let d_out = if l + 1 == layers {
                self.n_actions
            } else {
                self.hidden
            };
            rest.push(init.linear(self.hidden, d_out, true, self.hidden, device));
        }
        QNetwork {
            first_state,
            first_cond,
            rest,
        }
    }
}

/// The UVFA Q-network (see the module docs). Input `[state, cond]`, output one Q-value per action.
#[derive(Module, Debug)]
pub struct QNetwork {
    /// First layer, state part `W_s` and the bias: `[state_dim → hidden]`.
    pub first_state: Linear,
    /// First layer, condition part `W_c` (no bias): `[cond_dim → hidden]`; `None` when `cond_dim == 0`.
    pub first_cond: Option<Linear>,
    /// The remaining layers (ReLU between them; the last outputs the Q-values).
    pub rest: Vec<Linear>,
}

impl QNetwork {
    /// Size of the state input.
    pub fn state_dim(&self) -> usize {
        self.first_state.weight.shape().dims::<2>()[0]
    }

    /// Size of the condition input (0 for none).
    pub fn cond_dim(&self) -> usize {
        self.first_cond
            .as_ref()
            .map_or(0, |l| l.weight.shape().dims::<2>()[0])
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        match self.rest.last() {
            Some(l) => l.weight.shape().dims::<2>()[1],
            None => self.first_state.weight.shape().dims::<2>()[1],
        }
    }

    fn tail(&self, mut x: Tensor<2>) -> Tensor<2> {
        for layer in &self.rest {
            x = layer.forward(relu(x));
        }
        x
    }

    /// Q-values of states under (row-aligned) conditions.
    ///
    /// # Shapes
    /// `states: [B, S]`, `cond: [B, C]` (or `[1, C]`, broadcast to every state; `None` when
    /// `cond_dim == 0`) → `[B, A]`.
    pub fn forward(&self, states: Tensor<2>, cond: Option<Tensor<2>>) -> Tensor<2> {
        let mut x = self.first_state.forward(states);
        if let (Some(layer), Some(c)) = (&self.first_cond, cond) {
            x = x + c.matmul(layer.weight.val());
        }
        self.tail(x)
    }

    /// Q-values of every `(condition m, state b)` pair.
    ///
    /// # Shapes
    /// `states: [B, S]`, `cond: [M, C]` → `[M, B, A]` (row `m` = condition `m`).
    pub fn forward_pairs(&self, states: Tensor<2>, cond: Tensor<2>) -> Tensor<3> {
        let [b, _] = states.dims();
        let [m, _] = cond.dims();
        let xs = self.first_state.forward(states); // [B, H]
        let h = xs.dims()[1];
        let x = match &self.first_cond {
            Some(layer) => {
                let xc = cond.matmul(layer.weight.val()); // [M, H]
                xs.unsqueeze_dim::<3>(0) + xc.unsqueeze_dim::<3>(1) // [M, B, H]
            }
            None => xs.unsqueeze_dim::<3>(0).repeat_dim(0, m),
        };
        let out = self.tail(x.reshape([m * b, h]));
        let a = out.dims()[1];
        out.reshape([m, b, a])
    }

    /// Q-values of states under conditions: one per state when `cond` has `B` rows (`[B, A]`),
    /// else every pair (`[M·B, A]`; `cond: [1, C]` is one condition for all states).
    fn forward_cond(&self, states: Tensor<2>, cond: Tensor<2>) -> Tensor<2> {
        let [b, _] = states.dims();
        let [m, _] = cond.dims();
        if m == b {
            self.forward(states, Some(cond))
        } else {
            let out = self.forward_pairs(states, cond);
            let [m, b, a] = out.dims();
            out.reshape([m * b, a])
        }
    }

    /// Greedy actions (no autodiff needed). `cond: [1, C]` (one condition for all states) or
    /// `[B, C]` (one per state).
    ///
    /// # Shapes
    /// `states: [B, S]` → `B` actions.
    pub fn greedy(&self, states: Tensor<2>, cond: Tensor<2>) -> Vec<usize> {
        greedy_rows(self.forward_cond(states, cond))
    }

    /// Host copy of the Q-values of every (condition, state) pair, row-major `[M, B, A]`.
    pub fn q_values_pairs(&self, states: Tensor<2>, cond: Tensor<2>) -> Vec<f32> {
        to_host(self.forward_pairs(states, cond))
    }

    /// Greedy action of every (condition, state) pair, row-major `[M, B]`.
    pub fn greedy_pairs(&self, states: Tensor<2>, cond: Tensor<2>) -> Vec<usize> {
        greedy_rows(self.forward_pairs(states, cond))
    }
}

// ---------------------------------------------------------------------------------------------
// The host path of training

/// A linear layer's parameters on the host: weight `[in, out]` row-major, bias `[out]` (empty
/// when the layer has none).
pub(crate) struct HostLinear {
    pub(crate) w: HostParam,
    pub(crate) b: HostParam,
    pub(crate) d_in: usize,
    pub(crate) d_out: usize,
}

/// A borrowed linear layer on the host (see [`HostLinear`]).
#[derive(Clone, Copy)]
pub(crate) struct LinRef<'a> {
    pub(crate) w: &'a [f32],
    pub(crate) b: &'a [f32],
    pub(crate) d_in: usize,
    pub(crate) d_out: usize,
}

impl HostLinear {
    fn of(l: &Linear, values: HostValues<'_>) -> Self {
        let [d_in, d_out] = l.weight.shape().dims::<2>();
        Self {
            w: values.read(&l.weight),
            b: l.bias
                .as_ref()
                .map_or_else(Default::default, |b| values.read(b)),
            d_in,
            d_out,
        }
    }

    pub(crate) fn as_ref(&self) -> LinRef<'_> {
        LinRef {
            w: &self.w,
            b: &self.b,
            d_in: self.d_in,
            d_out: self.d_out,
        }
    }
}

impl LinRef<'_> {
    /// `x·W + b` of `rows` rows.
    pub(crate) fn forward(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let mut y = vec![0.0f32; rows * self.d_out];
        if rows == 1 {
            // One row (acting): `W` read once, where a matrix product would first pack it.
            row_times(&mut y, &x[..self.d_in], self.w);
            add_bias(&mut y, self.b);
            return y;
        }
        gemm(
            &mut y,
            x,
            false,
            self.w,
            false,
            [rows, self.d_in, self.d_out],
            false,
        );
        add_bias(&mut y, self.b);
        y
    }
}

widened! {
    /// `y += x·W` for one row `x` `[in]` and `W` `[in, out]` (`y` `[out]`): the rows of `W` at
    /// the nonzeros of `x`, scaled and added in order.
    fn row_times<'a>(y: &'a mut [f32], x: &'a [f32], w: &'a [f32]) -> () = row_times_body;
}

/// The body of [`row_times`] (inlined into its SIMD-dispatched copies).
#[inline(always)]
fn row_times_body(y: &mut [f32], x: &[f32], w: &[f32]) {
    let d_out = y.len();
    for (&xi, wr) in x.iter().zip(w.chunks_exact(d_out)) {
        if xi != 0.0 {
            for (o, &wv) in y.iter_mut().zip(wr) {
                *o += xi * wv;
            }
        }
    }
}

/// The distinct rows of an input `[rows, cols]`, in order of first appearance, and the distinct
/// row of each input row. A batch's states repeat on small worlds (128 draws from 144 cells give
/// about 84 distinct ones), and a network's output for a repeated row is that of its first
/// appearance, so the passes run on the distinct rows only. Rows are equal when their bits are.
pub(crate) struct DistinctRows {
    /// The distinct rows `[n, cols]`; `None` when every row is distinct (the input as it is).
    rows: Option<Vec<f32>>,
    /// `n`.
    n: usize,
    /// The distinct row of each input row.
    index: Vec<usize>,
}

/// A hasher for keys that are already 64-bit hashes ([`DistinctRows`]' row hashes): one
/// multiply-xorshift, so that every bit of the key reaches the bits a hash table indexes by.
#[derive(Default)]
struct Mix64(u64);

impl Hasher for Mix64 {
    fn finish(&self) -> u64 {
        let x = self.0.wrapping_mul(0x9e37_79b9_7f4a_7c15);
        x ^ (x >> 29)
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 << 8 | u64::from(b)) ^ (self.0 >> 56);
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = x;
    }
}

/// The run of entries the scans for nonzeros test at once (see [`all_zero_bits`]).
const ZERO_RUN: usize = 16;

/// Whether every entry of `x` is `+0.0` (a branch-free test that vectorises, so that the scans
/// of mostly-zero one-hot rows skip their zero runs; entries with other bits, `-0.0` among them,
/// are then looked at one by one).
#[inline]
fn all_zero_bits(x: &[f32]) -> bool {
    x.iter().fold(0u32, |acc, v| acc | v.to_bits()) == 0
}

/// An FNV-1a hash of a row's nonzero entries (column and bits), skipping its runs of `+0.0`.
fn nonzero_hash(row: &[f32]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for (k, chunk) in row.chunks(ZERO_RUN).enumerate() {
        if all_zero_bits(chunk) {
            continue;
        }
        for (i, v) in chunk.iter().enumerate() {
            let (c, bits) = (k * ZERO_RUN + i, v.to_bits());
            if bits != 0 {
                h = (h ^ ((c as u64) << 32 | u64::from(bits))).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

impl DistinctRows {
    pub(crate) fn of(x: &[f32], rows: usize, cols: usize) -> Self {
        Self::of_hashed(x, rows, cols, nonzero_hash)
    }

    /// [`Self::of`] with rows bucketed by `hash` (any function of a row's bits: equal rows must
    /// hash equal; rows that collide are told apart by their bits).
    fn of_hashed(x: &[f32], rows: usize, cols: usize, hash: impl Fn(&[f32]) -> u64) -> Self {
        if rows <= 1 {
            return Self {
                rows: None,
                n: rows,
                index: (0..rows).collect(),
            };
        }
        let row = |r: usize| &x[r * cols..(r + 1) * cols];
        // Rows by a hash of their nonzero entries: the first distinct row of each hash, the
        // others of that hash chained behind it; equal hashes are compared in full.
        let mut heads: HashMap<u64, usize, BuildHasherDefault<Mix64>> =
            HashMap::with_capacity_and_hasher(rows, Default::default());
        let mut chain: Vec<usize> = Vec::with_capacity(rows);
        let mut firsts: Vec<usize> = Vec::with_capacity(rows);
        let mut index = Vec::with_capacity(rows);
        let same_bits = |a: usize, b: usize| {
            row(a)
                .iter()
                .map(|v| v.to_bits())
                .eq(row(b).iter().map(|v| v.to_bits()))
        };
        for r in 0..rows {
            let h = hash(row(r));
            let new = firsts.len();
            let d = match heads.entry(h) {
                Entry::Vacant(e) => {
                    e.insert(new);
                    new
                }
                Entry::Occupied(e) => {
                    let mut d = *e.get();
                    loop {
                        if same_bits(firsts[d], r) {
                            break d;
                        }
                        if chain[d] == usize::MAX {
                            chain[d] = new;
                            break new;
                        }
                        d = chain[d];
                    }
                }
            };
            if d == new {
                firsts.push(r);
                chain.push(usize::MAX);
            }
            index.push(d);
        }
        let n = firsts.len();
        let rows = (n < rows).then(|| {
            let mut out = Vec::with_capacity(n * cols);
            for &r in &firsts {
                out.extend_from_slice(row(r));
            }
            out
        });
        Self { rows, n, index }
    }

    /// The number of distinct rows.
    pub(crate) fn len(&self) -> usize {
        self.n
    }

    fn all_distinct(&self) -> bool {
        self.n == self.index.len()
    }

    /// The distinct rows `[n, cols]` of `x` (the input this was made of).
    pub(crate) fn rows<'a>(&'a self, x: &'a [f32]) -> &'a [f32] {
        self.rows.as_deref().unwrap_or(x)
    }

    /// The distinct rows `[n, cols]` of `x` (the input this was made of) as an owned buffer,
    /// moved out of `self` (which still expands and reduces).
    pub(crate) fn take_rows(&mut self, x: &[f32], cols: usize) -> Vec<f32> {
        self.rows
            .take()
            .unwrap_or_else(|| x[..self.n * cols].to_vec())
    }

    /// Values `[M·n, A]` of the distinct rows (row `m·n + d`) as values `[M·B, A]` of the input's
    /// rows (row `m·B + b`).
    pub(crate) fn expand(&self, v: Vec<f32>, m: usize, a: usize) -> Vec<f32> {
        if self.all_distinct() {
            return v;
        }
        let mut out = Vec::with_capacity(m * self.index.len() * a);
        for block in v.chunks_exact(self.n * a).take(m) {
            for &d in &self.index {
                out.extend_from_slice(&block[d * a..(d + 1) * a]);
            }
        }
        out
    }

    /// The gradient `[M·n, A]` of the distinct rows from that of the input's rows `[M·B, A]` (the
    /// rows of each distinct row added in order): the transpose of [`Self::expand`].
    pub(crate) fn reduce(&self, g: Vec<f32>, m: usize, a: usize) -> Vec<f32> {
        if self.all_distinct() {
            return g;
        }
        let mut out = vec![0.0f32; m * self.n * a];
        for (block, dst) in g
            .chunks_exact(self.index.len() * a)
            .zip(out.chunks_exact_mut(self.n * a))
        {
            for (gr, &d) in block.chunks_exact(a).zip(&self.index) {
                for (o, &x) in dst[d * a..(d + 1) * a].iter_mut().zip(gr) {
                    *o += x;
                }
            }
        }
        out
    }
}

/// A mostly-zero input `[rows, cols]` (one-hot states) by its nonzero entries, row by row.
pub(crate) struct SparseRows {
    /// Row `r`'s entries are `cols[starts[r]..starts[r + 1]]` and the same range of `vals`.
    starts: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f32>,
}

impl SparseRows {
    /// `x`'s nonzero entries when at most an eighth of its values are nonzero, else `None`
    /// (then a dense product is faster).
    pub(crate) fn of(x: &[f32], rows: usize, cols: usize) -> Option<Self> {
        let limit = rows * cols / 8;
        let mut sp = Self {
            starts: Vec::with_capacity(rows + 1),
            cols: Vec::with_capacity(rows),
            vals: Vec::with_capacity(rows),
        };
        sp.starts.push(0);
        for row in x.chunks_exact(cols.max(1)).take(rows) {
            for (k, chunk) in row.chunks(ZERO_RUN).enumerate() {
                if all_zero_bits(chunk) {
                    continue;
                }
                for (i, &v) in chunk.iter().enumerate() {
                    if v != 0.0 {
                        if sp.cols.len() == limit {
                            return None;
                        }
                        sp.cols.push(k * ZERO_RUN + i);
                        sp.vals.push(v);
                    }
                }
            }
            sp.starts.push(sp.cols.len());
        }
        Some(sp)
    }

    fn row(&self, r: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let (a, b) = (self.starts[r], self.starts[r + 1]);
        self.cols[a..b]
            .iter()
            .copied()
            .zip(self.vals[a..b].iter().copied())
    }
}

/// `y = x·W` `[rows, out]` for the layer's input `x` `[rows, in]`: by the rows of `W` at the
/// nonzeros when `x` is mostly zeros (one-hot states; for a one-hot row these are the dense
/// product's bits), else a dense product.
fn input_product(x: &[f32], rows: usize, w: &[f32], d_in: usize, d_out: usize) -> Vec<f32> {
    let mut y = vec![0.0f32; rows * d_out];
    match SparseRows::of(x, rows, d_in) {
        Some(sp) => {
            for (r, out) in y.chunks_exact_mut(d_out).enumerate() {
                for (c, v) in sp.row(r) {
                    let wr = &w[c * d_out..(c + 1) * d_out];
                    if v == 1.0 {
                        for (o, &wv) in out.iter_mut().zip(wr) {
                            *o += wv;
                        }
                    } else {
                        for (o, &wv) in out.iter_mut().zip(wr) {
                            *o += v * wv;
                        }
                    }
                }
            }
        }
        None => gemm(&mut y, x, false, w, false, [rows, d_in, d_out], false),
    }
    y
}

/// The weight gradient `xᵀ·d` `[in, out]` of a layer with input `x` `[rows, in]` and output
/// gradient `d` `[rows, out]`: scattered by the nonzeros of `x` when it is mostly zeros (rows
/// added in order), else a dense product.
pub(crate) fn input_weight_grad(
    x: &[f32],
    rows: usize,
    d: &[f32],
    d_in: usize,
    d_out: usize,
) -> Vec<f32> {
    let mut dw = vec![0.0f32; d_in * d_out];
    input_weight_grad_into(&mut dw, x, rows, d, d_in, d_out);
    dw
}

/// [`input_weight_grad`] written into `dw` `[in, out]`, which must hold zeros.
pub(crate) fn input_weight_grad_into(
    dw: &mut [f32],
    x: &[f32],
    rows: usize,
    d: &[f32],
    d_in: usize,
    d_out: usize,
) {
    match SparseRows::of(x, rows, d_in) {
        Some(sp) => {
            for (r, dr) in d.chunks_exact(d_out).enumerate().take(rows) {
                for (c, v) in sp.row(r) {
                    let out = &mut dw[c * d_out..(c + 1) * d_out];
                    for (o, &g) in out.iter_mut().zip(dr) {
                        *o += v * g;
                    }
                }
            }
        }
        None => gemm(dw, x, true, d, false, [d_in, rows, d_out], false),
    }
}

impl LinRef<'_> {
    /// [`Self::forward`] of the network's input (states), using its sparsity when it is mostly
    /// zeros (see [`input_product`]).
    pub(crate) fn forward_input(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let mut y = input_product(x, rows, self.w, self.d_in, self.d_out);
        add_bias(&mut y, self.b);
        y
    }
}

/// Adds `bias` to every row of `y` (nothing when `bias` is empty).
pub(crate) fn add_bias(y: &mut [f32], bias: &[f32]) {
    if bias.is_empty() {
        return;
    }
    for row in y.chunks_exact_mut(bias.len()) {
        for (o, &b) in row.iter_mut().zip(bias) {
            *o += b;
        }
    }
}

/// Column sums of a row-major `[·, cols]` buffer.
pub(crate) fn col_sums(m: &[f32], cols: usize) -> Vec<f32> {
    let mut acc = vec![0.0f32; cols];
    col_sums_into(&mut acc, m);
    acc
}

/// [`col_sums`] written into `acc` `[cols]`, which must hold zeros.
pub(crate) fn col_sums_into(acc: &mut [f32], m: &[f32]) {
    for row in m.chunks_exact(acc.len()) {
        for (a, &x) in acc.iter_mut().zip(row) {
            *a += x;
        }
    }
}

widened! {
    /// The further layers' forward pass from the first layer's pre-activations `a` (`rows` rows)
    /// through `rest` (ReLU before each), keeping each layer's input (the post-ReLU activations)
    /// when `keep`: the output and the kept activations.
    pub(crate) fn mlp_tail<'a>(rest: &'a [LinRef<'a>], a: Vec<f32>, rows: usize, keep: bool) -> (Vec<f32>, Vec<Vec<f32>>) = mlp_tail_body;
}

/// The body of [`mlp_tail`] (inlined into its SIMD-dispatched copies).
#[inline(always)]
fn mlp_tail_body(
    rest: &[LinRef<'_>],
    mut a: Vec<f32>,
    rows: usize,
    keep: bool,
) -> (Vec<f32>, Vec<Vec<f32>>) {
    let mut acts = Vec::with_capacity(if keep { rest.len() } else { 0 });
    for l in rest {
        for v in a.iter_mut() {
            *v = v.max(0.0);
        }
        let next = l.forward(&a, rows);
        if keep {
            acts.push(std::mem::replace(&mut a, next));
        } else {
            a = next;
        }
    }
    (a, acts)
}

/// The backward pass of [`mlp_tail`]: given `d` (the output's gradient, `rows` rows), the
/// gradients `(W, b)` of each `rest` layer (in order) and the gradient of the first layer's
/// pre-activations.
pub(crate) fn mlp_tail_backward(
    rest: &[LinRef<'_>],
    acts: &[Vec<f32>],
    d: Vec<f32>,
    rows: usize,
) -> (Vec<LinearGrads>, Vec<f32>) {
    let mut grads: Vec<LinearGrads> = rest
        .iter()
        .map(|l| (vec![0.0f32; l.d_in * l.d_out], vec![0.0f32; l.d_out]))
        .collect();
    let mut out: Vec<GradsMut<'_>> = grads
        .iter_mut()
        .map(|(w, b)| (w.as_mut_slice(), b.as_mut_slice()))
        .collect();
    let da = mlp_tail_backward_into(rest, acts, d, rows, &mut out);
    (grads, da)
}

/// One layer's gradients `(W [in·out], b [out])` to be written, zeros on entry.
pub(crate) type GradsMut<'a> = (&'a mut [f32], &'a mut [f32]);

widened! {
    /// [`mlp_tail_backward`] writing each `rest` layer's gradients into `out` (in layer order,
    /// zeros on entry; the batched networks' gradients go straight into their `[N, …]`
    /// buffers): returns the gradient of the first layer's pre-activations.
    pub(crate) fn mlp_tail_backward_into<'a>(rest: &'a [LinRef<'a>], acts: &'a [Vec<f32>], d: Vec<f32>, rows: usize, out: &'a mut [GradsMut<'a>]) -> Vec<f32> = mlp_tail_backward_body;
}

/// The body of [`mlp_tail_backward_into`] (inlined into its SIMD-dispatched copies).
#[inline(always)]
fn mlp_tail_backward_body(
    rest: &[LinRef<'_>],
    acts: &[Vec<f32>],
    mut d: Vec<f32>,
    rows: usize,
    out: &mut [GradsMut<'_>],
) -> Vec<f32> {
    for ((l, x), (dw, db)) in rest.iter().zip(acts).zip(out.iter_mut()).rev() {
        gemm(dw, x, true, &d, false, [l.d_in, rows, l.d_out], false);
        col_sums_into(db, &d);
        let mut dx = vec![0.0f32; rows * l.d_in];
        gemm(
            &mut dx,
            &d,
            false,
            l.w,
            true,
            [rows, l.d_out, l.d_in],
            false,
        );
        // Through the ReLU: x is its output, so x > 0 exactly where its input was.
        for (g, &xv) in dx.iter_mut().zip(x) {
            if xv <= 0.0 {
                *g = 0.0;
            }
        }
        d = dx;
    }
    d
}

/// The gradients `(W, b)` of one linear layer on the host.
pub(crate) type LinearGrads = (Vec<f32>, Vec<f32>);

/// A [`QNetwork`]'s parameters on the host, for the learners' forward and backward passes.
pub struct HostQNet {
    first_state: HostLinear,
    first_cond: Option<HostLinear>,
    rest: Vec<HostLinear>,
}

/// What [`HostQNet::forward_pairs`] keeps for [`HostQNet::backward`].
pub struct QTape {
    /// The distinct states of the pass (see [`DistinctRows`]), which ran on those only.
    distinct: DistinctRows,
    b: usize,
    m: usize,
    /// The distinct states `[b, S]` (`b` is their number).
    states: Vec<f32>,
    cond: Vec<f32>,
    acts: Vec<Vec<f32>>,
}

/// Gradients of a [`QNetwork`]'s parameters (host, the parameters' shapes) and of its condition.
pub(crate) struct QGrads {
    /// `(W, b)` of the first layer's state part.
    pub(crate) first_state: (Vec<f32>, Vec<f32>),
    /// `W` of the first layer's condition part.
    pub(crate) first_cond: Option<Vec<f32>>,
    /// `(W, b)` of each further layer.
    pub(crate) rest: Vec<(Vec<f32>, Vec<f32>)>,
    /// The gradient of the condition rows `[M, C]` (when the network has a condition).
    pub(crate) d_cond: Option<Vec<f32>>,
}

impl HostQNet {
    /// `q`'s parameters, read from `values`.
    pub(crate) fn of(q: &QNetwork, values: HostValues<'_>) -> Self {
        Self {
            first_state: HostLinear::of(&q.first_state, values),
            first_cond: q.first_cond.as_ref().map(|l| HostLinear::of(l, values)),
            rest: q.rest.iter().map(|l| HostLinear::of(l, values)).collect(),
        }
    }

    /// Q-values `[M·B, A]` (row `m·B + b`) of every pair of the `m` condition rows `cond`
    /// (`[M, C]`; ignored, with `m = 1`, when the network has no condition) and the `b` states
    /// `[B, S]`, as [`QNetwork::forward_pairs`]; with `keep`, the tape of the pass.
    pub(crate) fn forward_pairs(
        &self,
        states: &[f32],
        b: usize,
        cond: &[f32],
        m: usize,
        keep: bool,
    ) -> (Vec<f32>, Option<QTape>) {
        // The pass runs on the distinct states (`b` of them from here on) and expands its output.
        let distinct = DistinctRows::of(states, b, self.first_state.d_in);
        let b = distinct.len();
        let xs = self
            .first_state
            .as_ref()
            .forward_input(distinct.rows(states), b); // [B, H]
        let h = self.first_state.d_out;
        let (a, m) = match &self.first_cond {
            Some(fc) => {
                let mut xc = vec![0.0f32; m * h];
                gemm(&mut xc, cond, false, &fc.w, false, [m, fc.d_in, h], false);
                let mut a = vec![0.0f32; m * b * h];
                for (mi, block) in a.chunks_exact_mut(b * h).enumerate() {
                    let c = &xc[mi * h..(mi + 1) * h];
                    for (row, s) in block.chunks_exact_mut(h).zip(xs.chunks_exact(h)) {
                        for ((o, &sv), &cv) in row.iter_mut().zip(s).zip(c) {
                            *o = sv + cv;
                        }
                    }
                }
                (a, m)
            }
            None => (xs, 1),
        };
        let rest: Vec<LinRef<'_>> = self.rest.iter().map(HostLinear::as_ref).collect();
        let (q, acts) = mlp_tail(&rest, a, m * b, keep);
        let q = distinct.expand(q, m, self.n_actions());
        let tape = keep.then(|| {
            let mut distinct = distinct;
            QTape {
                states: distinct.take_rows(states, self.first_state.d_in),
                distinct,
                b,
                m,
                cond: if self.first_cond.is_some() {
                    cond[..m * self.cond_dim()].to_vec()
                } else {
                    Vec::new()
                },
                acts,
            }
        });
        (q, tape)
    }

    fn cond_dim(&self) -> usize {
        self.first_cond.as_ref().map_or(0, |l| l.d_in)
    }

    fn n_actions(&self) -> usize {
        self.rest.last().map_or(self.first_state.d_out, |l| l.d_out)
    }

    /// The backward pass of [`Self::forward_pairs`] from `dq` `[M·B, A]`.
    pub(crate) fn backward(&self, tape: QTape, dq: Vec<f32>) -> QGrads {
        let QTape {
            distinct,
            b,
            m,
            states,
            cond,
            acts,
        } = tape;
        let dq = distinct.reduce(dq, m, self.n_actions());
        let layers: Vec<LinRef<'_>> = self.rest.iter().map(HostLinear::as_ref).collect();
        let (rest, da) = mlp_tail_backward(&layers, &acts, dq, m * b);
        let h = self.first_state.d_out;
        let s = self.first_state.d_in;
        // The first layer's pre-activation of pair (m, b) is xs[b] + xc[m].
        let (d_xs, first_cond, d_cond) = match &self.first_cond {
            Some(fc) => {
                let mut d_xs = vec![0.0f32; b * h];
                let mut d_xc = vec![0.0f32; m * h];
                for (mi, block) in da.chunks_exact(b * h).enumerate() {
                    let dc = &mut d_xc[mi * h..(mi + 1) * h];
                    for (row, ds) in block.chunks_exact(h).zip(d_xs.chunks_exact_mut(h)) {
                        for ((&g, o), c) in row.iter().zip(ds.iter_mut()).zip(dc.iter_mut()) {
                            *o += g;
                            *c += g;
                        }
                    }
                }
                let c = fc.d_in;
                let mut dw = vec![0.0f32; c * h];
                gemm(&mut dw, &cond, true, &d_xc, false, [c, m, h], false);
                let mut d_cond = vec![0.0f32; m * c];
                gemm(&mut d_cond, &d_xc, false, &fc.w, true, [m, h, c], false);
                (d_xs, Some(dw), Some(d_cond))
            }
            None => (da, None, None),
        };
        let dw = input_weight_grad(&states, b, &d_xs, s, h);
        QGrads {
            first_state: (dw, col_sums(&d_xs, h)),
            first_cond,
            rest,
            d_cond,
        }
    }
}

/// Adds [`QGrads`] to `grads` under `q`'s parameters.
pub(crate) fn add_q_grads(grads: &mut HostGrads, q: &QNetwork, g: QGrads) {
    let mut linear = |l: &Linear, (w, b): (Vec<f32>, Vec<f32>)| {
        grads.insert(l.weight.id, w);
        if let Some(bias) = &l.bias {
            grads.insert(bias.id, b);
        }
    };
    linear(&q.first_state, g.first_state);
    if let (Some(l), Some(w)) = (&q.first_cond, g.first_cond) {
        linear(l, (w, Vec::new()));
    }
    for (l, wb) in q.rest.iter().zip(g.rest) {
        linear(l, wb);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::host::{argmax_rows, to_host};
    use burn::module::Param;
    use burn::tensor::TensorData;

    fn dev() -> Device {
        Device::flex()
    }

    #[test]
    fn one_row_gives_the_rows_of_the_product() {
        let (rows, d_in, d_out) = (4, 19, 37);
        let mut init = ParamInit::new(8);
        let w = init.uniform_vec(d_in * d_out, 1.0);
        let b = init.uniform_vec(d_out, 1.0);
        let mut x = init.uniform_vec(rows * d_in, 1.0);
        // Zeros (ReLU outputs) are skipped by the one-row loop.
        for v in x.iter_mut().step_by(3) {
            *v = 0.0;
        }
        let layer = LinRef {
            w: &w,
            b: &b,
            d_in,
            d_out,
        };
        let all = layer.forward(&x, rows);
        for r in 0..rows {
            let one = layer.forward(&x[r * d_in..(r + 1) * d_in], 1);
            for (a, e) in one.iter().zip(&all[r * d_out..(r + 1) * d_out]) {
                assert!((a - e).abs() < 1e-5, "row {r}: {a} vs {e}");
            }
        }
    }

    #[test]
    fn sparse_inputs_give_the_dense_products() {
        let (rows, d_in, d_out) = (9, 20, 7);
        let mut init = ParamInit::new(5);
        let w = init.uniform_vec(d_in * d_out, 1.0);
        let d = init.uniform_vec(rows * d_out, 1.0);
        let dense = |x: &[f32]| {
            let mut y = vec![0.0f32; rows * d_out];
            gemm(&mut y, x, false, &w, false, [rows, d_in, d_out], false);
            let mut dw = vec![0.0f32; d_in * d_out];
            gemm(&mut dw, x, true, &d, false, [d_in, rows, d_out], false);
            (y, dw)
        };
        // One-hot rows (a row of zeros too): the forward product is the dense one bit for bit.
        let mut one_hot = vec![0.0f32; rows * d_in];
        for r in 0..rows - 1 {
            one_hot[r * d_in + (r * 7) % d_in] = 1.0;
        }
        assert!(SparseRows::of(&one_hot, rows, d_in).is_some());
        let (y, dw) = dense(&one_hot);
        assert_eq!(input_product(&one_hot, rows, &w, d_in, d_out), y);
        let sdw = input_weight_grad(&one_hot, rows, &d, d_in, d_out);
        for (a, b) in sdw.iter().zip(&dw) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        // Two nonzeros with other values per row: equal up to rounding.
        let mut two = one_hot.clone();
        for r in 0..rows {
            two[r * d_in + (r * 3 + 1) % d_in] = 0.5;
        }
        assert!(SparseRows::of(&two, rows, d_in).is_some());
        let (y, dw) = dense(&two);
        for (a, b) in input_product(&two, rows, &w, d_in, d_out).iter().zip(&y) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        for (a, b) in input_weight_grad(&two, rows, &d, d_in, d_out)
            .iter()
            .zip(&dw)
        {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        // A dense input takes the dense product.
        let full = init.uniform_vec(rows * d_in, 1.0);
        assert!(SparseRows::of(&full, rows, d_in).is_none());
        let (y, dw) = dense(&full);
        assert_eq!(input_product(&full, rows, &w, d_in, d_out), y);
        assert_eq!(input_weight_grad(&full, rows, &d, d_in, d_out), dw);
    }

    fn rand_tensor(init: &mut ParamInit, shape: [usize; 2], device: &Device) -> Tensor<2> {
        let n = shape[0] * shape[1];
        Tensor::from_data(TensorData::new(init.uniform_vec(n, 1.0), shape), device)
    }

    #[test]
    fn shapes() {
        let d = dev();
        let q = QNetworkConfig::new(10, 6, 4).init_seeded(&d, 1);
        assert_eq!(q.state_dim(), 10);
        assert_eq!(q.cond_dim(), 6);
        assert_eq!(q.n_actions(), 4);
        let mut r = ParamInit::new(3);
        let s = rand_tensor(&mut r, [5, 10], &d);
        let c = rand_tensor(&mut r, [5, 6], &d);
        assert_eq!(q.forward(s.clone(), Some(c.clone())).dims(), [5, 4]);
        assert_eq!(q.forward_pairs(s, c.slice(0..3)).dims(), [3, 5, 4]);
        let p = QNetworkConfig::new(10, 0, 4).init_seeded(&d, 1);
        assert_eq!(p.rest.len(), 3);
        let s = rand_tensor(&mut r, [5, 10], &d);
        assert_eq!(p.forward(s, None).dims(), [5, 4]);
    }

    #[test]
    fn forward_pairs_matches_expanded_forward() {
        let d = dev();
        let q = QNetworkConfig::new(7, 5, 4).init_seeded(&d, 2);
        let mut r = ParamInit::new(9);
        let (b, m) = (6, 3);
        let s = rand_tensor(&mut r, [b, 7], &d);
        let c = rand_tensor(&mut r, [m, 5], &d);
        let pairs = to_host(q.forward_pairs(s.clone(), c.clone()));
        for mi in 0..m {
            let cm = c.clone().slice(mi..mi + 1).repeat_dim(0, b);
            let direct = to_host(q.forward(s.clone(), Some(cm)));
            let got = &pairs[mi * b * 4..(mi + 1) * b * 4];
            for (x, y) in direct.iter().zip(got) {
                assert!((x - y).abs() < 1e-5, "{x} vs {y}");
            }
        }
    }

    #[test]
    fn host_pass_and_hand_written_backward_match_autodiff() {
        let (b, m) = (6, 3);
        let mut r = ParamInit::new(4);
        let distinct = r.uniform_vec(b * 7, 1.0);
        match_autodiff(&distinct, b, m);
        // Repeated states (rows 3, 4 and 5 are rows 1, 0 and 1): the passes run on the three
        // distinct ones, and the gradients of the repeats add up.
        let mut repeated = distinct.clone();
        for (to, from) in [(3, 1), (4, 0), (5, 1)] {
            repeated.copy_within(from * 7..(from + 1) * 7, to * 7);
        }
        let d = DistinctRows::of(&repeated, b, 7);
        assert_eq!((d.len(), d.index.as_slice()), (3, &[0, 1, 2, 1, 0, 1][..]));
        match_autodiff(&repeated, b, m);
        // One-hot states with repeats (the sparse input layer on the distinct rows).
        let mut one_hot = vec![0.0f32; b * 7];
        for (row, cell) in [2, 5, 2, 6, 5, 2].into_iter().enumerate() {
            one_hot[row * 7 + cell] = 1.0;
        }
        assert_eq!(DistinctRows::of(&one_hot, b, 7).len(), 3);
        match_autodiff(&one_hot, b, m);
    }

    #[test]
    fn distinct_rows_expand_and_reduce_are_transposes() {
        let x = [1.0, 0.0, 2.0, 0.0, 1.0, 0.0, 0.0, 0.0, -0.0, 0.0];
        let d = DistinctRows::of(&x, 5, 2);
        // -0.0 and 0.0 differ in their bits, so rows 3 and 4 are distinct.
        assert_eq!((d.len(), d.index.as_slice()), (4, &[0, 1, 0, 2, 3][..]));
        assert_eq!(d.rows(&x), &[1.0, 0.0, 2.0, 0.0, 0.0, 0.0, -0.0, 0.0]);
        let (m, a) = (2, 1);
        let v: Vec<f32> = (0..m * 4).map(|i| i as f32).collect();
        assert_eq!(
            d.expand(v, m, a),
            [0.0, 1.0, 0.0, 2.0, 3.0, 4.0, 5.0, 4.0, 6.0, 7.0]
        );
        let g: Vec<f32> = (0..m * 5).map(|i| (i + 1) as f32).collect();
        assert_eq!(
            d.reduce(g, m, a),
            [4.0, 2.0, 4.0, 5.0, 14.0, 7.0, 9.0, 10.0]
        );
        // Rows whose hashes collide are told apart by their bits: with one hash for every row,
        // the same distinct rows in the same order.
        let chained = DistinctRows::of_hashed(&x, 5, 2, |_| 7);
        assert_eq!(
            (chained.n, &chained.index, &chained.rows),
            (d.n, &d.index, &d.rows)
        );
        let y: Vec<f32> = (0..60).map(|i| ((i * 7) % 5) as f32).collect();
        let (plain, one) = (
            DistinctRows::of(&y, 20, 3),
            DistinctRows::of_hashed(&y, 20, 3, |_| 0),
        );
        assert!(plain.len() < 20);
        assert_eq!(
            (plain.n, &plain.index, &plain.rows),
            (one.n, &one.index, &one.rows)
        );
        // Every row distinct: the input is used as it is.
        let all = DistinctRows::of(&x[..4], 2, 2);
        assert!(all.rows.is_none());
        assert_eq!(all.expand(vec![5.0, 6.0], 1, 1), [5.0, 6.0]);
    }

    /// The host pass and its backward pass against Burn's autodiff, on the states `s` `[b, 7]`.
    fn match_autodiff(s: &[f32], b: usize, m: usize) {
        let ad = dev().autodiff();
        let q = QNetworkConfig::new(7, 5, 4)
            .with_hidden(16)
            .init_seeded(&ad, 3);
        let mut r = ParamInit::new(4);
        let s: Tensor<2> = Tensor::from_data(TensorData::new(s.to_vec(), [b, 7]), &ad);
        let c = rand_tensor(&mut r, [m, 5], &ad).require_grad();
        let g_out = r.uniform_vec(m * b * 4, 1.0);
        let out = q.forward_pairs(s.clone(), c.clone());
        let g_t: Tensor<3> = Tensor::from_data(TensorData::new(g_out.clone(), [m, b, 4]), &ad);
        let grads = (out.clone() * g_t).sum().backward();
        let host = HostQNet::of(&q, HostValues::backend());
        let (values, tape) =
            host.forward_pairs(&to_host(s.inner()), b, &to_host(c.clone().inner()), m, true);
        for (x, y) in values.iter().zip(to_host(out.inner())) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
        let g = host.backward(tape.unwrap(), g_out);
        let close = |name: &str, want: Vec<f32>, got: &[f32]| {
            assert_eq!(want.len(), got.len(), "{name}");
            for (x, y) in want.iter().zip(got) {
                assert!((x - y).abs() < 1e-4, "{name}: {x} vs {y}");
            }
        };
        let grad2 = |p: &Param<Tensor<2>>| to_host(p.val().grad(&grads).unwrap());
        let grad1 = |p: &Param<Tensor<1>>| to_host(p.val().grad(&grads).unwrap());
        close("state W", grad2(&q.first_state.weight), &g.first_state.0);
        close(
            "state b",
            grad1(q.first_state.bias.as_ref().unwrap()),
            &g.first_state.1,
        );
        let fc = q.first_cond.as_ref().unwrap();
        close("cond W", grad2(&fc.weight), g.first_cond.as_ref().unwrap());
        for (i, (l, (w, bias))) in q.rest.iter().zip(&g.rest).enumerate() {
            close(&format!("W {i}"), grad2(&l.weight), w);
            close(&format!("b {i}"), grad1(l.bias.as_ref().unwrap()), bias);
        }
        close(
            "cond",
            to_host(c.grad(&grads).unwrap()),
            g.d_cond.as_ref().unwrap(),
        );
    }

    #[test]
    fn seed_fixes_init() {
        let d = dev();
        let a = QNetworkConfig::new(3, 2, 4).init_seeded(&d, 5);
        let b = QNetworkConfig::new(3, 2, 4).init_seeded(&d, 5);
        let c = QNetworkConfig::new(3, 2, 4).init_seeded(&d, 6);
        let wa = to_host(a.rest[0].weight.val());
        assert_eq!(wa, to_host(b.rest[0].weight.val()));
        assert_ne!(wa, to_host(c.rest[0].weight.val()));
    }

    #[test]
    fn argmax_rows_works() {
        assert_eq!(argmax_rows(&[1.0, 3.0, 2.0, 5.0, 0.0, -1.0], 3), vec![1, 0]);
    }
}
