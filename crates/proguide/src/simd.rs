//! Run-time selection of wider vector units for the hot loops (the PRO
//! objectives, the wall distance, the GP's kernel row and mean).
//!
//! The loops are written once, as plain Rust over fixed-width chunks, and
//! [`dispatch_wide!`] compiles them again for AVX-512F and/or AVX2, picking
//! the widest copy the CPU has at run time. The copies only differ in the
//! vector width the compiler may use: `fma` is never enabled, so no
//! multiply-add is fused and every copy gives the same bits, on every
//! machine and thread count.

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
    fn the_dispatched_copy_gives_the_plain_loops_bits() {
        let xs: Vec<f64> = (0..1003).map(|i| (i as f64 * 0.37).sin() * 1e3).collect();
        assert_eq!(sum_sq(&xs).to_bits(), sum_sq_body(&xs).to_bits());
        assert_eq!(sum_sq(&[]), 0.0);
        assert_eq!(sum_sq(&[3.0, 4.0]), 25.0);
    }
}
