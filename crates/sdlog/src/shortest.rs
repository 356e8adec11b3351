//! The text of `format!("{v}")` for a finite `f64`, several times faster.
//!
//! The standard library prints the shortest decimal digits that read back as the same number,
//! never in exponent form. `ryu` finds the same shortest digits (the ones nearest the exact
//! value where several are as short) much faster, but writes large and small magnitudes with an
//! exponent and whole numbers with a `.0`; this module lays ryu's digits out the standard
//! library's way, so that a CSV written with it is byte for byte the one `{}` writes
//! (`tests::same_text_as_display` checks random bit patterns and the edge cases).
//!
//! Where the exact value lies halfway between two candidates of the shortest length, the two
//! break the tie differently (ryu `…323.2`, the standard library `…323.3`). A tie needs an
//! exact decimal expansion of at most 18 significant digits (the midpoint of two 17-digit
//! numbers, at most); a value with one, which a sensor's reading almost never has, goes to the
//! standard library's formatter, so the text is the same for every finite value.

/// Append the text of `format!("{v}")` to `out`. `v` must be finite (NaN and infinities have
/// no digits; callers write them their own way).
#[inline]
pub fn push_shortest(out: &mut Vec<u8>, v: f64) {
    debug_assert!(v.is_finite());
    if short_expansion(v) {
        // Infallible: writing into a Vec.
        let _ = std::io::Write::write_fmt(out, format_args!("{v}"));
        return;
    }
    let mut buf = ryu::Buffer::new();
    let s = buf.format_finite(v).as_bytes();
    let Some(e) = s.iter().position(|&c| c == b'e') else {
        // "123.45" or "123.0": the latter without its ".0".
        let s = s.strip_suffix(b".0").unwrap_or(s);
        out.extend_from_slice(s);
        return;
    };
    // "-d.ddde-7" or "de16": sign, digits and the exponent of the first digit.
    let (mantissa, exp) = (&s[..e], &s[e + 1..]);
    let (negative, mantissa) = match mantissa.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, mantissa),
    };
    let Some(exp) = std::str::from_utf8(exp).ok().and_then(|x| x.parse::<i32>().ok()) else {
        // Not reached: ryu's exponent is a decimal integer.
        let _ = std::io::Write::write_fmt(out, format_args!("{v}"));
        return;
    };
    let mut digits = [0u8; 24];
    let mut n = 0;
    for &c in mantissa {
        if c != b'.' {
            digits[n] = c;
            n += 1;
        }
    }
    let digits = &digits[..n];
    if negative {
        out.push(b'-');
    }
    // The decimal point goes after `point` digits.
    let point = exp + 1;
    if point <= 0 {
        out.extend_from_slice(b"0.");
        out.resize(out.len() + (-point) as usize, b'0');
        out.extend_from_slice(digits);
    } else if point as usize >= n {
        out.extend_from_slice(digits);
        out.resize(out.len() + (point as usize - n), b'0');
    } else {
        let (int, frac) = digits.split_at(point as usize);
        out.extend_from_slice(int);
        out.push(b'.');
        out.extend_from_slice(frac);
    }
}

/// Whether the exact decimal value of `v` has at most 18 significant digits (or `v` is a
/// whole number, or zero): the values where a tie between two shortest candidates is possible.
fn short_expansion(v: f64) -> bool {
    let bits = v.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let frac = bits & ((1u64 << 52) - 1);
    let (m, e) = if biased == 0 { (frac, -1074) } else { (frac | (1u64 << 52), biased - 1075) };
    if m == 0 {
        return true;
    }
    // v = m · 2^e = odd · 2^k.
    let tz = m.trailing_zeros();
    let (odd, k) = (m >> tz, e + tz as i32);
    if k >= 0 {
        return true;
    }
    // v = odd · 5^(−k) / 10^(−k): its significant digits are those of odd · 5^(−k).
    if -k > 25 {
        return false;
    }
    u128::from(odd) * 5u128.pow((-k) as u32) < 1_000_000_000_000_000_000
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(v: f64) -> String {
        let mut out = Vec::new();
        push_shortest(&mut out, v);
        String::from_utf8(out).unwrap_or_default()
    }

    #[test]
    fn same_text_as_display() {
        let edge = [
            0.0, -0.0, 1.0, -1.0, 0.1, 0.01, 1e-5, 1e-6, 1e-7, 1.5e-7, -2.5e-300, 5e-324,
            f64::MIN_POSITIVE, f64::MAX, f64::MIN, 1e15, 1e16, 1e17, 1.234e16, 123456789.0,
            9007199254740993.0, 0.3, 2.0 / 3.0, 9.80665, 100.0, 1e21, 1e22, 1e23, 4.35e-2,
            // Ties between two shortest candidates (the second: 10500 / 2^20).
            f64::from_bits(0x4318_0467_b3a7_ed6d), 10500.0 / 1048576.0, 3.0 / 131072.0,
            f64::from_bits(1), f64::from_bits(0x000f_ffff_ffff_ffff), 1e-310, -4.9e-320,
        ];
        for v in edge {
            assert_eq!(text(v), format!("{v}"), "{v:e}");
        }
        // Random bit patterns cover every exponent; values like a sensor's cover the common case.
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        for i in 0..400_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = if i % 2 == 0 {
                f64::from_bits(x)
            } else {
                (x >> 11) as f64 / (1u64 << 53) as f64 * 40.0 - 20.0
            };
            if v.is_finite() {
                assert_eq!(text(v), format!("{v}"), "bits {:#018x}", v.to_bits());
            }
        }
    }
}
