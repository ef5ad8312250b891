//! Adam with the update of each parameter fused into one pass over host memory.
//!
//! [`HostAdam`] is the learners' optimiser: the learning step's gradients are host vectors (the
//! backward passes are hand-written, see [`crate::learn::update`]), so it keeps Adam's moments on the host
//! too and, per parameter, clips the gradient by its L2 norm and updates both moments and the
//! value in one pass. It keeps the values, so the next step (and the learner's online passes,
//! through [`crate::nets::host::HostValues`]) need not read them back from the backend, and writes them
//! into a module only when asked ([`HostAdam::write_values`]: when the model is read). Nothing
//! else crosses between the host and the backend: Burn's `ModuleOptimizer` on these gradients copied each parameter, its
//! gradient and both moments out and back every step and ran the clipping as whole-tensor
//! operations, which for the baselines' batched networks (25 × 52 k parameters) took about a
//! third of training time (measured with `perf`).
//!
//! The arithmetic is Burn's `Adam` (β 0.9 / 0.999, no weight decay, no AMSGrad), in the same order
//! and in `f32`, and its checkpoints are Burn's optimiser records ([`HostAdam::to_bytes`] writes
//! an `OptimizerRecord` of `AdamState`s, [`HostAdam::from_bytes`] reads one, so checkpoints
//! written before this optimiser load). Two deliberate differences:
//! - The clipping norm sums the squares in another order than Burn's, so a clipped gradient can
//!   differ from Burn's in its last bits.
//! - Moments that decay below `f32::MIN_POSITIVE` are set to zero. Rows of a one-hot input layer
//!   get no gradient while their state is not in a batch, so their moments decay geometrically
//!   (×0.9, ×0.999 per step) into subnormal floats, and x86 computes on subnormals some hundred
//!   times slower: in long runs most of the optimiser's time went there. A flushed moment differs
//!   from Burn's by less than 1.2e-38, so the update it gives differs by less than
//!   `lr · 1.2e-38 / ε` (≈ 1e-33 here).
//!
//! [`FusedAdam`] holds the arithmetic of one parameter's step; records are exchanged with Burn
//! through a Burn optimiser that only hands states in and out (`Exchange`).

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::{
    AdamState, AdaptiveMomentumState, GradientsParams, LearningRate, ModuleOptimizer, Optimizer,
};
use burn::store::RecordError;
use burn::tensor::{Bytes, Device, Tensor, TensorData};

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

use crate::nets::host::{HostGrads, HostParam, HostValues, to_host as host};
use crate::nets::simd::widened;

/// `x`, or 0 where `x` is subnormal (see the module docs); branch-free, so the loops stay vectorised.
#[inline(always)]
fn flush(x: f32) -> f32 {
    if x.abs() < f32::MIN_POSITIVE { 0.0 } else { x }
}

/// Adam's state of one parameter: the step count and both moments.
#[derive(Clone, Debug, PartialEq)]
struct Moments {
    time: usize,
    m: Vec<f32>,
    v: Vec<f32>,
}

impl FusedAdam {
    /// One step of the values `p` along the gradient `g`, from the moments `state` (`None`: the
    /// first step); returns the new moments. The expressions of Burn's
    /// `AdaptiveMomentum::transform` and `Adam::step`, element by element.
    fn step_host(&self, lr: f32, p: &mut [f32], g: &[f32], state: Option<Moments>) -> Moments {
        fused_step(self, lr, p, g, state)
    }

    #[inline(always)]
    fn step_host_inline(
        &self,
        lr: f32,
        p: &mut [f32],
        g: &[f32],
        state: Option<Moments>,
    ) -> Moments {
        let (b1, b2) = (self.beta_1, self.beta_2);
        let (f1, f2) = (1.0 - b1, 1.0 - b2);
        let (time, mut m, mut v) = match state {
            Some(Moments { time, m, v }) => (time + 1, m, v),
            None => (1, vec![0.0; g.len()], vec![0.0; g.len()]),
        };
        let t = time as i32;
        let bc2 = (1.0 - b2.powi(t)).sqrt();
        let factor = bc2 / (1.0 - b1.powi(t));
        let eps = self.epsilon * bc2;
        // One pass over values, moments and gradient. At the first step Burn's moments are
        // `g·(1 − β)`, which is what `0·β + g·(1 − β)` gives, bit for bit.
        for (((pi, mi), vi), &gi) in p.iter_mut().zip(m.iter_mut()).zip(v.iter_mut()).zip(g) {
            let mn = flush(*mi * b1 + gi * f1);
            let vn = flush(*vi * b2 + (gi * gi) * f2);
            *mi = mn;
            *vi = vn;
            *pi -= ((mn * factor) / (vn.sqrt() + eps)) * lr;
        }
        Moments { time, m, v }
    }
}

fn moments_of<const D: usize>(state: AdamState<D>) -> Moments {
    Moments {
        time: state.momentum.time,
        m: host(state.momentum.moment_1),
        v: host(state.momentum.moment_2),
    }
}

fn state_of<const D: usize>(mo: Moments, dims: [usize; D], device: &Device) -> AdamState<D> {
    let back = |x: Vec<f32>| Tensor::<D>::from_data(TensorData::new(x, dims), device);
    AdamState::new(AdaptiveMomentumState::new(mo.time, back(mo.m), back(mo.v)))
}

// ---------------------------------------------------------------------------------------------
// The learners' optimiser

/// Adam on the host with per-parameter gradient-norm clipping; see the module docs.
#[derive(Clone, Debug)]
pub struct HostAdam {
    adam: FusedAdam,
    /// Maximum L2 norm of each parameter's gradient (`None`: no clipping).
    clip: Option<f32>,
    states: HashMap<ParamId, Moments>,
    /// Each parameter's current value: given by the last step, or read by
    /// [`HostAdam::read_values`] before the first, so that neither the steps nor the host passes
    /// read it from the backend (valid because a learner's online model changes only by this
    /// optimiser's steps; states loaded by [`HostAdam::from_bytes`] start without values).
    values: HashMap<ParamId, HostParam>,
}

widened! {
    /// `g` scaled so that its L2 norm is at most `max_norm` (Burn's `GradientClipping::Norm`; the
    /// squares are summed in eight `f32` lanes, then in `f64`).
    fn clip_norm<'a>(g: &'a mut [f32], max_norm: f32) -> () = clip_norm_inline;
}

widened! {
    /// [`FusedAdam::step_host`], dispatched to the CPU's widest SIMD.
    fn fused_step<'a>(adam: &'a FusedAdam, lr: f32, p: &'a mut [f32], g: &'a [f32], state: Option<Moments>) -> Moments = FusedAdam::step_host_inline;
}

/// The body of [`clip_norm`] (inlined into its SIMD-dispatched copies).
#[inline(always)]
fn clip_norm_inline(g: &mut [f32], max_norm: f32) {
    let mut lanes = [0.0f32; 8];
    let chunks = g.chunks_exact(8);
    let tail: f64 = chunks.remainder().iter().map(|&x| f64::from(x * x)).sum();
    for c in chunks {
        for (l, &x) in lanes.iter_mut().zip(c) {
            *l += x * x;
        }
    }
    let sum = lanes.iter().map(|&l| f64::from(l)).sum::<f64>() + tail;
    let norm = sum.sqrt() as f32;
    let coef = (max_norm / (norm + f32::MIN_POSITIVE)).min(1.0);
    if coef < 1.0 {
        for x in g.iter_mut() {
            *x *= coef;
        }
    }
}

impl HostAdam {
    /// Adam with β 0.9 / 0.999 and `epsilon`; `clip` is the maximum gradient norm per parameter
    /// (`None` or `≤ 0`: off).
    pub fn new(epsilon: f32, clip: Option<f32>) -> Self {
        Self {
            adam: FusedAdam {
                beta_1: 0.9,
                beta_2: 0.999,
                epsilon,
            },
            clip: clip.filter(|&c| c > 0.0),
            states: HashMap::new(),
            values: HashMap::new(),
        }
    }

    /// One step at learning rate `lr`: every parameter of `module` with a gradient in `grads`
    /// moves; the others are left as they are. `module` is the one the previous step returned
    /// (each parameter's value is taken from that step, not read back).
    pub fn step<M: Module>(&mut self, lr: f64, module: M, grads: HostGrads) -> M {
        self.step_values(lr, &module, grads);
        self.write_values(module)
    }

    /// [`Self::step`] on the host only: the new values stay here (read by the host passes
    /// through [`crate::nets::host::HostValues`]) and reach a module's tensors only at
    /// [`Self::write_values`], so a learner whose model is not read between steps copies no
    /// parameter into the backend. `module` gives the parameters' ids and, at their first step
    /// here, their values.
    pub fn step_values<M: Module>(&mut self, lr: f64, module: &M, grads: HostGrads) {
        module.visit(&mut Stepper {
            adam: self,
            grads,
            lr: lr as f32,
        });
    }

    /// Takes the current values of `module`'s parameters that it holds no value of yet, so that
    /// host passes read every parameter from here (a learner's acting before its first step).
    pub fn read_values<M: Module>(&mut self, module: &M) {
        struct Reader<'a>(&'a mut HashMap<ParamId, Arc<Vec<f32>>>);
        impl ModuleVisitor for Reader<'_> {
            fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
                self.0
                    .entry(param.id)
                    .or_insert_with(|| Arc::new(host(param.val().inner())));
            }
        }
        module.visit(&mut Reader(&mut self.values));
    }

    /// `module` with every parameter this optimiser holds a value of set to that value
    /// (autodiff tensors stay autodiff tensors).
    pub fn write_values<M: Module>(&self, module: M) -> M {
        module.map(&mut Writer {
            values: &self.values,
        })
    }

    /// Where the host passes read the values this optimiser holds (the others from the backend).
    pub fn host_values(&self) -> HostValues<'_> {
        HostValues::of(&self.values)
    }

    /// The state as a Burn optimiser record (burnpack bytes: an `AdamState` per parameter that
    /// has taken a step), for checkpoints; `module` is the optimised model, on its autodiff device.
    pub fn to_bytes<M: Module>(&self, module: &M) -> Result<Vec<u8>, RecordError> {
        let module = module.clone();
        let ids = param_ids(&module);
        let queue: Vec<Moments> = ids
            .iter()
            .filter_map(|id| self.states.get(id).cloned())
            .collect();
        // A Burn optimiser whose one step takes each parameter's state from `queue`, in the
        // order the step visits them, so that the record is Burn's own.
        let inject = Exchange {
            give: Arc::new(Mutex::new(queue.into_iter().rev().map(Some).collect())),
            ..Exchange::default()
        };
        let mut optim = ModuleOptimizer::from(inject);
        let grads = zero_grads(&module, |id| self.states.contains_key(&id));
        let _ = optim.step(0.0, module, grads);
        Ok(optim.to_record().into_bytes()?.to_vec())
    }

    /// The state recorded by [`Self::to_bytes`] (or by Burn's `Adam`, as in checkpoints of
    /// earlier versions) for the parameters of `module` (on its autodiff device); settings as in
    /// [`Self::new`].
    pub fn from_bytes<M: Module>(
        epsilon: f32,
        clip: Option<f32>,
        module: &M,
        bytes: &[u8],
    ) -> Result<Self, RecordError> {
        let record =
            burn::optim::OptimizerRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))?;
        let module = module.clone();
        let ids = param_ids(&module);
        // A Burn optimiser loads the record; its one step hands each parameter's state out, in
        // the order the step visits them.
        let reader = Exchange::default();
        let seen = reader.seen.clone();
        let mut optim = ModuleOptimizer::from(reader).load_record(record);
        let grads = zero_grads(&module, |_| true);
        let _ = optim.step(0.0, module, grads);
        let seen = std::mem::take(&mut *seen.lock().expect("record reader"));
        let mut adam = Self::new(epsilon, clip);
        adam.states = ids
            .into_iter()
            .zip(seen)
            .filter_map(|(id, mo)| Some((id, mo?)))
            .collect();
        Ok(adam)
    }
}

/// The float parameters of `module`, in the order a mapper visits them.
fn param_ids<M: Module>(module: &M) -> Vec<ParamId> {
    struct Ids(Vec<ParamId>);
    impl ModuleVisitor for Ids {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.0.push(param.id);
        }
    }
    let mut ids = Ids(Vec::new());
    module.visit(&mut ids);
    ids.0
}

/// Zero gradients (on each parameter's plain device) of the parameters `keep` selects.
fn zero_grads<M: Module>(module: &M, keep: impl Fn(ParamId) -> bool) -> GradientsParams {
    struct Zeros<F>(GradientsParams, F);
    impl<F: Fn(ParamId) -> bool> ModuleVisitor for Zeros<F> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if (self.1)(param.id) {
                self.0.register(param.id, param.val().inner().zeros_like());
            }
        }
    }
    let mut z = Zeros(GradientsParams::new(), keep);
    module.visit(&mut z);
    z.0
}

/// The visitor of [`HostAdam::step_values`].
struct Stepper<'a> {
    adam: &'a mut HostAdam,
    grads: HostGrads,
    lr: f32,
}

impl ModuleVisitor for Stepper<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let Some(mut g) = self.grads.remove(&param.id) else {
            return;
        };
        let id = param.id;
        // The last step's values, without a copy unless a host pass still holds them.
        let mut p = match self.adam.values.remove(&id) {
            Some(v) if v.len() == g.len() => Arc::unwrap_or_clone(v),
            _ => host(param.val().inner()),
        };
        assert_eq!(g.len(), p.len(), "a gradient of the wrong size");
        if let Some(c) = self.adam.clip {
            clip_norm(&mut g, c);
        }
        let state = self.adam.states.remove(&id);
        let mo = self.adam.adam.step_host(self.lr, &mut p, &g, state);
        self.adam.states.insert(id, mo);
        self.adam.values.insert(id, Arc::new(p));
    }
}

/// The mapper of [`HostAdam::write_values`].
struct Writer<'a> {
    values: &'a HashMap<ParamId, Arc<Vec<f32>>>,
}

impl ModuleMapper for Writer<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let Some(v) = self.values.get(&param.id) else {
            return param;
        };
        let (id, tensor, mapper) = param.consume();
        let autodiff = tensor.is_autodiff();
        let dims = tensor.dims();
        let device = tensor.device().inner();
        let mut t = Tensor::<D>::from_data(TensorData::new(v.to_vec(), dims), &device);
        if autodiff {
            // Not `require_grad`: Burn's autodiff registers every such leaf in its graph and,
            // as no backward pass ever runs on it (the gradients are the host's), never frees
            // the entry, so memory grew with every update.
            t = Tensor::from_inner(t);
        }
        Param::from_mapped_value(id, t, mapper)
    }
}

/// A Burn optimiser that only exchanges states with Burn's records ([`HostAdam::to_bytes`],
/// [`HostAdam::from_bytes`]): its step leaves each parameter as it is, keeps the state it was
/// given (`seen`, in the order of the calls) and returns the next one of `give` (its last
/// element first; none once it is empty).
#[derive(Clone, Default)]
struct Exchange {
    give: Arc<Mutex<Vec<Option<Moments>>>>,
    seen: Arc<Mutex<Vec<Option<Moments>>>>,
}

impl Optimizer for Exchange {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        _: LearningRate,
        tensor: Tensor<D>,
        _: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        self.seen
            .lock()
            .expect("state exchange")
            .push(state.map(moments_of));
        let mo = self.give.lock().expect("state exchange").pop().flatten();
        let device = tensor.device();
        let dims = tensor.dims();
        (tensor, mo.map(|mo| state_of(mo, dims, &device)))
    }

    fn to_device<const D: usize>(mut state: Self::State<D>, device: &Device) -> Self::State<D> {
        state.momentum = state.momentum.to_device(device);
        state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::AdamConfig;

    fn loss_grads(m: &Linear, x: &Tensor<2>) -> GradientsParams {
        let y = m.forward(x.clone());
        let loss = (y.clone() * y).sum();
        GradientsParams::from_grads(loss.backward(), m)
    }

    /// The same gradients as host vectors.
    fn host_grads(m: &Linear, x: &Tensor<2>) -> HostGrads {
        // By autodiff on a copy whose parameters require gradients (the host optimiser's don't).
        let bias = m.bias.as_ref().unwrap();
        let m = &Linear {
            weight: Param::initialized(
                m.weight.id,
                m.weight.val().inner().autodiff().require_grad(),
            ),
            bias: Some(Param::initialized(
                bias.id,
                bias.val().inner().autodiff().require_grad(),
            )),
        };
        let mut g = loss_grads(m, x);
        let mut out = HostGrads::new();
        out.insert(m.weight.id, host(g.remove::<2>(m.weight.id).unwrap()));
        let b = m.bias.as_ref().unwrap();
        out.insert(b.id, host(g.remove::<1>(b.id).unwrap()));
        out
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
        let opt = FusedAdam {
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-8,
        };
        let mut p = vec![0.5f32, 1.0];
        let mut state = opt.step_host(1e-3, &mut p, &[1.0, 1.0], None);
        for _ in 0..1000 {
            state = opt.step_host(1e-3, &mut p, &[0.0, 1.0], Some(state));
            let m = &state.m;
            assert!(
                m.iter().all(|&x| x == 0.0 || x.abs() >= f32::MIN_POSITIVE),
                "{m:?}"
            );
        }
        assert_eq!(state.m[0], 0.0, "decayed to zero");
        assert!(p.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn host_steps_match_burns_adam_with_clipping_and_survive_a_record_round_trip() {
        let dev = Device::flex().autodiff();
        let m0 = LinearConfig::new(7, 5).init(&dev);
        let x = Tensor::<2>::random([9, 7], burn::tensor::Distribution::Default, &dev);
        for clip in [None, Some(0.5)] {
            let mut burn_adam = AdamConfig::new()
                .with_epsilon(1e-8)
                .with_grad_clipping(clip.map(burn::grad_clipping::GradientClippingConfig::Norm))
                .init();
            let mut adam = HostAdam::new(1e-8, clip);
            let (mut a, mut b) = (m0.clone(), m0.clone());
            for step in 0..6 {
                let lr = 1e-2 / (1.0 + step as f64);
                let ga = loss_grads(&a, &x);
                let gb = host_grads(&b, &x);
                a = burn_adam.step(lr, a, ga);
                b = adam.step(lr, b, gb);
                let (wa, wb) = (weights(&a), weights(&b));
                if clip.is_none() {
                    assert_eq!(wa, wb, "step {step}");
                } else {
                    for (p, q) in wa.iter().zip(&wb) {
                        assert!((p - q).abs() <= 1e-6 * p.abs().max(1.0), "step {step}");
                    }
                }
                // On the autodiff device, but not registered in its graph (see `Stepper`).
                assert!(b.weight.val().is_autodiff() && !b.weight.val().is_require_grad());
                if step == 2 {
                    // A round trip through the record changes nothing.
                    let bytes = adam.to_bytes(&b).unwrap();
                    let again = HostAdam::from_bytes(1e-8, clip, &b, &bytes).unwrap();
                    assert_eq!(again.states, adam.states);
                    adam = again;
                }
            }
            assert_ne!(weights(&b), weights(&m0));
        }
    }

    #[test]
    fn records_are_burns_both_ways() {
        let dev = Device::flex().autodiff();
        let m0 = LinearConfig::new(4, 3).init(&dev);
        let x = Tensor::<2>::random([5, 4], burn::tensor::Distribution::Default, &dev);
        // Burn's Adam writes a record; the host optimiser continues from it exactly.
        let mut burn_adam = AdamConfig::new().with_epsilon(1e-8).init();
        let mut a = m0.clone();
        for _ in 0..3 {
            let g = loss_grads(&a, &x);
            a = burn_adam.step(1e-2, a, g);
        }
        let bytes = burn_adam.to_record().into_bytes().unwrap().to_vec();
        let mut host_adam = HostAdam::from_bytes(1e-8, None, &a, &bytes).unwrap();
        assert_eq!(host_adam.states.len(), 2);
        assert!(host_adam.states.values().all(|s| s.time == 3));
        let mut b = a.clone();
        let g = loss_grads(&a, &x);
        a = burn_adam.step(1e-2, a, g);
        let g = host_grads(&b, &x);
        b = host_adam.step(1e-2, b, g);
        assert_eq!(weights(&a), weights(&b));
        // And Burn's Adam continues from the host optimiser's record exactly.
        let bytes = host_adam.to_bytes(&b).unwrap();
        let record =
            burn::optim::OptimizerRecord::from_bytes(Bytes::from_bytes_vec(bytes)).unwrap();
        let mut burn_adam = AdamConfig::new()
            .with_epsilon(1e-8)
            .init()
            .load_record(record);
        let g = loss_grads(&a, &x);
        a = burn_adam.step(1e-2, a, g);
        let g = host_grads(&b, &x);
        b = host_adam.step(1e-2, b, g);
        assert_eq!(weights(&a), weights(&b));
        // A parameter with no gradient is left alone and has no state.
        let mut fresh = HostAdam::new(1e-8, None);
        let mut g = host_grads(&m0, &x);
        g.remove(&m0.bias.as_ref().unwrap().id);
        let c = fresh.step(1e-2, m0.clone(), g);
        assert_eq!(
            host(c.bias.as_ref().unwrap().val().inner()),
            host(m0.bias.as_ref().unwrap().val().inner())
        );
        assert_eq!(fresh.states.len(), 1);
        let again = HostAdam::from_bytes(1e-8, None, &c, &fresh.to_bytes(&c).unwrap()).unwrap();
        assert_eq!(again.states, fresh.states);
    }
}
