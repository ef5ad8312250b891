//! The spec encoder: stacked bidirectional GRU layers (3 × hidden 64 by default) over the one-hot
//! tokens of a spec (a constant off the tenths grid is the mix of its two nearest tenths' one-hot
//! rows, `spec_lang::vocab::input_rows`); the encoding is the final hidden state of the last layer in each direction
//! (`[forward state at len−1, backward state at position 0]`, `2·hidden` values).
//!
//! The GRU is PyTorch/cuDNN's reset-after formulation
//! `r, z = σ(W_i{r,z} x + b_i{r,z} + W_h{r,z} h + b_h{r,z})`, `n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))`,
//! `h' = (1 − z) ⊙ n + z ⊙ h`, gate order `r, z, n` as in PyTorch; the backward direction runs
//! over each sequence reversed *within its own length*, and the final states are read at
//! `len − 1`, so padding never changes an encoding. It has two implementations:
//! - [`SpecEncoder::forward`]: Burn tensor operations (differentiable on an autodiff device; one
//!   input projection per layer for the whole sequence and both directions, the three gates of
//!   both directions fused in one batched matmul per step). It is the reference the host path is
//!   tested against, autodiff included.
//! - the host path, which training, target encodings and acting use ([`SpecEncoder::forward_tape`],
//!   [`SpecEncoder::backward`], [`SpecEncoder::encode_specs`]): the parameters are read to host
//!   memory (`into_data`, so it works on every backend), the recurrence runs on packed sequences
//!   (sorted by length, each step multiplies only the rows of the sequences still running, as
//!   PyTorch's `PackedSequence`; padding is never computed) with `faer`'s sequential matrix
//!   multiply, and the gradients go back as tensors. A GRU step is a handful of small matmuls
//!   (`[B, 64] × [64, 192]`), where a tensor library's per-operation overhead dwarfs the
//!   arithmetic; on the host a step costs the arithmetic. [`SpecEncoder::backward`] is a
//!   hand-written backward pass through time, checked against Burn's autodiff of
//!   [`SpecEncoder::forward`] in the tests. The two directions of a layer may run on two threads;
//!   each direction's arithmetic is the same either way, so results do not depend on it.
//! - `σ` and `tanh` are computed from `exp` on both paths (`tanh(x) = 2σ(2x) − 1`); the host
//!   path's `exp` is a branch-free polynomial within 2 ulp of libm's, so its gate loops vectorise.

use std::borrow::Cow;

use burn::config::Config;
use burn::module::{Module, Param};
use burn::tensor::{Device, Int, Tensor, TensorData};

use crate::nets::host::{HostParam, HostValues, ParamInit, gemm, to_host};
use crate::nets::simd::widened;

/// Configuration of a [`SpecEncoder`].
#[derive(Config, Debug)]
pub struct SpecEncoderConfig {
    /// Number of distinct tokens (the one-hot size).
    pub vocab_size: usize,
    /// GRU hidden size per direction.
    #[config(default = 64)]
    pub hidden: usize,
    /// Number of stacked bidirectional layers (at least 1).
    #[config(default = 3)]
    pub layers: usize,
}

impl SpecEncoderConfig {
    /// An encoder with random initial weights.
    pub fn init(&self, device: &Device) -> SpecEncoder {
        self.init_with(&mut ParamInit::random(), device)
    }

    /// An encoder whose initial weights are fixed by `seed`.
    pub fn init_seeded(&self, device: &Device, seed: u64) -> SpecEncoder {
        self.init_with(&mut ParamInit::new(seed), device)
    }

    pub(crate) fn init_with(&self, init: &mut ParamInit, device: &Device) -> SpecEncoder {
        let h = self.hidden;
        // PyTorch's GRU initialisation: every weight and bias uniform in ±1/sqrt(hidden).
        let bound = 1.0 / (h.max(1) as f32).sqrt();
        let layers = (0..self.layers.max(1))
            .map(|l| {
                let d_in = if l == 0 { self.vocab_size } else { 2 * h };
                BiGruLayer {
                    w_ih: init.uniform([2, d_in, 3 * h], bound, device),
                    b_ih: init.uniform([2, 1, 3 * h], bound, device),
                    w_hh: init.uniform([2, h, 3 * h], bound, device),
                    b_hh: init.uniform([2, 1, 3 * h], bound, device),
                }
            })
            .collect();
        SpecEncoder {
            layers,
            hidden: h,
            vocab_size: self.vocab_size,
        }
    }
}

/// One bidirectional GRU layer; index 0 of the leading dimension is the forward direction,
/// 1 the backward one. Gate order along the `3H` axis: reset, update, new (as PyTorch).
#[derive(Module, Debug)]
pub struct BiGruLayer {
    /// Input weights `[2, F, 3H]` (for the first layer `F` = vocabulary size: row `v` is the
    /// projection of the one-hot token `v`).
    pub w_ih: Param<Tensor<3>>,
    /// Input biases `[2, 1, 3H]`.
    pub b_ih: Param<Tensor<3>>,
    /// Recurrent weights `[2, H, 3H]`.
    pub w_hh: Param<Tensor<3>>,
    /// Recurrent biases `[2, 1, 3H]`.
    pub b_hh: Param<Tensor<3>>,
}

/// The spec encoder (see the module docs).
#[derive(Module, Debug)]
pub struct SpecEncoder {
    /// The stacked bidirectional layers.
    pub layers: Vec<BiGruLayer>,
    /// Hidden size per direction.
    pub hidden: usize,
    /// Vocabulary size (one-hot input size).
    pub vocab_size: usize,
}

/// Host-side index tables of one padded batch.
///
/// Stacked per-step tensors are laid out `[T, 2, B, ·]` (step, direction, batch); flattened,
/// row `(t·2 + d)·B + b`. Direction 1 runs over each sequence reversed within its own length.
pub(crate) struct BatchIndex {
    /// `[T·2·B]` flat `[B, T]` token positions, ordered `(t, d, b)`: `b·T + t` for the forward
    /// direction, `b·T + rev_b(t)` for the backward one.
    token_pos: Vec<i64>,
    /// `[2·T·B·2]` rows of the stacked layer output `[T·2·B, H]` that form the next layer's
    /// input `[2, T·B, 2H]` (direction frame, step, batch, part: forward output, backward output).
    next_input: Vec<i64>,
    /// `[B·2]` rows of the stacked output holding the final states (batch, direction).
    finals: Vec<i64>,
}

/// The length of sequence `bi` of a padded batch of width `t`, clamped to `1..=t` (a missing
/// length is the full width).
fn seq_len(lengths: &[usize], bi: usize, t: usize) -> usize {
    lengths.get(bi).copied().unwrap_or(t).clamp(1, t.max(1))
}

impl BatchIndex {
    fn new(b: usize, t: usize, lengths: &[usize]) -> Self {
        let len = |bi: usize| seq_len(lengths, bi, t);
        // Position in the backward frame ↔ original position (an involution).
        let rev = |bi: usize, ti: usize| {
            let l = len(bi);
            if ti < l { l - 1 - ti } else { ti }
        };
        let row = |d: usize, ti: usize, bi: usize| ((ti * 2 + d) * b + bi) as i64;
        let mut token_pos = Vec::with_capacity(2 * t * b);
        for ti in 0..t {
            for d in 0..2 {
                for bi in 0..b {
                    let src = if d == 0 { ti } else { rev(bi, ti) };
                    token_pos.push((bi * t + src) as i64);
                }
            }
        }
        let mut next_input = Vec::with_capacity(4 * t * b);
        for frame in 0..2 {
            for ti in 0..t {
                for bi in 0..b {
                    let (fwd_t, bwd_t) = if frame == 0 {
                        (ti, rev(bi, ti))
                    } else {
                        (rev(bi, ti), ti)
                    };
                    next_input.push(row(0, fwd_t, bi));
                    next_input.push(row(1, bwd_t, bi));
                }
            }
        }
        let mut finals = Vec::with_capacity(2 * b);
        for bi in 0..b {
            let last = len(bi) - 1;
            finals.push(row(0, last, bi));
            finals.push(row(1, last, bi));
        }
        Self {
            token_pos,
            next_input,
            finals,
        }
    }
}

fn int_tensor(values: &[i64], device: &Device) -> Tensor<1, Int> {
    Tensor::from_data(TensorData::new(values.to_vec(), [values.len()]), device)
}

/// Logistic sigmoid from `exp` (Flex's `exp` is several times cheaper than its `sigmoid`/`tanh`).
fn sigmoid<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    x.neg().exp().add_scalar(1.0).recip()
}

/// `tanh(x) = 2·σ(2x) − 1`.
fn tanh<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    x.mul_scalar(-2.0)
        .exp()
        .add_scalar(1.0)
        .recip()
        .mul_scalar(2.0)
        .sub_scalar(1.0)
}

/// Gradients of one layer's parameters (same shapes as the parameters).
pub struct LayerGrads {
    /// Of [`BiGruLayer::w_ih`].
    pub w_ih: Tensor<3>,
    /// Of [`BiGruLayer::b_ih`].
    pub b_ih: Tensor<3>,
    /// Of [`BiGruLayer::w_hh`].
    pub w_hh: Tensor<3>,
    /// Of [`BiGruLayer::b_hh`].
    pub b_hh: Tensor<3>,
}

/// [`LayerGrads`] as host values (row-major, both directions: `[2, F, 3H]`, `[2, 1, 3H]`,
/// `[2, H, 3H]`, `[2, 1, 3H]`).
pub struct HostLayerGrads {
    /// Of [`BiGruLayer::w_ih`].
    pub w_ih: Vec<f32>,
    /// Of [`BiGruLayer::b_ih`].
    pub b_ih: Vec<f32>,
    /// Of [`BiGruLayer::w_hh`].
    pub w_hh: Vec<f32>,
    /// Of [`BiGruLayer::b_hh`].
    pub b_hh: Vec<f32>,
}

impl SpecEncoder {
    /// Size of an encoding (`2·hidden`).
    pub fn output_dim(&self) -> usize {
        2 * self.hidden
    }

    /// Encodes a padded batch of token sequences with Burn tensor operations (differentiable
    /// when the module is on an autodiff device; the reference of the host path).
    ///
    /// # Shapes
    /// `tokens: [B, T]` Int ids (values at positions `≥ lengths[b]` are padding and may be
    /// anything); `lengths: [B]` (each clamped to `1..=T`) → `[B, 2·hidden]`.
    pub fn forward(&self, tokens: Tensor<2, Int>, lengths: &[usize]) -> Tensor<2> {
        let device = tokens.device();
        let [b, t] = tokens.dims();
        let h = self.hidden;
        let v = self.vocab_size;
        let idx = BatchIndex::new(b, t, lengths);
        let tb = t * b;

        // Layer-0 inputs: each (t, d, b) row mixes two rows of the stacked input matrix
        // [2V, 3H] (`input_of`; one row with weight 1 except for constants off the grid).
        let ids: Vec<i64> = tokens.into_data().iter::<i64>().collect();
        let mut rows_a = Vec::with_capacity(2 * tb);
        let mut rows_b = Vec::with_capacity(2 * tb);
        let mut weights = Vec::with_capacity(4 * tb);
        for (i, &pos) in idx.token_pos.iter().enumerate() {
            let d = (i / b) % 2;
            let [(ra, wa), (rb, wb)] = input_of(ids[pos as usize], v);
            rows_a.push((d * v + ra) as i64);
            rows_b.push((d * v + rb) as i64);
            weights.extend([wa, wb]);
        }
        let mixed = weights.chunks_exact(2).any(|w| w[1] != 0.0);
        let weights: Tensor<2> = Tensor::from_data(TensorData::new(weights, [2 * tb, 2]), &device);

        let mut out: Option<Tensor<2>> = None; // stacked outputs [T·2·B, H]
        for (l, layer) in self.layers.iter().enumerate() {
            let b_ih = layer.b_ih.val().unsqueeze_dim::<4>(0); // [1, 2, 1, 3H]
            let gi = if l == 0 {
                let w = layer.w_ih.val().reshape([2 * v, 3 * h]);
                let a = w.clone().select(0, int_tensor(&rows_a, &device));
                let x = if mixed {
                    let wa = weights.clone().slice([0..2 * tb, 0..1]);
                    let wb = weights.clone().slice([0..2 * tb, 1..2]);
                    a * wa + w.select(0, int_tensor(&rows_b, &device)) * wb
                } else {
                    a
                };
                x.reshape([t, 2, b, 3 * h]) + b_ih
            } else {
                let prev = out.take().expect("previous layer output");
                let x = prev
                    .select(0, int_tensor(&idx.next_input, &device))
                    .reshape([2, tb, 2 * h]);
                x.matmul(layer.w_ih.val())
                    .reshape([2, t, b, 3 * h])
                    .swap_dims(0, 1)
                    + b_ih
            };
            let w_hh = layer.w_hh.val();
            let b_hh = layer.b_hh.val();
            let mut state: Tensor<3> = Tensor::zeros([2, b, h], &device);
            let mut hs = Vec::with_capacity(t);
            for ti in 0..t {
                let gi_t = gi.clone().slice(ti..ti + 1).reshape([2, b, 3 * h]);
                let gh = state.clone().matmul(w_hh.clone()) + b_hh.clone();
                let rz = sigmoid(
                    gi_t.clone().slice([0..2, 0..b, 0..2 * h])
                        + gh.clone().slice([0..2, 0..b, 0..2 * h]),
                );
                let r = rz.clone().slice([0..2, 0..b, 0..h]);
                let z = rz.slice([0..2, 0..b, h..2 * h]);
                let ghn = gh.slice([0..2, 0..b, 2 * h..3 * h]);
                let n = tanh(gi_t.slice([0..2, 0..b, 2 * h..3 * h]) + r * ghn);
                state = n.clone() + z * (state - n);
                hs.push(state.clone());
            }
            out = Some(Tensor::stack::<4>(hs, 0).reshape([2 * tb, h]));
        }
        out.expect("at least one layer")
            .select(0, int_tensor(&idx.finals, &device))
            .reshape([b, 2 * h])
    }

    /// Encodes spec token sequences on the host path (no autodiff, no tape): `[M, 2·hidden]` on
    /// `device`. Equal to [`Self::forward`] of [`token_batch`] up to rounding.
    pub fn encode_specs(&self, specs: &[Vec<u32>], device: &Device) -> Tensor<2> {
        let b = specs.len();
        Tensor::from_data(
            TensorData::new(self.encode_host(specs), [b, 2 * self.hidden]),
            device,
        )
    }

    /// [`Self::encode_specs`] as host values `[M, 2·hidden]`, row-major.
    pub fn encode_host(&self, specs: &[Vec<u32>]) -> Vec<f32> {
        self.encode_host_with(&self.host_weights(HostValues::backend()), specs)
    }

    /// The parameters on the host (read from `values`), for [`Self::encode_host_with`].
    pub fn host_weights(&self, values: HostValues<'_>) -> HostEncoder {
        HostEncoder(
            self.layers
                .iter()
                .map(|l| HostLayer::of(l, values))
                .collect(),
        )
    }

    /// [`Self::encode_host`] with parameters already on the host (`weights`, of this encoder).
    pub fn encode_host_with(&self, weights: &HostEncoder, specs: &[Vec<u32>]) -> Vec<f32> {
        let (tokens, b, t) = host_tokens(specs);
        let lengths: Vec<usize> = specs.iter().map(Vec::len).collect();
        self.run_host(
            Cow::Borrowed(&weights.0),
            &tokens,
            b,
            t,
            &lengths,
            false,
            false,
        )
        .0
    }

    /// Encodes like [`Self::forward`] (on the parameters' plain values, without autodiff) on the
    /// host path, recording what [`Self::backward`] needs. This is how the learner trains the
    /// encoder.
    pub fn forward_tape(
        &self,
        tokens: Tensor<2, Int>,
        lengths: &[usize],
    ) -> (Tensor<2>, EncoderTape) {
        let device = tokens.device();
        let [b, t] = tokens.dims();
        let ids: Vec<i64> = tokens.inner().into_data().iter::<i64>().collect();
        let weights = self.host_weights(HostValues::backend()).0;
        let (enc, tape) = self.run_host(Cow::Owned(weights), &ids, b, t, lengths, true, false);
        let enc = Tensor::from_data(TensorData::new(enc, [b, 2 * self.hidden]), &device);
        (enc, tape.expect("tape recorded"))
    }

    /// [`Self::forward_tape`] of spec token sequences given on the host, returning host values
    /// `[M, 2·hidden]`, on the parameters read from `values`; with `parallel`, the two
    /// directions of each layer run on two threads (same results).
    pub fn forward_tape_host(
        &self,
        specs: &[Vec<u32>],
        parallel: bool,
        values: HostValues<'_>,
    ) -> (Vec<f32>, EncoderTape) {
        let (tokens, b, t) = host_tokens(specs);
        let lengths: Vec<usize> = specs.iter().map(Vec::len).collect();
        let weights = self.host_weights(values).0;
        let (enc, tape) =
            self.run_host(Cow::Owned(weights), &tokens, b, t, &lengths, true, parallel);
        (enc, tape.expect("tape recorded"))
    }

    /// The host forward pass of `tokens` (`[B, T]` row-major): the encodings `[B, 2H]`
    /// row-major, and with `record` the tape (which keeps `weights`).
    #[allow(clippy::too_many_arguments)]
    fn run_host(
        &self,
        weights: Cow<'_, [HostLayer]>,
        tokens: &[i64],
        b: usize,
        t: usize,
        lengths: &[usize],
        record: bool,
        parallel: bool,
    ) -> (Vec<f32>, Option<EncoderTape>) {
        let h = self.hidden;
        let g = 3 * h;
        let v = self.vocab_size;
        let pk = Packing::new(b, t, lengths);
        let rows = pk.rows();
        // Layer-0 inputs of each packed (position-major) row (`input_of`).
        let mut tok = Vec::with_capacity(rows);
        for p in 0..pk.t {
            for i in 0..pk.active[p] {
                tok.push(input_of(tokens[pk.order[i] * t + p], v));
            }
        }
        let mut outs: Vec<Vec<f32>> = Vec::with_capacity(weights.len());
        let mut dirs = Vec::with_capacity(weights.len());
        for (l, w) in weights.iter().enumerate() {
            let f = if l == 0 { v } else { 2 * h };
            let prev = outs.last();
            let (fwd, bwd) = both(parallel, |d| {
                // The input projection gi = x·W_ih + b_ih of every packed row, [R, 3H].
                let w_ih = &w.w_ih[d * f * g..(d + 1) * f * g];
                let b_ih = &w.b_ih[d * g..(d + 1) * g];
                let mut gi = vec![0.0f32; rows * g];
                match prev {
                    None => {
                        for (row, &[(a, wa), (c, wc)]) in gi.chunks_exact_mut(g).zip(&tok) {
                            let ra = &w_ih[a * g..(a + 1) * g];
                            if wc == 0.0 {
                                for ((o, &wv), &bv) in row.iter_mut().zip(ra).zip(b_ih) {
                                    *o = wv + bv;
                                }
                            } else {
                                let rc = &w_ih[c * g..(c + 1) * g];
                                for (((o, &x), &y), &bv) in row.iter_mut().zip(ra).zip(rc).zip(b_ih)
                                {
                                    *o = wa * x + wc * y + bv;
                                }
                            }
                        }
                    }
                    Some(x) => {
                        gemm(&mut gi, x, false, w_ih, false, [rows, f, g], false);
                        for row in gi.chunks_exact_mut(g) {
                            for (o, &bv) in row.iter_mut().zip(b_ih) {
                                *o += bv;
                            }
                        }
                    }
                }
                let w_hh = &w.w_hh[d * h * g..(d + 1) * h * g];
                let b_hh = &w.b_hh[d * g..(d + 1) * g];
                forward_direction(&pk, d, h, &gi, w_hh, b_hh, record)
            });
            // The layer output [R, 2H]: forward half, backward half.
            let mut out = vec![0.0f32; rows * 2 * h];
            for ((o, a), c) in out
                .chunks_exact_mut(2 * h)
                .zip(fwd.0.chunks_exact(h))
                .zip(bwd.0.chunks_exact(h))
            {
                o[..h].copy_from_slice(a);
                o[h..].copy_from_slice(c);
            }
            outs.push(out);
            if record {
                dirs.push([fwd.1.expect("tape"), bwd.1.expect("tape")]);
            }
        }
        let last = outs.last().expect("at least one layer");
        let mut enc = vec![0.0f32; b * 2 * h];
        for i in 0..b {
            let bi = pk.order[i];
            let fin = (pk.off[pk.lens[i] - 1] + i) * 2 * h;
            let first = (pk.off[0] + i) * 2 * h;
            enc[bi * 2 * h..bi * 2 * h + h].copy_from_slice(&last[fin..fin + h]);
            enc[bi * 2 * h + h..(bi + 1) * 2 * h].copy_from_slice(&last[first + h..first + 2 * h]);
        }
        let tape = record.then(|| EncoderTape {
            pk,
            tok,
            weights: weights.into_owned(),
            outs,
            dirs,
        });
        (enc, tape)
    }

    /// Backward pass through time: the gradients of every layer's parameters, given the
    /// gradient `d_enc: [B, 2·hidden]` of the loss with respect to the encodings returned by
    /// [`Self::forward_tape`] (plain tensors, no autodiff). With `parallel`, the two directions
    /// of each layer run on two threads (same results).
    pub fn backward(&self, tape: EncoderTape, d_enc: Tensor<2>, parallel: bool) -> Vec<LayerGrads> {
        let device = d_enc.device();
        let (h, v) = (self.hidden, self.vocab_size);
        let t3 = |x: Vec<f32>, shape: [usize; 3]| {
            Tensor::<3>::from_data(TensorData::new(x, shape), &device)
        };
        self.backward_host(tape, &to_host(d_enc.inner()), parallel)
            .into_iter()
            .enumerate()
            .map(|(l, g)| {
                let f = if l == 0 { v } else { 2 * h };
                LayerGrads {
                    w_ih: t3(g.w_ih, [2, f, 3 * h]),
                    b_ih: t3(g.b_ih, [2, 1, 3 * h]),
                    w_hh: t3(g.w_hh, [2, h, 3 * h]),
                    b_hh: t3(g.b_hh, [2, 1, 3 * h]),
                }
            })
            .collect()
    }

    /// [`Self::backward`] from host values `g_enc` `[B, 2·hidden]`, to host values.
    pub fn backward_host(
        &self,
        tape: EncoderTape,
        g_enc: &[f32],
        parallel: bool,
    ) -> Vec<HostLayerGrads> {
        let EncoderTape {
            pk,
            tok,
            weights,
            outs,
            dirs,
        } = tape;
        let (h, v) = (self.hidden, self.vocab_size);
        let g = 3 * h;
        let rows = pk.rows();
        // Gradient w.r.t. the current layer's output [R, 2H] (packed, position-major).
        let mut d_y = vec![0.0f32; rows * 2 * h];
        for i in 0..pk.b {
            let bi = pk.order[i];
            let fin = (pk.off[pk.lens[i] - 1] + i) * 2 * h;
            let first = (pk.off[0] + i) * 2 * h;
            for j in 0..h {
                d_y[fin + j] += g_enc[bi * 2 * h + j];
                d_y[first + h + j] += g_enc[bi * 2 * h + h + j];
            }
        }
        let mut grads = Vec::with_capacity(weights.len());
        for l in (0..weights.len()).rev() {
            let w = &weights[l];
            let f = if l == 0 { v } else { 2 * h };
            let x = (l > 0).then(|| outs[l - 1].as_slice());
            let d_y_ref = &d_y;
            let (g0, g1) = both(parallel, |d| {
                let w_hh = &w.w_hh[d * h * g..(d + 1) * h * g];
                let mut dg = backward_direction(&pk, d, h, &dirs[l][d], d_y_ref, w_hh);
                let w_ih = &w.w_ih[d * f * g..(d + 1) * f * g];
                let mut d_w_ih = vec![0.0f32; f * g];
                match x {
                    None => {
                        for (row, &[(a, wa), (c, wc)]) in dg.dgi.chunks_exact(g).zip(&tok) {
                            if wc == 0.0 {
                                for (o, &dv) in d_w_ih[a * g..(a + 1) * g].iter_mut().zip(row) {
                                    *o += dv;
                                }
                            } else {
                                for (o, &dv) in d_w_ih[a * g..(a + 1) * g].iter_mut().zip(row) {
                                    *o += wa * dv;
                                }
                                for (o, &dv) in d_w_ih[c * g..(c + 1) * g].iter_mut().zip(row) {
                                    *o += wc * dv;
                                }
                            }
                        }
                    }
                    Some(x) => {
                        gemm(&mut d_w_ih, x, true, &dg.dgi, false, [f, rows, g], false);
                        let mut dx = vec![0.0f32; rows * f];
                        gemm(&mut dx, &dg.dgi, false, w_ih, true, [rows, g, f], false);
                        dg.dx = Some(dx);
                    }
                }
                (dg, d_w_ih)
            });
            if l > 0 {
                let (a, c) = (g0.0.dx.as_ref(), g1.0.dx.as_ref());
                for ((o, &p), &q) in d_y.iter_mut().zip(a.expect("dx")).zip(c.expect("dx")) {
                    *o = p + q;
                }
            }
            let pair = |a: &[f32], c: &[f32]| [a, c].concat();
            grads.push(HostLayerGrads {
                w_ih: pair(&g0.1, &g1.1),
                b_ih: pair(&g0.0.b_ih, &g1.0.b_ih),
                w_hh: pair(&g0.0.w_hh, &g1.0.w_hh),
                b_hh: pair(&g0.0.b_hh, &g1.0.b_hh),
            });
        }
        grads.reverse();
        grads
    }
}

/// Runs `f(0)` and `f(1)` (the two directions), on two threads when `parallel`.
fn both<T: Send>(parallel: bool, f: impl Fn(usize) -> T + Sync) -> (T, T) {
    if parallel {
        std::thread::scope(|s| {
            let other = s.spawn(|| f(1));
            let a = f(0);
            (a, other.join().expect("encoder direction thread"))
        })
    } else {
        (f(0), f(1))
    }
}

/// The first layer's input for token `id`: two rows of its input matrix and their weights
/// (`spec_lang::vocab::input_rows`: one row with weight 1, or for a constant off the tenths
/// grid the two nearest tenths), each row clamped into `0..v` as padding and unknown ids are.
fn input_of(id: i64, v: usize) -> [(usize, f32); 2] {
    let clamp = |r: i64| r.clamp(0, v.saturating_sub(1) as i64) as usize;
    match u32::try_from(id) {
        Ok(u) => {
            let [(a, wa), (c, wc)] = spec_lang::vocab::input_rows(u);
            [(clamp(a.into()), wa), (clamp(c.into()), wc)]
        }
        Err(_) => [(clamp(id), 1.0), (clamp(id), 0.0)],
    }
}

/// `[B, T]` row-major token ids of `specs` padded with 0 (`T` = the longest, at least 1).
fn host_tokens(specs: &[Vec<u32>]) -> (Vec<i64>, usize, usize) {
    let b = specs.len();
    let t = specs.iter().map(Vec::len).max().unwrap_or(0).max(1);
    let mut data = vec![0i64; b * t];
    for (bi, s) in specs.iter().enumerate() {
        for (ti, &v) in s.iter().enumerate() {
            data[bi * t + ti] = i64::from(v);
        }
    }
    (data, b, t)
}

// ---------------------------------------------------------------------------------------------
// The host path

/// `σ(x)` from [`exp`].
#[inline(always)]
fn sig(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// `eˣ` within 2 ulp of `f32::exp` for `x` in [−87, 88] (clamped outside), as Cephes' `expf`:
/// `x = n·ln 2 + r`, a degree-7 polynomial in `r`, then `2ⁿ` by the exponent bits. Unlike the
/// libm call it has no branch or call, so the gate loops around it vectorise; and it is the same
/// `f32` arithmetic on every machine.
#[inline(always)]
fn exp(x: f32) -> f32 {
    // Rounds to the nearest integer by the float format (no `floor`, which is a call on SSE2).
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2²³
    let x = x.clamp(-87.0, 88.0);
    let t = x * std::f32::consts::LOG2_E + ROUND;
    let n = t - ROUND;
    // ln 2 in two parts, so that `n·ln 2` is exact enough.
    let r = x - n * 0.693_359_4 - n * -2.121_944_4e-4;
    let p = ((((1.987_569_1e-4 * r + 1.398_2e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 0.166_666_65)
        * r
        + 0.5;
    let y = p * (r * r) + r + 1.0;
    let k = (t.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32);
    y * f32::from_bits(((k + 127) << 23) as u32)
}

/// The packed layout of one batch: sequences sorted by length (longest first, stable), and for
/// every position `p` the rows `off[p]..off[p] + active[p]` of the sequences that reach it.
/// Per-row buffers `[R, ·]` are laid out so, `R = Σ lengths`: position-major (the layer inputs
/// and outputs, `gi`), or step-major for one direction (its tape), the same rows since a
/// sequence takes part in step `s` exactly when it has a position `s`.
struct Packing {
    b: usize,
    t: usize,
    /// Length of each packed sequence (non-increasing), clamped to `1..=T`.
    lens: Vec<usize>,
    /// Packed index → batch index.
    order: Vec<usize>,
    /// First row of each position; `off[T] = R`.
    off: Vec<usize>,
    /// Sequences reaching each position (they are the first `active[p]`).
    active: Vec<usize>,
}

impl Packing {
    fn new(b: usize, t: usize, lengths: &[usize]) -> Self {
        let len = |bi: usize| seq_len(lengths, bi, t);
        let mut order: Vec<usize> = (0..b).collect();
        order.sort_by_key(|&i| std::cmp::Reverse(len(i)));
        let lens: Vec<usize> = order.iter().map(|&i| len(i)).collect();
        let mut off = Vec::with_capacity(t + 1);
        let mut active = Vec::with_capacity(t);
        let mut acc = 0;
        for p in 0..t {
            off.push(acc);
            let k = lens.iter().take_while(|&&l| l > p).count();
            active.push(k);
            acc += k;
        }
        off.push(acc);
        Self {
            b,
            t,
            lens,
            order,
            off,
            active,
        }
    }

    fn rows(&self) -> usize {
        self.off[self.t]
    }

    /// Position-major row of packed sequence `i` at step `s` of direction `d`.
    #[inline(always)]
    fn pos_row(&self, d: usize, s: usize, i: usize) -> usize {
        let p = if d == 0 { s } else { self.lens[i] - 1 - s };
        self.off[p] + i
    }
}

/// One layer's parameters on the host (row-major, both directions).
#[derive(Clone)]
struct HostLayer {
    /// `[2, F, 3H]`.
    w_ih: HostParam,
    /// `[2, 3H]`.
    b_ih: HostParam,
    /// `[2, H, 3H]`.
    w_hh: HostParam,
    /// `[2, 3H]`.
    b_hh: HostParam,
}

impl HostLayer {
    fn of(layer: &BiGruLayer, values: HostValues<'_>) -> Self {
        Self {
            w_ih: values.read(&layer.w_ih),
            b_ih: values.read(&layer.b_ih),
            w_hh: values.read(&layer.w_hh),
            b_hh: values.read(&layer.b_hh),
        }
    }
}

/// An encoder's parameters on the host ([`SpecEncoder::host_weights`]), e.g. the target
/// encoder's, read once per target period.
#[derive(Clone)]
pub struct HostEncoder(Vec<HostLayer>);

/// What one direction of one layer recorded, step-major `[R, H]` each.
struct DirTape {
    /// Reset gates.
    r: Vec<f32>,
    /// Update gates.
    z: Vec<f32>,
    /// Candidate states.
    n: Vec<f32>,
    /// `W_hn·h + b_hn`.
    ghn: Vec<f32>,
    /// The state before the step.
    h_prev: Vec<f32>,
}

/// The forward pass of [`SpecEncoder::forward_tape`], kept for [`SpecEncoder::backward`].
pub struct EncoderTape {
    pk: Packing,
    /// The token of each packed row (the layer-0 input).
    tok: Vec<[(usize, f32); 2]>,
    /// The parameters the pass used.
    weights: Vec<HostLayer>,
    /// Each layer's output `[R, 2H]` (the next layer's input).
    outs: Vec<Vec<f32>>,
    /// Each layer's tapes, by direction.
    dirs: Vec<[DirTape; 2]>,
}

widened! {
    /// The recurrence of direction `d` of one layer over its input gates `gi` (`[R, 3H]`,
    /// position-major, biases included): its outputs `[R, H]` (position-major) and, with `record`,
    /// its tape.
    fn forward_direction<'a>(pk: &'a Packing, d: usize, h: usize, gi: &'a [f32], w_hh: &'a [f32], b_hh: &'a [f32], record: bool) -> (Vec<f32>, Option<DirTape>) = forward_direction_body;
}

/// The body of [`forward_direction`] (inlined into its SIMD-dispatched copies).
#[inline(always)]
fn forward_direction_body(
    pk: &Packing,
    d: usize,
    h: usize,
    gi: &[f32],
    w_hh: &[f32],
    b_hh: &[f32],
    record: bool,
) -> (Vec<f32>, Option<DirTape>) {
    let g = 3 * h;
    let rows = pk.rows();
    let mut out = vec![0.0f32; rows * h];
    let buf = || {
        if record {
            vec![0.0f32; rows * h]
        } else {
            Vec::new()
        }
    };
    let (mut tr, mut tz, mut tn, mut tg, mut tp) = (buf(), buf(), buf(), buf(), buf());
    let mut state = vec![0.0f32; pk.b * h];
    let mut gh = vec![0.0f32; pk.b * g];
    // One row's gates, each computed in its own loop over the units (so that it vectorises).
    let (mut r, mut z, mut n, mut ghn) =
        (vec![0.0f32; h], vec![0.0; h], vec![0.0; h], vec![0.0; h]);
    let (b_r, b_rest) = b_hh.split_at(h);
    let (b_z, b_n) = b_rest.split_at(h);
    for s in 0..pk.t {
        let k = pk.active[s];
        if k == 0 {
            break;
        }
        gemm(&mut gh, &state, false, w_hh, false, [k, h, g], false);
        for i in 0..k {
            let prow = pk.pos_row(d, s, i);
            let srow = pk.off[s] + i;
            let (gi_r, gi_rest) = gi[prow * g..(prow + 1) * g].split_at(h);
            let (gi_z, gi_n) = gi_rest.split_at(h);
            let (gh_r, gh_rest) = gh[i * g..(i + 1) * g].split_at(h);
            let (gh_z, gh_n) = gh_rest.split_at(h);
            for (((o, &a), &c), &bv) in r.iter_mut().zip(gi_r).zip(gh_r).zip(b_r) {
                *o = sig(a + (c + bv));
            }
            for (((o, &a), &c), &bv) in z.iter_mut().zip(gi_z).zip(gh_z).zip(b_z) {
                *o = sig(a + (c + bv));
            }
            for ((o, &c), &bv) in ghn.iter_mut().zip(gh_n).zip(b_n) {
                *o = c + bv;
            }
            for (((o, &a), &rv), &gv) in n.iter_mut().zip(gi_n).zip(&r).zip(&ghn) {
                *o = 2.0 * sig(2.0 * (a + rv * gv)) - 1.0;
            }
            let st = &mut state[i * h..(i + 1) * h];
            if record {
                let e = srow * h..(srow + 1) * h;
                tr[e.clone()].copy_from_slice(&r);
                tz[e.clone()].copy_from_slice(&z);
                tn[e.clone()].copy_from_slice(&n);
                tg[e.clone()].copy_from_slice(&ghn);
                tp[e].copy_from_slice(st);
            }
            for ((sv, &nv), &zv) in st.iter_mut().zip(&n).zip(&z) {
                *sv = nv + zv * (*sv - nv);
            }
            out[prow * h..(prow + 1) * h].copy_from_slice(st);
        }
    }
    let tape = record.then_some(DirTape {
        r: tr,
        z: tz,
        n: tn,
        ghn: tg,
        h_prev: tp,
    });
    (out, tape)
}

/// Gradients of one direction of one layer.
struct DirGrads {
    /// `∂gi` `[R, 3H]`, position-major (the input projection's gradient).
    dgi: Vec<f32>,
    /// `[3H]`.
    b_ih: Vec<f32>,
    /// `[3H]`.
    b_hh: Vec<f32>,
    /// `[H, 3H]`.
    w_hh: Vec<f32>,
    /// The layer input's gradient from this direction `[R, F]` (layers ≥ 1).
    dx: Option<Vec<f32>>,
}

widened! {
    /// Backward through time of direction `d` (reset-after GRU, see the module docs): with
    /// `h' = n + z ⊙ (h − n)`, `n = tanh(a_n)`, `a_n = gi_n + r ⊙ ghn`, `r, z = σ(a_{r,z})`:
    /// `∂a_n = ∂h'(1 − z)(1 − n²)`, `∂a_z = ∂h'(h − n) z(1 − z)`, `∂a_r = ∂a_n · ghn · r(1 − r)`,
    /// `∂ghn = ∂a_n ⊙ r`, `∂h = ∂h' ⊙ z + [∂a_r, ∂a_z, ∂ghn]·W_hhᵀ`. `d_y`: the gradient of the
    /// layer output `[R, 2H]` (this direction's half is read).
    fn backward_direction<'a>(pk: &'a Packing, d: usize, h: usize, tp: &'a DirTape, d_y: &'a [f32], w_hh: &'a [f32]) -> DirGrads = backward_direction_body;
}

/// The body of [`backward_direction`] (inlined into its SIMD-dispatched copies).
#[inline(always)]
fn backward_direction_body(
    pk: &Packing,
    d: usize,
    h: usize,
    tp: &DirTape,
    d_y: &[f32],
    w_hh: &[f32],
) -> DirGrads {
    let g = 3 * h;
    let rows = pk.rows();
    let mut dgh = vec![0.0f32; rows * g]; // step-major
    let mut dgi = vec![0.0f32; rows * g]; // position-major
    let mut dh = vec![0.0f32; pk.b * h];
    for s in (0..pk.t).rev() {
        let k = pk.active[s];
        if k == 0 {
            continue;
        }
        for i in 0..k {
            let prow = pk.pos_row(d, s, i);
            let srow = pk.off[s] + i;
            let dyr = &d_y[prow * 2 * h + d * h..prow * 2 * h + (d + 1) * h];
            let dhr = &mut dh[i * h..(i + 1) * h];
            let e = srow * h;
            let (r, z, n) = (&tp.r[e..e + h], &tp.z[e..e + h], &tp.n[e..e + h]);
            let (ghn, hp) = (&tp.ghn[e..e + h], &tp.h_prev[e..e + h]);
            let (gh_r, gi_r) = (
                &mut dgh[srow * g..(srow + 1) * g],
                &mut dgi[prow * g..(prow + 1) * g],
            );
            for j in 0..h {
                let dhj = dhr[j] + dyr[j];
                let omz = 1.0 - z[j];
                let da_n = dhj * (omz * (1.0 - n[j] * n[j]));
                let da_z = dhj * ((hp[j] - n[j]) * z[j] * omz);
                let da_r = da_n * (ghn[j] * r[j] * (1.0 - r[j]));
                gh_r[j] = da_r;
                gh_r[h + j] = da_z;
                gh_r[2 * h + j] = da_n * r[j];
                gi_r[j] = da_r;
                gi_r[h + j] = da_z;
                gi_r[2 * h + j] = da_n;
                dhr[j] = dhj * z[j];
            }
        }
        let o = pk.off[s] * g;
        gemm(
            &mut dh,
            &dgh[o..o + k * g],
            false,
            w_hh,
            true,
            [k, g, h],
            true,
        );
    }
    let col_sums = |m: &[f32]| {
        let mut acc = vec![0.0f32; g];
        for row in m.chunks_exact(g) {
            for (a, &x) in acc.iter_mut().zip(row) {
                *a += x;
            }
        }
        acc
    };
    let mut w = vec![0.0f32; h * g];
    gemm(&mut w, &tp.h_prev, true, &dgh, false, [h, rows, g], false);
    DirGrads {
        b_ih: col_sums(&dgi),
        b_hh: col_sums(&dgh),
        w_hh: w,
        dgi,
        dx: None,
    }
}

/// Pads token sequences into one `[B, T]` Int tensor (`T` = the longest, at least 1; padding
/// value 0) and returns it with the lengths.
pub fn token_batch(seqs: &[Vec<u32>], device: &Device) -> (Tensor<2, Int>, Vec<usize>) {
    let (data, b, t) = host_tokens(seqs);
    let lengths = seqs.iter().map(Vec::len).collect();
    (
        Tensor::from_data(TensorData::new(data, [b, t]), device),
        lengths,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::host::to_host;

    fn dev() -> Device {
        Device::flex()
    }

    /// The vocabulary size of the tests: 3 objectives.
    const V: usize = 21;

    /// Token sequences, the last with constants off the tenths grid (`o1 >= .75 & o2 <= .05 |
    /// o3 >= .99`).
    fn seqs() -> Vec<Vec<u32>> {
        let c = |x: f32| spec_lang::vocab::constant_id(x).unwrap();
        vec![
            vec![3, 1, 4, 1, 5, 9, 2, 6],
            vec![5, 3],
            vec![8, 9, 7, 9, 3, 2, 3, 8, 4, 6, 2, 6],
            vec![0],
            vec![18, 5, c(0.75), 2, 19, 6, c(0.05), 3, 20, 5, c(0.99)],
        ]
    }

    #[test]
    fn shapes() {
        let d = dev();
        let enc = SpecEncoderConfig::new(V).init_seeded(&d, 1);
        assert_eq!(enc.output_dim(), 128);
        let (tok, len) = token_batch(&seqs(), &d);
        assert_eq!(tok.dims(), [5, 12]);
        assert_eq!(len, vec![8, 2, 12, 1, 11]);
        assert_eq!(enc.forward(tok, &len).dims(), [5, 128]);
    }

    #[test]
    fn padding_does_not_change_an_encoding() {
        let d = dev();
        let enc = SpecEncoderConfig::new(V).init_seeded(&d, 2);
        let all = seqs();
        let (tok, len) = token_batch(&all, &d);
        let batch = to_host(enc.forward(tok, &len));
        for (i, s) in all.iter().enumerate() {
            let (tok, len) = token_batch(std::slice::from_ref(s), &d);
            let alone = to_host(enc.forward(tok, &len));
            let row = &batch[i * 128..(i + 1) * 128];
            let diff = alone
                .iter()
                .zip(row)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(diff < 1e-5, "sequence {i}: max diff {diff}");
        }
        // Padding values are ignored, whatever they are (even out of the vocabulary).
        let padded: Vec<i64> = vec![5, 3, 77, -4, 9, 9];
        let tok = Tensor::from_data(TensorData::new(padded, [1, 6]), &d);
        let junk = to_host(enc.forward(tok, &[2]));
        let (tok, len) = token_batch(&[vec![5, 3]], &d);
        let clean = to_host(enc.forward(tok, &len));
        for (a, b) in junk.iter().zip(&clean) {
            assert!((a - b).abs() < 1e-5);
        }
    }

    #[test]
    fn exp_is_within_two_ulp_of_libm() {
        let mut worst = 0.0f64;
        for i in 0..350_000 {
            let x = -87.0 + i as f32 * 0.0005;
            let (got, want) = (f64::from(exp(x)), f64::from(x.exp()));
            worst = worst.max((got - want).abs() / want);
        }
        // 2 ulp of f32 are 2.4e-7 relative at worst.
        assert!(worst < 2.4e-7, "relative error {worst}");
        assert_eq!(exp(0.0), 1.0);
        // Clamped outside [−87, 88]: finite, positive, and σ saturates.
        assert!(exp(1000.0).is_finite() && exp(-1000.0) > 0.0);
        assert_eq!(sig(200.0), 1.0);
        assert!(sig(-200.0) < 1e-37);
    }

    /// A plain reference GRU (PyTorch's equations, one step at a time) on host vectors.
    fn reference_encode(enc: &SpecEncoder, seq: &[u32]) -> Vec<f32> {
        let h = enc.hidden;
        let sig = |x: f32| 1.0 / (1.0 + (-x).exp());
        let mut inputs: Vec<Vec<f32>> = seq
            .iter()
            .map(|&v| {
                // One-hot, or for a constant off the grid the mix of two tenths' one-hots.
                let mut x = vec![0.0; enc.vocab_size];
                for (row, w) in spec_lang::vocab::input_rows(v) {
                    x[row as usize] += w;
                }
                x
            })
            .collect();
        let mut finals = Vec::new();
        for layer in &enc.layers {
            let w_ih = to_host(layer.w_ih.val());
            let b_ih = to_host(layer.b_ih.val());
            let w_hh = to_host(layer.w_hh.val());
            let b_hh = to_host(layer.b_hh.val());
            let f = inputs[0].len();
            let mut outs = vec![vec![0.0f32; 2 * h]; seq.len()];
            finals.clear();
            for dir in 0..2 {
                let wi = &w_ih[dir * f * 3 * h..(dir + 1) * f * 3 * h];
                let wh = &w_hh[dir * h * 3 * h..(dir + 1) * h * 3 * h];
                let bi = &b_ih[dir * 3 * h..(dir + 1) * 3 * h];
                let bh = &b_hh[dir * 3 * h..(dir + 1) * 3 * h];
                let mut state = vec![0.0f32; h];
                let order: Vec<usize> = if dir == 0 {
                    (0..seq.len()).collect()
                } else {
                    (0..seq.len()).rev().collect()
                };
                for &pos in &order {
                    let x = &inputs[pos];
                    let mut gi = bi.to_vec();
                    let mut gh = bh.to_vec();
                    for j in 0..3 * h {
                        for (k, xv) in x.iter().enumerate() {
                            gi[j] += xv * wi[k * 3 * h + j];
                        }
                        for (k, hv) in state.iter().enumerate() {
                            gh[j] += hv * wh[k * 3 * h + j];
                        }
                    }
                    let mut next = vec![0.0; h];
                    for j in 0..h {
                        let r = sig(gi[j] + gh[j]);
                        let z = sig(gi[h + j] + gh[h + j]);
                        let n = (gi[2 * h + j] + r * gh[2 * h + j]).tanh();
                        next[j] = (1.0 - z) * n + z * state[j];
                    }
                    state = next;
                    outs[pos][dir * h..(dir + 1) * h].copy_from_slice(&state);
                }
                finals.push(state);
            }
            inputs = outs;
        }
        finals.concat()
    }

    #[test]
    fn matches_a_reference_gru() {
        let d = dev();
        let enc = SpecEncoderConfig::new(V)
            .with_hidden(8)
            .with_layers(3)
            .init_seeded(&d, 3);
        let all = seqs();
        let (tok, len) = token_batch(&all, &d);
        let got = to_host(enc.forward(tok, &len));
        for (i, s) in all.iter().enumerate() {
            let want = reference_encode(&enc, s);
            for (a, b) in want.iter().zip(&got[i * 16..(i + 1) * 16]) {
                assert!((a - b).abs() < 1e-5, "seq {i}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn backward_through_time_matches_autodiff() {
        let d = dev();
        let ad = d.clone().autodiff();
        let enc = SpecEncoderConfig::new(V)
            .with_hidden(8)
            .with_layers(3)
            .init_seeded(&ad, 5);
        let all = seqs();
        let (tok, len) = token_batch(&all, &ad);
        let g_values = crate::nets::host::ParamInit::new(6).uniform_vec(all.len() * 16, 1.0);
        let g: Tensor<2> = Tensor::from_data(TensorData::new(g_values, [all.len(), 16]), &ad);
        let out = enc.forward(tok.clone(), &len);
        let grads = (out.clone() * g.clone()).sum().backward();
        let (plain_out, tape) = enc.forward_tape(tok, &len);
        let diff = to_host(out.inner())
            .iter()
            .zip(to_host(plain_out))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(diff < 1e-6, "forward differs by {diff}");
        let manual = enc.backward(tape, g.inner(), true);
        let check = |name: &str, auto: Option<Tensor<3>>, man: &Tensor<3>| {
            let auto = to_host(auto.expect("autodiff gradient"));
            let man = to_host(man.clone());
            assert_eq!(auto.len(), man.len(), "{name}");
            let scale = auto.iter().fold(1e-3f32, |m, v| m.max(v.abs()));
            for (a, m) in auto.iter().zip(&man) {
                assert!((a - m).abs() < 1e-4 * scale.max(1.0), "{name}: {a} vs {m}");
            }
        };
        for (l, (layer, g)) in enc.layers.iter().zip(&manual).enumerate() {
            check(&format!("w_ih {l}"), layer.w_ih.val().grad(&grads), &g.w_ih);
            check(&format!("b_ih {l}"), layer.b_ih.val().grad(&grads), &g.b_ih);
            check(&format!("w_hh {l}"), layer.w_hh.val().grad(&grads), &g.w_hh);
            check(&format!("b_hh {l}"), layer.b_hh.val().grad(&grads), &g.b_hh);
        }
    }

    #[test]
    fn host_path_equals_the_tensor_path_and_ignores_padding() {
        let d = dev();
        let enc = SpecEncoderConfig::new(V).init_seeded(&d, 12);
        let all = seqs();
        let (tok, len) = token_batch(&all, &d);
        let burn = to_host(enc.forward(tok.clone(), &len));
        let host = to_host(enc.encode_specs(&all, &d));
        let taped = to_host(enc.forward_tape(tok, &len).0);
        for (i, ((a, b), c)) in burn.iter().zip(&host).zip(&taped).enumerate() {
            assert!((a - b).abs() < 1e-5, "value {i}: {a} vs {b}");
            assert_eq!(b, c, "value {i}");
        }
        // Each sequence alone gives its row of the batch, bit for bit (packing sorts by length).
        for (i, s) in all.iter().enumerate() {
            let alone = to_host(enc.encode_specs(std::slice::from_ref(s), &d));
            assert_eq!(alone, host[i * 128..(i + 1) * 128], "sequence {i}");
        }
        // Junk in the padding (even out of the vocabulary) is never read.
        let padded: Vec<i64> = vec![5, 3, 77, -4, 9, 9];
        let tok = Tensor::from_data(TensorData::new(padded, [1, 6]), &d);
        let junk = to_host(enc.forward_tape(tok, &[2]).0);
        assert_eq!(junk, to_host(enc.encode_specs(&[vec![5, 3]], &d)));
    }

    #[test]
    fn two_threads_give_the_same_bits_as_one() {
        let d = dev();
        let enc = SpecEncoderConfig::new(V).with_hidden(8).init_seeded(&d, 13);
        let all = seqs();
        let g_values = crate::nets::host::ParamInit::new(14).uniform_vec(all.len() * 16, 1.0);
        let g: Tensor<2> = Tensor::from_data(TensorData::new(g_values, [all.len(), 16]), &d);
        let run = |parallel: bool| {
            let (out, tape) = enc.forward_tape_host(&all, parallel, HostValues::backend());
            let grads = enc.backward(tape, g.clone(), parallel);
            let mut v = out;
            for l in grads {
                for t in [l.w_ih, l.b_ih, l.w_hh, l.b_hh] {
                    v.extend(to_host(t));
                }
            }
            v
        };
        assert_eq!(run(false), run(true));
    }

    #[test]
    fn constants_are_read_by_value() {
        // `o1 >= c` for c across [0, 1]: the encoding is continuous in c (the two sides of a
        // tenth meet it), equal to the one-hot encoding on the grid, and distinct in between.
        let d = dev();
        let enc = SpecEncoderConfig::new(V).init_seeded(&d, 15);
        let at = |c: f32| {
            let id = spec_lang::vocab::constant_id(c).unwrap();
            to_host(enc.encode_specs(&[vec![18, 5, id]], &d))
        };
        let dist = |a: &[f32], b: &[f32]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max)
        };
        let (grid, below, above) = (at(0.7), at(0.7 - 1e-4), at(0.7 + 1e-4));
        assert!(dist(&grid, &below) < 1e-3 && dist(&grid, &above) < 1e-3);
        assert!(dist(&grid, &at(0.75)) > 1e-2 && dist(&at(0.8), &at(0.75)) > 1e-2);
        assert!(dist(&at(0.74), &at(0.76)) > 1e-4);
    }

    #[test]
    fn seed_fixes_init() {
        let d = dev();
        let (tok, len) = token_batch(&seqs(), &d);
        let a = SpecEncoderConfig::new(V).init_seeded(&d, 4);
        let b = SpecEncoderConfig::new(V).init_seeded(&d, 4);
        assert_eq!(
            to_host(a.forward(tok.clone(), &len)),
            to_host(b.forward(tok, &len))
        );
    }
}
