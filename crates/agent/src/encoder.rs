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
//!   final states are read at `len − 1`, so padding never changes an encoding.

use burn::config::Config;
use burn::module::{Module, Param};
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Int, Tensor, TensorData};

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

/// Host-side index tables of one padded batch (rows ordered `t·B + b` within a direction).
struct BatchIndex {
    b: usize,
    t: usize,
    /// `[2·T·B]` flat `[B, T]` token positions: forward frame (`b·T + t`), then backward frame
    /// (`b·T + rev_b(t)`).
    token_pos: Vec<i64>,
    /// `[2·T·B·2]` rows of the stacked layer output `[2·T·B, H]` that form the next layer's input
    /// (frame, row, part: forward output, backward output).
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
        let tb = t * b;
        let mut token_pos = Vec::with_capacity(2 * tb);
        for frame in 0..2 {
            for ti in 0..t {
                for bi in 0..b {
                    let src = if frame == 0 { ti } else { rev(bi, ti) };
                    token_pos.push((bi * t + src) as i64);
                }
            }
        }
        let mut next_input = Vec::with_capacity(4 * tb);
        for frame in 0..2 {
            for ti in 0..t {
                for bi in 0..b {
                    let (fwd_t, bwd_t) = if frame == 0 {
                        (ti, rev(bi, ti))
                    } else {
                        (rev(bi, ti), ti)
                    };
                    next_input.push((fwd_t * b + bi) as i64);
                    next_input.push((tb + bwd_t * b + bi) as i64);
                }
            }
        }
        let mut finals = Vec::with_capacity(2 * b);
        for bi in 0..b {
            let last = len(bi) - 1;
            finals.push((last * b + bi) as i64);
            finals.push((tb + last * b + bi) as i64);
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

fn int_tensor(values: Vec<i64>, device: &Device) -> Tensor<1, Int> {
    let n = values.len();
    Tensor::from_data(TensorData::new(values, [n]), device)
}

impl SpecEncoder {
    /// Size of an encoding (`2·hidden`).
    pub fn output_dim(&self) -> usize {
        2 * self.hidden
    }

    /// Encodes a padded batch of token sequences.
    ///
    /// # Shapes
    /// `tokens: [B, T]` Int ids (values at positions `≥ lengths[b]` are padding and may be
    /// anything); `lengths: [B]` (each clamped to `1..=T`) → `[B, 2·hidden]`.
    pub fn forward(&self, tokens: Tensor<2, Int>, lengths: &[usize]) -> Tensor<2> {
        let device = tokens.device();
        let [b, t] = tokens.dims();
        let h = self.hidden;
        let idx = BatchIndex::new(b, t, lengths);
        let tb = t * b;

        // Layer-0 input projection: gather rows of W (one-hot·W) for both frames at once.
        let tok = tokens
            .reshape([b * t])
            .select(0, int_tensor(idx.token_pos.clone(), &device))
            .clamp(0, self.vocab_size.saturating_sub(1) as i64)
            .reshape([2, tb]);
        let offset: Tensor<2, Int> =
            Tensor::from_data(TensorData::new(vec![0i64, self.vocab_size as i64], [2, 1]), &device);
        let tok = (tok + offset).reshape([2 * tb]);

        let mut out: Option<Tensor<2>> = None; // stacked outputs [2·T·B, H]
        for (l, layer) in self.layers.iter().enumerate() {
            let gi = if l == 0 {
                let w = layer.w_ih.val().reshape([2 * self.vocab_size, 3 * h]);
                w.select(0, tok.clone()).reshape([2, tb, 3 * h]) + layer.b_ih.val()
            } else {
                let prev = out.take().expect("previous layer output");
                let x = prev
                    .select(0, int_tensor(idx.next_input.clone(), &device))
                    .reshape([2, tb, 2 * h]);
                x.matmul(layer.w_ih.val()) + layer.b_ih.val()
            };
            out = Some(self.run_layer(layer, gi, &idx, &device));
        }
        let out = out.expect("at least one layer");
        out.select(0, int_tensor(idx.finals, &device))
            .reshape([b, 2 * h])
    }

    /// Runs the recurrence of one layer (both directions at once) over the precomputed input
    /// projections `gi: [2, T·B, 3H]`; returns the stacked states `[2·T·B, H]`.
    fn run_layer(
        &self,
        layer: &BiGruLayer,
        gi: Tensor<3>,
        idx: &BatchIndex,
        device: &Device,
    ) -> Tensor<2> {
        let (b, t, h) = (idx.b, idx.t, self.hidden);
        let gi = gi.reshape([2, t, b, 3 * h]);
        let w_hh = layer.w_hh.val();
        let b_hh = layer.b_hh.val();
        let mut state: Tensor<3> = Tensor::zeros([2, b, h], device);
        let mut outs = Vec::with_capacity(t);
        for ti in 0..t {
            let gi_t = gi
                .clone()
                .slice([0..2, ti..ti + 1, 0..b, 0..3 * h])
                .reshape([2, b, 3 * h]);
            let gh = state.clone().matmul(w_hh.clone()) + b_hh.clone();
            let rz = sigmoid(
                gi_t.clone().slice([0..2, 0..b, 0..2 * h]) + gh.clone().slice([0..2, 0..b, 0..2 * h]),
            );
            let r = rz.clone().slice([0..2, 0..b, 0..h]);
            let z = rz.slice([0..2, 0..b, h..2 * h]);
            let n = (gi_t.slice([0..2, 0..b, 2 * h..3 * h]) + r * gh.slice([0..2, 0..b, 2 * h..3 * h]))
                .tanh();
            state = n.clone() + z * (state - n);
            outs.push(state.clone());
        }
        Tensor::stack::<4>(outs, 1).reshape([2 * t * b, h])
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
