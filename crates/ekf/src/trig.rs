//! `sin` and `cos` together, for the hot path: the fdlibm/musl kernels (minimax polynomials on
//! [−π/4, π/4], error below 1 ulp) after a Cody–Waite reduction by π/2, inlined. The filter's
//! angles are wrapped to (−π, π], so the reduction is always the short one; arguments beyond
//! 2²⁰·π/2 (never seen here) fall back to the standard library.

const S1: f64 = -1.666_666_666_666_663_2e-1;
const S2: f64 = 8.333_333_333_322_49e-3;
const S3: f64 = -1.984_126_982_985_795e-4;
const S4: f64 = 2.755_731_370_707_006_8e-6;
const S5: f64 = -2.505_076_025_340_686_3e-8;
const S6: f64 = 1.589_690_995_211_55e-10;
const C1: f64 = 4.166_666_666_666_66e-2;
const C2: f64 = -1.388_888_888_887_411e-3;
const C3: f64 = 2.480_158_728_947_673e-5;
const C4: f64 = -2.755_731_435_139_066_3e-7;
const C5: f64 = 2.087_572_321_298_175e-9;
const C6: f64 = -1.135_964_755_778_819_5e-11;
/// 2/π (fdlibm's `invpio2`, the same double).
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
/// The first 33 bits of π/2 (so that n·PIO2_1 is exact for |n| < 2²⁰).
const PIO2_1: f64 = 1.570_796_326_734_125_6;
/// π/2 − PIO2_1.
const PIO2_1T: f64 = 6.077_100_506_506_192e-11;

/// The arithmetic the kernels need, so that one definition serves `f64` and the lanes of
/// [`crate::lanes`] with the same operations in the same order.
pub(crate) trait Arith: Copy + std::ops::Add<Output = Self> + std::ops::Sub<Output = Self> + std::ops::Mul<Output = Self> {
    /// The constant `v`.
    fn c(v: f64) -> Self;
}

impl Arith for f64 {
    #[inline(always)]
    fn c(v: f64) -> f64 {
        v
    }
}

/// sin(x + y) for |x + y| ≤ π/4, y the tail of x.
#[inline(always)]
fn k_sin<T: Arith>(x: T, y: T) -> T {
    let z = x * x;
    let w = z * z;
    let r = T::c(S2) + z * (T::c(S3) + z * T::c(S4)) + z * w * (T::c(S5) + z * T::c(S6));
    let v = z * x;
    x - ((z * (T::c(0.5) * y - v * r) - y) - v * T::c(S1))
}

/// cos(x + y) for |x + y| ≤ π/4, y the tail of x.
#[inline(always)]
fn k_cos<T: Arith>(x: T, y: T) -> T {
    let z = x * x;
    let w = z * z;
    let r = z * (T::c(C1) + z * (T::c(C2) + z * T::c(C3))) + w * w * (T::c(C4) + z * (T::c(C5) + z * T::c(C6)));
    let hz = T::c(0.5) * z;
    let w = T::c(1.0) - hz;
    w + (((T::c(1.0) - w) - hz) + (z * r - x * y))
}

/// `(sin x, cos x)`.
#[inline(always)]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // `!(a < b)` also sends NaN to the standard library
pub fn sin_cos(x: f64) -> (f64, f64) {
    let ax = x.abs();
    if ax <= std::f64::consts::FRAC_PI_4 {
        return (k_sin(x, 0.0), k_cos(x, 0.0));
    }
    if !(ax < REDUCTION_LIMIT) {
        return x.sin_cos();
    }
    let n = (x * INV_PIO2 + TOINT) - TOINT;
    let r = x - n * PIO2_1;
    let w = n * PIO2_1T;
    let y0 = r - w;
    let y1 = (r - y0) - w;
    quadrant((n as i64 & 3) as u64, k_sin(y0, y1), k_cos(y0, y1))
}

/// Round to nearest by the 1.5·2⁵² trick (no libm call on baseline x86-64).
const TOINT: f64 = 6_755_399_441_055_744.0;

/// Beyond this |x| the one-step reduction by π/2 is not exact: the standard library takes over.
const REDUCTION_LIMIT: f64 = 1.647e6;

/// `(sin, cos)` of `x` from those of its reduced argument `x − qπ/2`, `q` (mod 4).
#[inline(always)]
fn quadrant(q: u64, s: f64, c: f64) -> (f64, f64) {
    match q {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// [`sin_cos`] of each lane, bit for bit: the short lanes take the reduction with n = 0, which
/// is exactly the unreduced kernel, and a lane beyond the reduction's range takes the standard
/// library as [`sin_cos`] does.
#[inline(always)]
#[allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
pub(crate) fn sin_cos_lanes(x: crate::lanes::V) -> (crate::lanes::V, crate::lanes::V) {
    use crate::lanes::{V, LANES};
    let mut n = V::splat(0.0);
    let mut quad = [0u64; LANES];
    let mut far = false;
    for i in 0..LANES {
        let xi = x.0[i];
        let ax = xi.abs();
        far |= !(ax < REDUCTION_LIMIT);
        let t = xi * INV_PIO2 + TOINT;
        let short = ax <= std::f64::consts::FRAC_PI_4;
        n.0[i] = if short { 0.0 } else { t - TOINT };
        // The low bits of t hold n (mod 4) once n is added to 1.5·2⁵².
        quad[i] = if short { 0 } else { t.to_bits() & 3 };
    }
    let r = x - n * V::splat(PIO2_1);
    let w = n * V::splat(PIO2_1T);
    let y0 = r - w;
    let y1 = (r - y0) - w;
    let (s, c) = (k_sin(y0, y1), k_cos(y0, y1));
    let (mut so, mut co) = (s, c);
    for i in 0..LANES {
        (so.0[i], co.0[i]) = quadrant(quad[i], s.0[i], c.0[i]);
    }
    if far {
        for i in 0..LANES {
            if !(x.0[i].abs() < REDUCTION_LIMIT) {
                (so.0[i], co.0[i]) = x.0[i].sin_cos();
            }
        }
    }
    (so, co)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        // Error in units of the last place of the larger magnitude (at least that of 2⁻¹⁰²²).
        let scale = a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
        (a - b).abs() / (scale * f64::EPSILON)
    }

    #[test]
    fn matches_the_standard_library_to_an_ulp() {
        let mut worst: f64 = 0.0;
        let mut worst_abs: f64 = 0.0;
        let n = 2_000_000;
        for i in 0..=n {
            let x = -8.0 + 16.0 * i as f64 / n as f64;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst_abs = worst_abs.max((s - s0).abs()).max((c - c0).abs());
            // Relative error away from the zeros (where only the absolute error means anything).
            if s0.abs() > 1e-3 {
                worst = worst.max(ulps(s, s0));
            }
            if c0.abs() > 1e-3 {
                worst = worst.max(ulps(c, c0));
            }
        }
        assert!(worst <= 1.0, "worst error {worst} ulp");
        assert!(worst_abs <= 2.3e-16, "worst absolute error {worst_abs:e}");
        for x in [0.0, -0.0, 1e-300, std::f64::consts::PI, -std::f64::consts::PI, std::f64::consts::FRAC_PI_2, 3.0e6, -1e300] {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!((s - s0).abs() <= 2.3e-16 && (c - c0).abs() <= 2.3e-16, "{x}: ({s}, {c}) vs ({s0}, {c0})");
        }
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::INFINITY).1.is_nan());
    }

    #[test]
    fn the_lanes_equal_the_scalar_bit_for_bit() {
        use crate::lanes::{V, LANES};
        use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
        let below = |x: f64| f64::from_bits(x.to_bits() - 1);
        let above = |x: f64| f64::from_bits(x.to_bits() + 1);
        // The boundaries of the short path and of the reduction, both signs, and a sweep.
        let mut xs = vec![0.0, -0.0, 1e-300, FRAC_PI_4, below(FRAC_PI_4), above(FRAC_PI_4), FRAC_PI_2, PI, 3.0 * FRAC_PI_4, REDUCTION_LIMIT];
        xs.extend([below(REDUCTION_LIMIT), 3.0e6, 1e300]);
        xs.extend((0..4000).map(|i| -20.0 + 40.0 * i as f64 / 3999.0));
        let xs: Vec<f64> = xs.iter().flat_map(|&x| [x, -x]).collect();
        for chunk in xs.chunks(LANES) {
            let mut v = V::splat(0.5);
            v.0[..chunk.len()].copy_from_slice(chunk);
            let (s, c) = sin_cos_lanes(v);
            for (i, &x) in chunk.iter().enumerate() {
                let (s1, c1) = sin_cos(x);
                assert_eq!((s.0[i].to_bits(), c.0[i].to_bits()), (s1.to_bits(), c1.to_bits()), "x = {x:e}");
            }
        }
    }
}
