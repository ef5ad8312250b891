//! The spec encoder: stacked bidirectional GRU layers (3 × hidden 64 by default) over the one-hot
//! tokens of a spec; the encoding is the final hidden state of the last layer in each direction
//! (`[forward state at len−1, backward state at position 0]`, `2·hidden` values).
//!
//! Built for speed on small batches (Burn's `BiGru` pays its per-step overhead three times per
//! step and direction) and for exact padding:
//! - one input projection per layer for the whole sequence and both directions (a batched
//!   `[2, T·B, F] × [2, F, 3H]` matmul; for the first layer a row gather of the input matrix,
//!   which *is* one-hot·W);
//! - the three gates of both directions fused in one batched `[2, B, H] × [2, H, 3H]` matmul per
//!   step, with PyTorch/cuDNN's reset-after formulation
//!   `r, z = σ(W_i{r,z} x + b_i{r,z} + W_h{r,z} h + b_h{r,z})`, `n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))`,
//!   `h' = (1 − z) ⊙ n + z ⊙ h`, gate order `r, z, n` as in PyTorch;
//! - the backward direction runs over each sequence reversed *within its own length*, and the
//!   final states are read at `len − 1`, so padding never changes an encoding;
//! - for training, [`SpecEncoder::forward_tape`] runs without autodiff and records the gates,
//!   and [`SpecEncoder::backward`] is a hand-written backward pass through time (checked
//!   against Burn's autodiff in the tests): the autodiff graph of the recurrence (~18 nodes per
//!   step) cost ~13 ms per update, the hand-written pass ~4.5 ms;
//! - `σ` and `tanh` are computed from `exp` (Flex's native `sigmoid`/`tanh` are 2–3× slower).

use burn::config::Config;
use burn::module::{Module, Param};
use burn::tensor::{Device, IndexingUpdateOp, Int, Tensor, TensorData};

use crate::qnet::ParamInit;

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
    b: usize,
    t: usize,
    /// `[T·2·B]` flat `[B, T]` token positions, ordered `(t, d, b)`: `b·T + t` for the forward
    /// direction, `b·T + rev_b(t)` for the backward one.
    token_pos: Vec<i64>,
    /// `[2·T·B·2]` rows of the stacked layer output `[T·2·B, H]` that form the next layer's
    /// input `[2, T·B, 2H]` (direction frame, step, batch, part: forward output, backward output).
    next_input: Vec<i64>,
    /// `[B·2]` rows of the stacked output holding the final states (batch, direction).
    finals: Vec<i64>,
}

impl BatchIndex {
    fn new(b: usize, t: usize, lengths: &[usize]) -> Self {
        let len = |bi: usize| lengths.get(bi).copied().unwrap_or(t).clamp(1, t.max(1));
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
            b,
            t,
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

/// What the recurrence of one layer recorded for the backward pass (all `[T, 2, B, ·]`).
struct LayerTape {
    /// The layer input `[2, T·B, 2H]` (layers ≥ 1).
    x: Option<Tensor<3>>,
    /// Reset gates `[T, 2, B, H]`.
    r: Tensor<4>,
    /// Update gates `[T, 2, B, H]`.
    z: Tensor<4>,
    /// Candidate states `[T, 2, B, H]`.
    n: Tensor<4>,
    /// `W_hn·h + b_hn` `[T, 2, B, H]`.
    ghn: Tensor<4>,
    /// Output states `[T, 2, B, H]`.
    out: Tensor<4>,
}

/// The forward pass of [`SpecEncoder::forward_tape`], kept for [`SpecEncoder::backward`].
pub struct EncoderTape {
    idx: BatchIndex,
    tok: Tensor<1, Int>,
    layers: Vec<LayerTape>,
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

impl SpecEncoder {
    /// Size of an encoding (`2·hidden`).
    pub fn output_dim(&self) -> usize {
        2 * self.hidden
    }

    /// Encodes a padded batch of token sequences (differentiable when the module is on an
    /// autodiff device).
    ///
    /// # Shapes
    /// `tokens: [B, T]` Int ids (values at positions `≥ lengths[b]` are padding and may be
    /// anything); `lengths: [B]` (each clamped to `1..=T`) → `[B, 2·hidden]`.
    pub fn forward(&self, tokens: Tensor<2, Int>, lengths: &[usize]) -> Tensor<2> {
        self.run(tokens, lengths, false, false).0
    }

    /// Encodes like [`Self::forward`] but without autodiff (on the parameters' plain values),
    /// recording what [`Self::backward`] needs. This is how the learner trains the encoder: a
    /// hand-written backward pass through time costs far fewer (and fused) operations than
    /// the autodiff graph of the recurrence.
    pub fn forward_tape(
        &self,
        tokens: Tensor<2, Int>,
        lengths: &[usize],
    ) -> (Tensor<2>, EncoderTape) {
        let (enc, tape) = self.run(tokens.inner(), lengths, true, true);
        (enc, tape.expect("tape recorded"))
    }

    fn run(
        &self,
        tokens: Tensor<2, Int>,
        lengths: &[usize],
        plain: bool,
        record: bool,
    ) -> (Tensor<2>, Option<EncoderTape>) {
        let device = tokens.device();
        let [b, t] = tokens.dims();
        let h = self.hidden;
        let v = self.vocab_size;
        let idx = BatchIndex::new(b, t, lengths);
        let tb = t * b;
        let val = |p: &Param<Tensor<3>>| if plain { p.val().inner() } else { p.val() };

        // Layer-0 token rows of the stacked input matrix [2V, 3H], ordered (t, d, b).
        let tok = tokens
            .reshape([b * t])
            .select(0, int_tensor(&idx.token_pos, &device))
            .clamp(0, v.saturating_sub(1) as i64)
            .reshape([t, 2, b]);
        let offset: Tensor<3, Int> =
            Tensor::from_data(TensorData::new(vec![0i64, v as i64], [1, 2, 1]), &device);
        let tok = (tok + offset).reshape([2 * tb]);

        let mut tapes = Vec::new();
        let mut out: Option<Tensor<2>> = None; // stacked outputs [T·2·B, H]
        for (l, layer) in self.layers.iter().enumerate() {
            let b_ih = val(&layer.b_ih).unsqueeze_dim::<4>(0); // [1, 2, 1, 3H]
            let (gi, x) = if l == 0 {
                let w = val(&layer.w_ih).reshape([2 * v, 3 * h]);
                let gi = w.select(0, tok.clone()).reshape([t, 2, b, 3 * h]) + b_ih;
                (gi, None)
            } else {
                let prev = out.take().expect("previous layer output");
                let x = prev
                    .select(0, int_tensor(&idx.next_input, &device))
                    .reshape([2, tb, 2 * h]);
                let gi = x
                    .clone()
                    .matmul(val(&layer.w_ih))
                    .reshape([2, t, b, 3 * h])
                    .swap_dims(0, 1)
                    + b_ih;
                (gi, record.then_some(x))
            };
            let w_hh = val(&layer.w_hh);
            let b_hh = val(&layer.b_hh);
            let mut state: Tensor<3> = Tensor::zeros([2, b, h], &device);
            let mut hs = Vec::with_capacity(t);
            let (mut rs, mut zs, mut ns, mut ghns) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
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
                let n = tanh(gi_t.slice([0..2, 0..b, 2 * h..3 * h]) + r.clone() * ghn.clone());
                state = n.clone() + z.clone() * (state - n.clone());
                hs.push(state.clone());
                if record {
                    rs.push(r);
                    zs.push(z);
                    ns.push(n);
                    ghns.push(ghn);
                }
            }
            let stacked = Tensor::stack::<4>(hs, 0); // [T, 2, B, H]
            out = Some(stacked.clone().reshape([2 * tb, h]));
            if record {
                tapes.push(LayerTape {
                    x,
                    r: Tensor::stack(rs, 0),
                    z: Tensor::stack(zs, 0),
                    n: Tensor::stack(ns, 0),
                    ghn: Tensor::stack(ghns, 0),
                    out: stacked,
                });
            }
        }
        let enc = out
            .expect("at least one layer")
            .select(0, int_tensor(&idx.finals, &device))
            .reshape([b, 2 * h]);
        let tape = record.then(|| EncoderTape {
            idx,
            tok,
            layers: tapes,
        });
        (enc, tape)
    }

    /// Backward pass through time: the gradients of every layer's parameters, given the
    /// gradient `d_enc: [B, 2·hidden]` of the loss with respect to the encodings returned by
    /// [`Self::forward_tape`] (plain tensors, no autodiff). With `parallel`, the two directions
    /// of each layer run on two threads.
    pub fn backward(&self, tape: EncoderTape, d_enc: Tensor<2>, parallel: bool) -> Vec<LayerGrads> {
        let device = d_enc.device();
        let d_enc = d_enc.inner();
        let EncoderTape { idx, tok, layers } = tape;
        let (b, t, h, v) = (idx.b, idx.t, self.hidden, self.vocab_size);
        let rows = 2 * t * b;
        // Gradient w.r.t. the stacked outputs of the current layer, [T·2·B, H].
        let mut d_out: Tensor<2> = Tensor::zeros([rows, h], &device).select_assign(
            0,
            int_tensor(&idx.finals, &device),
            d_enc.reshape([2 * b, h]),
            IndexingUpdateOp::Add,
        );
        let mut grads = Vec::with_capacity(layers.len());
        for (l, (layer, tp)) in self.layers.iter().zip(layers).enumerate().rev() {
            let d_out4 = d_out.clone().reshape([t, 2, b, h]);
            let w_hh = layer.w_hh.val().inner();
            let w_ih = layer.w_ih.val().inner();
            let run = |d: usize| {
                let dir = |x: &Tensor<4>| {
                    let [_, _, _, w] = x.dims();
                    x.clone().slice([0..t, d..d + 1]).reshape([t, b, w])
                };
                let w_hh_d = w_hh.clone().slice(d..d + 1).reshape([h, 3 * h]);
                let w_ih_d = if l == 0 {
                    None
                } else {
                    Some(w_ih.clone().slice(d..d + 1).reshape([2 * h, 3 * h]))
                };
                let x_d =
                    tp.x.as_ref()
                        .map(|x| x.clone().slice(d..d + 1).reshape([t * b, 2 * h]));
                backward_direction(
                    BackwardInputs {
                        r: dir(&tp.r),
                        z: dir(&tp.z),
                        n: dir(&tp.n),
                        ghn: dir(&tp.ghn),
                        out: dir(&tp.out),
                        d_out: dir(&d_out4),
                        w_hh: w_hh_d,
                        w_ih: w_ih_d,
                        x: x_d,
                    },
                    &device,
                )
            };
            let (g0, g1) = if !parallel {
                (run(0), run(1))
            } else {
                std::thread::scope(|scope| {
                    let other = scope.spawn(|| run(1));
                    let g0 = run(0);
                    (g0, other.join().expect("encoder backward thread"))
                })
            };
            let pair = |a: Tensor<2>, c: Tensor<2>| {
                let [r, w] = a.dims();
                Tensor::stack::<3>(vec![a, c], 0).reshape([2, r, w])
            };
            let w_ih_g = if l == 0 {
                // dgi rows in (t, d, b) order, as the layer-0 token indices.
                let dgi = Tensor::stack::<4>(
                    vec![g0.dgi.reshape([t, b, 3 * h]), g1.dgi.reshape([t, b, 3 * h])],
                    1,
                )
                .reshape([rows, 3 * h]);
                Tensor::<2>::zeros([2 * v, 3 * h], &device)
                    .select_assign(0, tok.clone(), dgi, IndexingUpdateOp::Add)
                    .reshape([2, v, 3 * h])
            } else {
                let dx = Tensor::cat(
                    vec![
                        g0.dx.expect("dx").reshape([2 * t * b, h]),
                        g1.dx.expect("dx").reshape([2 * t * b, h]),
                    ],
                    0,
                );
                d_out = Tensor::zeros([rows, h], &device).select_assign(
                    0,
                    int_tensor(&idx.next_input, &device),
                    dx,
                    IndexingUpdateOp::Add,
                );
                pair(g0.w_ih.expect("w_ih"), g1.w_ih.expect("w_ih"))
            };
            grads.push(LayerGrads {
                w_ih: w_ih_g,
                b_ih: pair(g0.b_ih, g1.b_ih),
                w_hh: pair(g0.w_hh, g1.w_hh),
                b_hh: pair(g0.b_hh, g1.b_hh),
            });
        }
        grads.reverse();
        grads
    }
}

/// One direction of one layer's tape (`[T, B, ·]`) and weights, for [`backward_direction`].
struct BackwardInputs {
    r: Tensor<3>,
    z: Tensor<3>,
    n: Tensor<3>,
    ghn: Tensor<3>,
    out: Tensor<3>,
    d_out: Tensor<3>,
    /// `[H, 3H]`.
    w_hh: Tensor<2>,
    /// `[F, 3H]` (layers ≥ 1).
    w_ih: Option<Tensor<2>>,
    /// The layer input `[T·B, F]` (layers ≥ 1).
    x: Option<Tensor<2>>,
}

/// Gradients of one direction of one layer.
struct DirectionGrads {
    /// `[T·B, 3H]`, rows `(t, b)`.
    dgi: Tensor<2>,
    b_ih: Tensor<2>,
    b_hh: Tensor<2>,
    w_hh: Tensor<2>,
    w_ih: Option<Tensor<2>>,
    /// `[T·B, F]`.
    dx: Option<Tensor<2>>,
}

/// Backward through time of one direction (reset-after GRU, see the module docs):
/// with `h' = n + z ⊙ (h − n)`, `n = tanh(a_n)`, `a_n = gi_n + r ⊙ ghn`, `r, z = σ(a_{r,z})`:
/// `∂a_n = ∂h'(1 − z)(1 − n²)`, `∂a_z = ∂h'(h − n) z(1 − z)`, `∂a_r = ∂a_n · ghn · r(1 − r)`,
/// `∂ghn = ∂a_n ⊙ r`, `∂h = ∂h' ⊙ z + [∂a_r, ∂a_z, ∂ghn]·W_hhᵀ`.
fn backward_direction(inp: BackwardInputs, device: &Device) -> DirectionGrads {
    let [t, b, h] = inp.n.dims();
    let zero: Tensor<3> = Tensor::zeros([1, b, h], device);
    let h_prev = if t > 1 {
        Tensor::cat(vec![zero, inp.out.slice(0..t - 1)], 0)
    } else {
        zero
    };
    // Step-independent factors, for all steps at once.
    let omz = inp.z.clone().neg().add_scalar(1.0);
    let da_n_f = omz.clone() * (inp.n.clone() * inp.n.clone()).neg().add_scalar(1.0);
    let da_z_f = (h_prev.clone() - inp.n) * inp.z.clone() * omz;
    let da_r_f = inp.ghn * inp.r.clone() * inp.r.clone().neg().add_scalar(1.0);
    // A contiguous W_hhᵀ [3H, H]: Flex's matmul is ~2.5× faster on it than on a transposed view,
    // and a host round trip is its cheapest copy (a strided elementwise copy is much slower).
    let w_hh_t: Tensor<2> = Tensor::from_data(inp.w_hh.transpose().into_data(), device);
    let step = |x: &Tensor<3>, ti: usize| x.clone().slice(ti..ti + 1).reshape([b, h]);
    let mut dh: Tensor<2> = Tensor::zeros([b, h], device);
    let mut dghs = Vec::with_capacity(t);
    let mut dans = Vec::with_capacity(t);
    for ti in (0..t).rev() {
        dh = dh + step(&inp.d_out, ti);
        let da_n = dh.clone() * step(&da_n_f, ti);
        let da_z = dh.clone() * step(&da_z_f, ti);
        let da_r = da_n.clone() * step(&da_r_f, ti);
        let dghn = da_n.clone() * step(&inp.r, ti);
        let dgh = Tensor::cat(vec![da_r.clone(), da_z.clone(), dghn], 1); // [B, 3H]
        dans.push(Tensor::cat(vec![da_r, da_z, da_n], 1)); // ∂gi, [B, 3H]
        dh = dh * step(&inp.z, ti) + dgh.clone().matmul(w_hh_t.clone());
        dghs.push(dgh);
    }
    dghs.reverse();
    dans.reverse();
    let dgh = Tensor::cat(dghs, 0); // [T·B, 3H]
    let dgi = Tensor::cat(dans, 0); // [T·B, 3H]
    let b_hh = dgh.clone().sum_dim(0);
    let b_ih = dgi.clone().sum_dim(0);
    let w_hh = h_prev.reshape([t * b, h]).transpose().matmul(dgh);
    let (w_ih, dx) = match (inp.x, inp.w_ih) {
        (Some(x), Some(w)) => {
            let dx = dgi.clone().matmul(w.transpose());
            (Some(x.transpose().matmul(dgi.clone())), Some(dx))
        }
        _ => (None, None),
    };
    DirectionGrads {
        dgi,
        b_ih,
        b_hh,
        w_hh,
        w_ih,
        dx,
    }
}

/// Pads token sequences into one `[B, T]` Int tensor (`T` = the longest, at least 1; padding
/// value 0) and returns it with the lengths.
pub fn token_batch(seqs: &[Vec<u32>], device: &Device) -> (Tensor<2, Int>, Vec<usize>) {
    let b = seqs.len();
    let t = seqs.iter().map(Vec::len).max().unwrap_or(0).max(1);
    let mut data = vec![0i64; b * t];
    for (bi, s) in seqs.iter().enumerate() {
        for (ti, &v) in s.iter().enumerate() {
            data[bi * t + ti] = i64::from(v);
        }
    }
    let lengths = seqs.iter().map(Vec::len).collect();
    (
        Tensor::from_data(TensorData::new(data, [b, t]), device),
        lengths,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qnet::to_host;

    fn dev() -> Device {
        Device::flex()
    }

    fn seqs() -> Vec<Vec<u32>> {
        vec![
            vec![3, 1, 4, 1, 5, 9, 2, 6],
            vec![5, 3],
            vec![8, 9, 7, 9, 3, 2, 3, 8, 4, 6, 2, 6],
            vec![0],
        ]
    }

    #[test]
    fn shapes() {
        let d = dev();
        let enc = SpecEncoderConfig::new(10).init_seeded(&d, 1);
        assert_eq!(enc.output_dim(), 128);
        let (tok, len) = token_batch(&seqs(), &d);
        assert_eq!(tok.dims(), [4, 12]);
        assert_eq!(len, vec![8, 2, 12, 1]);
        assert_eq!(enc.forward(tok, &len).dims(), [4, 128]);
    }

    #[test]
    fn padding_does_not_change_an_encoding() {
        let d = dev();
        let enc = SpecEncoderConfig::new(10).init_seeded(&d, 2);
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

    /// A plain reference GRU (PyTorch's equations, one step at a time) on host vectors.
    fn reference_encode(enc: &SpecEncoder, seq: &[u32]) -> Vec<f32> {
        let h = enc.hidden;
        let sig = |x: f32| 1.0 / (1.0 + (-x).exp());
        let mut inputs: Vec<Vec<f32>> = seq
            .iter()
            .map(|&v| {
                let mut x = vec![0.0; enc.vocab_size];
                x[v as usize] = 1.0;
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
        let enc = SpecEncoderConfig::new(10)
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
        let enc = SpecEncoderConfig::new(10)
            .with_hidden(8)
            .with_layers(3)
            .init_seeded(&ad, 5);
        let all = seqs();
        let (tok, len) = token_batch(&all, &ad);
        let g_values = crate::qnet::ParamInit::new(6).uniform_vec(all.len() * 16, 1.0);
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
    fn seed_fixes_init() {
        let d = dev();
        let (tok, len) = token_batch(&seqs(), &d);
        let a = SpecEncoderConfig::new(10).init_seeded(&d, 4);
        let b = SpecEncoderConfig::new(10).init_seeded(&d, 4);
        assert_eq!(
            to_host(a.forward(tok.clone(), &len)),
            to_host(b.forward(tok, &len))
        );
    }
}
