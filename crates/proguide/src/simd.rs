//! Run-time selection of wider vector units for the hot loops (the PRO
//! objectives, the wall distance, the GP's kernel row and mean).
//!
//! The loops are written once, as plain Rust over fixed-width chunks, and
//! [`dispatch_wide!`] compiles them again for AVX-512F and/or AVX2, picking
//! the widest copy the CPU has at run time. The copies only differ in the
//! vector width the compiler may use: `fma` is never enabled, so no
//! multiply-add is fused and every copy gives the same bits, on every
//! machine and thread count.
//!
//! The hand-vectorized loops keep [`LANES`] independent accumulators and
//! combine them at the end with [`reduce_lanes`] (or [`sum_lanes`]), the one
//! place that fixes the order in which lanes are combined.

/// Defines `fn NAME(ARGS) -> RET` that calls `BODY(ARGS)` compiled for the
/// first of `features` the CPU supports (checked at run time, in the order
/// given), or the plain build otherwise and on other architectures. `BODY`
/// should be `#[inline(always)]` so that each copy is compiled with its
/// feature.
///
/// ```text
/// dispatch_wide! {
///     /// Docs of the dispatching function.
///     fn sum(xs: &[f64]) -> f64 = sum_body; features: ["avx512f", "avx2"]
/// }
/// ```
macro_rules! dispatch_wide {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $body:path;
        features: [$($feat:tt),+ $(,)?]
    ) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                $crate::simd::dispatch_wide!(@copies [$($arg: $ty),*] $ret, $body; $($feat),+);
            }
            $body($($arg),*)
        }
    };
    // One `if` per feature, in the order given (recursion keeps the
    // arguments' repetition apart from the features').
    (@copies [$($arg:ident: $ty:ty),*] $ret:ty, $body:path; $feat:tt $(, $rest:tt)*) => {
        if std::arch::is_x86_feature_detected!($feat) {
            #[target_feature(enable = $feat)]
            unsafe fn wide($($arg: $ty),*) -> $ret {
                $body($($arg),*)
            }
            // SAFETY: the CPU supports this feature (checked just above).
            return unsafe { wide($($arg),*) };
        }
        $crate::simd::dispatch_wide!(@copies [$($arg: $ty),*] $ret, $body; $($rest),*);
    };
    (@copies [$($arg:ident: $ty:ty),*] $ret:ty, $body:path;) => {};
}

pub(crate) use dispatch_wide;

/// Number of independent accumulators (lanes) of the hand-vectorized loops:
/// eight `f64` fill one AVX-512 register or two AVX2 registers.
pub(crate) const LANES: usize = 8;

/// Combines the [`LANES`] accumulators of a hand-vectorized loop with `op`,
/// always as the same pairwise tree:
/// `((a0 op a4) op (a1 op a5)) op ((a2 op a6) op (a3 op a7))`.
///
/// Lane `k` and lane `k + 4` are combined first (the two halves of an
/// AVX-512 register, or the two AVX2 registers), then the four partial
/// results pairwise. For a sum it fixes the rounding, the same on every
/// machine and thread count ([`sum_lanes`]).
#[inline(always)]
pub(crate) fn reduce_lanes(acc: [f64; LANES], op: impl Fn(f64, f64) -> f64) -> f64 {
    op(
        op(op(acc[0], acc[4]), op(acc[1], acc[5])),
        op(op(acc[2], acc[6]), op(acc[3], acc[7])),
    )
}

/// The sum of the [`LANES`] partial sums of a hand-vectorized loop, in the
/// order of [`reduce_lanes`]: the one summation order of the crate's
/// hand-vectorized sums.
#[inline(always)]
pub(crate) fn sum_lanes(acc: [f64; LANES]) -> f64 {
    reduce_lanes(acc, |a, b| a + b)
}

/// The minimum of the [`LANES`] partial minima of a hand-vectorized loop,
/// `min(lane, running)` lane by lane from `+inf` with `min` (a minimum
/// whose lanes are never NaN is exact, so any order gives the same bits).
///
/// A left-to-right fold rather than [`reduce_lanes`]'s tree: measured on
/// the particle task (whose PRO objectives call the wall distance's
/// minimum millions of times), the tree made `reproduce particle` about
/// 1.3 times slower (7.2 s against 5.4 s; the compiler vectorises the
/// wall loop differently around it), for the same result.
#[inline(always)]
pub(crate) fn min_lanes(acc: [f64; LANES], min: impl Fn(f64, f64) -> f64) -> f64 {
    acc.iter().fold(f64::INFINITY, |m, &k| min(k, m))
}

#[cfg(test)]
mod tests {
    #[inline(always)]
    fn sum_sq_body(xs: &[f64]) -> f64 {
        xs.iter().map(|x| x * x).sum()
    }

    dispatch_wide! {
        /// Sum of squares.
        fn sum_sq(xs: &[f64]) -> f64 = sum_sq_body; features: ["avx512f", "avx2"]
    }

    #[test]
    fn lanes_are_combined_in_the_documented_tree() {
        // Values whose sum depends on the order (1e16 absorbs a lone 1.0):
        // the tree gives (1e16 + 1) + (-1e16 + 1) = 1e16 - 1e16 = 0, a
        // left-to-right sum gives 1, pairing lane k with k + 1 gives 2.
        let acc = [1e16, 1.0, -1e16, 1.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(super::sum_lanes(acc), 0.0);
        assert_eq!(acc.iter().sum::<f64>(), 1.0);
        assert_eq!(super::sum_lanes([1.0; 8]), 8.0);
        let m = super::reduce_lanes([5.0, 3.0, 9.0, -2.0, 7.0, 0.5, 4.0, 1.0], f64::min);
        assert_eq!(m, -2.0);
        let lanes = [5.0, 3.0, 9.0, -2.0, 7.0, 0.5, 4.0, 1.0];
        assert_eq!(super::min_lanes(lanes, f64::min), -2.0);
        assert_eq!(
            super::min_lanes([f64::INFINITY; 8], f64::min),
            f64::INFINITY
        );
    }

    #[test]
    fn the_dispatched_copy_gives_the_plain_loops_bits() {
        let xs: Vec<f64> = (0..1003).map(|i| (i as f64 * 0.37).sin() * 1e3).collect();
        assert_eq!(sum_sq(&xs).to_bits(), sum_sq_body(&xs).to_bits());
        assert_eq!(sum_sq(&[]), 0.0);
        assert_eq!(sum_sq(&[3.0, 4.0]), 25.0);
    }
}
