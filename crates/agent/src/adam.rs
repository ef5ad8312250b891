//! Adam with the update of each parameter fused into one pass over host memory.
//!
//! Burn's `Adam` computes a step as eleven whole-tensor operations; on Flex five of them
//! (`mul_scalar`) run as allocating scalar loops, and for the baselines' batched networks (25 ×
//! 52 k parameters) they took over half of all training time (measured with `perf`). [`FusedAdam`]
//! implements Burn's [`Optimizer`] trait with the same arithmetic, in the same order and in `f32`,
//! in one loop per parameter: its steps are those of `AdamConfig` bit for bit (tested; but see
//! below on subnormals), and its state
//! is Burn's own [`AdamState`], so optimiser records (and checkpoints) are unchanged. Gradient
//! clipping stays Burn's ([`ModuleOptimizer::with_grad_clipping`]).
//!
//! One deliberate difference: moments that decay below `f32::MIN_POSITIVE` are set to zero. Rows
//! of a one-hot input layer get no gradient while their state is not in a batch, so their moments
//! decay geometrically (×0.9, ×0.999 per step) into subnormal floats, and x86 computes on subnormals
//! some hundred times slower: in long runs most of the optimiser's time went there. A flushed moment
//! differs from Burn's by less than 1.2e-38, so the update it gives differs by less than
//! `lr · 1.2e-38 / ε` (≈ 1e-33 here). Everywhere else the steps are bit for bit Burn's.
//!
//! The price of the host pass is one copy of the parameter, gradient and moments each way; on GPU
//! backends that is a device round trip, so there Burn's `Adam` is the better choice
//! ([`fused_or_burn_adam`] picks by device).

use burn::optim::{
    AdamConfig, AdamState, AdaptiveMomentumState, LearningRate, ModuleOptimizer, Optimizer,
};
use burn::tensor::{Device, Tensor, TensorData};

/// Adam (no weight decay, no AMSGrad) as one fused host loop per parameter; see the module docs.
#[derive(Clone, Debug)]
pub struct FusedAdam {
    /// Decay of the first moment (0.9).
    pub beta_1: f32,
    /// Decay of the second moment (0.999).
    pub beta_2: f32,
    /// ε added to the root of the second moment.
    pub epsilon: f32,
}

use crate::qnet::to_host as host;

/// `x`, or 0 where `x` is subnormal (see the module docs); branch-free, so the loops stay vectorised.
#[inline(always)]
fn flush(x: f32) -> f32 {
    if x.abs() < f32::MIN_POSITIVE { 0.0 } else { x }
}

impl Optimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        let device = tensor.device();
        let dims = tensor.dims();
        let mut p = host(tensor);
        let g = host(grad);
        let (b1, b2) = (self.beta_1, self.beta_2);
        let (f1, f2) = (1.0 - b1, 1.0 - b2);
        // The same expressions as Burn's `AdaptiveMomentum::transform`, element by element.
        let (time, m, v) = match state {
            Some(s) => {
                let mut m = host(s.momentum.moment_1);
                let mut v = host(s.momentum.moment_2);
                for ((mi, vi), &gi) in m.iter_mut().zip(v.iter_mut()).zip(&g) {
                    *mi = flush(*mi * b1 + gi * f1);
                    *vi = flush(*vi * b2 + (gi * gi) * f2);
                }
                (s.momentum.time + 1, m, v)
            }
            None => (
                1,
                g.iter().map(|&gi| flush(gi * f1)).collect::<Vec<f32>>(),
                g.iter()
                    .map(|&gi| flush((gi * gi) * f2))
                    .collect::<Vec<f32>>(),
            ),
        };
        let t = time as i32;
        let bc2 = (1.0 - b2.powi(t)).sqrt();
        let factor = bc2 / (1.0 - b1.powi(t));
        let eps = self.epsilon * bc2;
        let lr = lr as f32;
        for ((pi, &mi), &vi) in p.iter_mut().zip(&m).zip(&v) {
            *pi -= ((mi * factor) / (vi.sqrt() + eps)) * lr;
        }
        let back = |x: Vec<f32>| Tensor::<D>::from_data(TensorData::new(x, dims), &device);
        let momentum = AdaptiveMomentumState::new(time, back(m), back(v));
        (back(p), Some(AdamState::new(momentum)))
    }

    fn to_device<const D: usize>(mut state: Self::State<D>, device: &Device) -> Self::State<D> {
        state.momentum = state.momentum.to_device(device);
        state
    }
}

/// The Adam of the learners (β 0.9 / 0.999): [`FusedAdam`] on CPU backends, Burn's `Adam` on
/// GPU ones; with per-parameter gradient clipping at `clip` (`None`: off).
pub fn fused_or_burn_adam(
    epsilon: f32,
    clip: Option<burn::grad_clipping::GradientClippingConfig>,
    device: &Device,
) -> ModuleOptimizer {
    let optim = if is_cpu(device) {
        ModuleOptimizer::from(FusedAdam {
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon,
        })
    } else {
        return AdamConfig::new()
            .with_epsilon(epsilon)
            .with_grad_clipping(clip)
            .init();
    };
    match clip {
        Some(c) => optim.with_grad_clipping(c.init()),
        None => optim,
    }
}

/// Whether `device` is a CPU backend (Flex or ndarray), by its debug name.
fn is_cpu(device: &Device) -> bool {
    let name = format!("{device:?}").to_lowercase();
    name.contains("flex") || name.contains("ndarray") || name.contains("cpu")
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Module;
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::GradientsParams;

    fn loss_grads(m: &Linear, x: &Tensor<2>) -> GradientsParams {
        let y = m.forward(x.clone());
        let loss = (y.clone() * y).sum();
        GradientsParams::from_grads(loss.backward(), m)
    }

    fn weights(m: &Linear) -> Vec<f32> {
        let mut w = host(m.weight.val().inner());
        if let Some(b) = &m.bias {
            w.extend(host(b.val().inner()));
        }
        w
    }

    #[test]
    fn decayed_moments_flush_to_zero_instead_of_going_subnormal() {
        assert_eq!(flush(f32::MIN_POSITIVE / 2.0), 0.0);
        assert_eq!(flush(-f32::MIN_POSITIVE / 3.0), 0.0);
        assert_eq!(flush(f32::MIN_POSITIVE), f32::MIN_POSITIVE);
        assert_eq!(flush(-1.5), -1.5);
        // One gradient, then none: the first moment decays ×0.9 per step and would pass through
        // the subnormal range after ~830 steps; it must go straight to zero.
        let dev = Device::flex();
        let opt = FusedAdam {
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-8,
        };
        let t = |x: f32| Tensor::<1>::from_data(TensorData::new(vec![x, 1.0], [2]), &dev);
        let (mut p, mut state) = opt.step(1e-3, t(0.5), t(1.0), None);
        for _ in 0..1000 {
            (p, state) = opt.step(1e-3, p, t(0.0), state);
            let m = host(state.clone().unwrap().momentum.moment_1);
            assert!(
                m.iter().all(|&x| x == 0.0 || x.abs() >= f32::MIN_POSITIVE),
                "{m:?}"
            );
        }
        let m = host(state.unwrap().momentum.moment_1);
        assert_eq!(m[0], 0.0, "decayed to zero");
        assert!(host(p).iter().all(|x| x.is_finite()));
    }

    #[test]
    fn steps_are_bit_for_bit_burns_adam_with_clipping_and_survive_a_record_round_trip() {
        let dev = Device::flex().autodiff();
        assert!(is_cpu(&dev));
        let m0 = LinearConfig::new(7, 5).init(&dev);
        let x = Tensor::<2>::random([9, 7], burn::tensor::Distribution::Default, &dev);
        let clip = || Some(burn::grad_clipping::GradientClippingConfig::Norm(0.5));
        let mut burn_adam = AdamConfig::new()
            .with_epsilon(1e-8)
            .with_grad_clipping(clip())
            .init();
        let mut fused = fused_or_burn_adam(1e-8, clip(), &dev);
        let (mut a, mut b) = (m0.clone(), m0);
        for step in 0..6 {
            let lr = 1e-2 / (1.0 + step as f64);
            let ga = loss_grads(&a, &x);
            let gb = loss_grads(&b, &x);
            a = burn_adam.step(lr, a, ga);
            b = fused.step(lr, b, gb);
            assert_eq!(weights(&a), weights(&b), "step {step}");
            if step == 2 {
                // The fused optimiser's records are Burn's: a round trip changes nothing.
                let bytes = fused.to_record().into_bytes().unwrap();
                let record = burn::optim::OptimizerRecord::from_bytes(bytes).unwrap();
                fused = fused_or_burn_adam(1e-8, clip(), &dev).load_record(record);
            }
        }
        assert_ne!(weights(&a), weights(&LinearConfig::new(7, 5).init(&dev)));
        let _ = a.num_params();
    }
}
