//! Fixed-point decimal formatting for the CSV writers, the same text as `format!("{:.N}", x)`
//! at about a third of its cost.
//!
//! The standard library prints `{:.N}` exactly (the binary value's decimal expansion rounded
//! half to even), and for values close to a decimal with N digits, such as sample times at
//! multiples of 10 ms printed to the microsecond, its fast path cannot decide and it falls
//! back to big-number arithmetic. [`Fixed`] rounds `|x|·10ᴺ` to an integer instead, which is
//! the same decision wherever that product's rounding error cannot cross a half, and hands
//! everything else (near-halves, |x|·10ᴺ ≥ 4·10¹⁵, N > 9, NaN, ±∞) to the standard library.

use std::fmt::{self, Display};

/// `x` with `digits` decimals, as `{:.digits}` prints it (see the module documentation).
///
/// ```
/// use kneel_knee::Fixed;
/// assert_eq!(Fixed(0.01, 6).to_string(), format!("{:.6}", 0.01));
/// assert_eq!(Fixed(-2.5e-7, 4).to_string(), "-0.0000");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixed(pub f64, pub usize);

const POW10: [f64; 10] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];

impl Display for Fixed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Fixed(x, digits) = *self;
        if digits < POW10.len() {
            // y carries at most half an ulp of error, |y|·1.2e-16; below 4e15 its floor and
            // fraction are exact.
            let y = x.abs() * POW10[digits];
            if y < 4.0e15 {
                let off_half = (y - y.floor()) - 0.5;
                if off_half.abs() > y * 4.0e-16 {
                    return f.write_str(decimal(&mut [0u8; 32], y.round() as u64, digits, x.is_sign_negative()));
                }
            }
        }
        write!(f, "{:.*}", digits, x)
    }
}

/// `r / 10^digits` written with `digits` decimals (r < 4·10¹⁵, so at most 16 digits, a sign and
/// a point, and digits ≤ 9), right-aligned in `buf`.
#[inline]
fn decimal(buf: &mut [u8; 32], mut r: u64, digits: usize, negative: bool) -> &str {
    let mut at = buf.len();
    let mut put = |b: u8| {
        at -= 1;
        buf[at] = b;
    };
    for _ in 0..digits {
        put(b'0' + (r % 10) as u8);
        r /= 10;
    }
    if digits > 0 {
        put(b'.');
    }
    loop {
        put(b'0' + (r % 10) as u8);
        r /= 10;
        if r == 0 {
            break;
        }
    }
    if negative {
        put(b'-');
    }
    // Only ASCII digits, '.' and '-' were written.
    std::str::from_utf8(&buf[at..]).unwrap_or("")
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::fmt::Write as _;

    fn check(x: f64, mismatches: &mut Vec<String>) {
        let (mut a, mut b) = (String::new(), String::new());
        for digits in [0, 1, 2, 4, 5, 6, 8, 9, 10, 12] {
            a.clear();
            b.clear();
            write!(a, "{}", Fixed(x, digits)).unwrap();
            write!(b, "{:.*}", digits, x).unwrap();
            if a != b && mismatches.len() < 20 {
                mismatches.push(format!("{x:e} to {digits} digits: {a} against {b}"));
            }
        }
    }

    #[test]
    fn prints_what_the_standard_library_prints() {
        let mut bad = Vec::new();
        // Halves (exact ties, rounded to even), signed zeros, the limits, non-finite values.
        for x in [0.0, -0.0, 0.5, 1.5, 2.5, -0.5, 0.125, 0.375, 1.0 / 128.0, 1e-300, -1e-9, 4e15, 3.99e15, 4e9, 1e300, f64::MIN_POSITIVE, f64::MAX, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            check(x, &mut bad);
        }
        // Sample times and their halves, quarters and 128ths.
        for k in 0..50_000u32 {
            let k = f64::from(k);
            for x in [k * 0.01, k / 128.0, k * 0.0025, k * 0.005 + 1e-3, -k * 0.01] {
                check(x, &mut bad);
            }
        }
        // Random values of every magnitude, and random bit patterns.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..50_000 {
            let m: f64 = rng.random_range(-1e6..1e6);
            check(m, &mut bad);
            check(m * 1e-4, &mut bad);
            check(m * 1e6, &mut bad);
            let x = f64::from_bits(rng.random::<u64>());
            check(x, &mut bad);
        }
        assert!(bad.is_empty(), "{}", bad.join("\n"));
    }
}
