//! Runs the host passes' element-wise loops with the widest SIMD the CPU has (detected at run time).
//!
//! The crate is compiled for the baseline x86-64 (SSE2), so its own loops (the GRU gates, Adam's
//! update, ReLU masks) would otherwise use 4-wide vectors on a CPU with AVX2 or AVX-512. `pulp`'s
//! dispatch compiles an operation (a `WithSimd`, see `widened!`) once per instruction set and
//! picks one at run time; no float operation is reordered or fused, so every level gives the
//! same bits.

use std::sync::OnceLock;

pub(crate) use pulp::{Simd, WithSimd};

/// `op.with_simd(..)`, compiled with the best instruction set this CPU supports (AVX-512,
/// AVX2+FMA or none). Only code inlined into `with_simd` is widened, so implement it
/// `#[inline(always)]` and keep the loops in it or in `#[inline(always)]` helpers (a closure's
/// body is a function of its own that the compiler need not inline).
#[inline(always)]
pub(crate) fn wide<Op: WithSimd>(op: Op) -> Op::Output {
    static ARCH: OnceLock<pulp::Arch> = OnceLock::new();
    ARCH.get_or_init(pulp::Arch::new).dispatch(op)
}

/// `widened!(fn name<'a>(x: T, ..) -> R = body);` defines `name`, which runs `body(x, ..)` (an
/// `#[inline(always)]` function) through [`wide`]. Every borrowed type names the one lifetime `'a`.
macro_rules! widened {
    ($(#[$m:meta])* $vis:vis fn $name:ident<'a>($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $body:path;) => {
        $(#[$m])*
        $vis fn $name<'a>($($arg: $ty),*) -> $ret {
            struct Op<'a>($($ty),*);
            impl<'a> $crate::nets::simd::WithSimd for Op<'a> {
                type Output = $ret;
                #[inline(always)]
                fn with_simd<S: $crate::nets::simd::Simd>(self, _: S) -> $ret {
                    let Op($($arg),*) = self;
                    $body($($arg),*)
                }
            }
            $crate::nets::simd::wide(Op($($arg),*))
        }
    };
}
pub(crate) use widened;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn widened_loops_give_the_bits_of_plain_ones() {
        let a: Vec<f32> = (0..1001).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..1001).map(|i| (i as f32 * 0.11).cos()).collect();
        let plain: Vec<f32> = a
            .iter()
            .zip(&b)
            .map(|(x, y)| x * y + (x - y).sqrt().max(0.5))
            .collect();
        struct Op<'a>(&'a [f32], &'a [f32]);
        impl WithSimd for Op<'_> {
            type Output = Vec<f32>;
            #[inline(always)]
            fn with_simd<S: Simd>(self, _: S) -> Vec<f32> {
                self.0
                    .iter()
                    .zip(self.1)
                    .map(|(x, y)| x * y + (x - y).sqrt().max(0.5))
                    .collect()
            }
        }
        let widened = wide(Op(&a, &b));
        assert_eq!(
            plain.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            widened.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
    }
}
