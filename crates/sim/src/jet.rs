//! Second-order forward-mode differentiation in time.
//!
//! Every kinematic quantity of the model is an analytic function of time. Carrying its first
//! and second time derivatives along with its value (a "jet") gives the angular rates and the
//! linear accelerations exactly, with no finite differences and no integration step.

use std::ops::{Add, Mul, Neg, Sub};

use nalgebra::{Matrix3, Vector3};

/// A scalar with its first and second time derivatives: `(x, ẋ, ẍ)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Jet {
    /// Value.
    pub v: f64,
    /// First time derivative.
    pub d: f64,
    /// Second time derivative.
    pub dd: f64,
}

impl Jet {
    /// A quantity that does not change with time.
    pub const fn constant(v: f64) -> Jet {
        Jet { v, d: 0.0, dd: 0.0 }
    }

    /// A jet from value and derivatives.
    pub const fn new(v: f64, d: f64, dd: f64) -> Jet {
        Jet { v, d, dd }
    }

    /// `sin x`: `(sin x, cos x·ẋ, cos x·ẍ − sin x·ẋ²)`.
    pub fn sin(self) -> Jet {
        let (s, c) = self.v.sin_cos();
        Jet {
            v: s,
            d: c * self.d,
            dd: c * self.dd - s * self.d * self.d,
        }
    }

    /// `cos x`: `(cos x, −sin x·ẋ, −sin x·ẍ − cos x·ẋ²)`.
    pub fn cos(self) -> Jet {
        let (s, c) = self.v.sin_cos();
        Jet {
            v: c,
            d: -s * self.d,
            dd: -s * self.dd - c * self.d * self.d,
        }
    }

    /// `exp x`: `(eˣ, eˣ·ẋ, eˣ·(ẍ + ẋ²))`.
    pub fn exp(self) -> Jet {
        let e = self.v.exp();
        Jet {
            v: e,
            d: e * self.d,
            dd: e * (self.dd + self.d * self.d),
        }
    }

    /// `f(x)` for a function with known value `f0 = f(x)` and derivatives `f1 = f'(x)`,
    /// `f2 = f''(x)` (chain rule: `ḟ = f'·ẋ`, `f̈ = f''·ẋ² + f'·ẍ`).
    pub fn chain(self, f0: f64, f1: f64, f2: f64) -> Jet {
        Jet {
            v: f0,
            d: f1 * self.d,
            dd: f2 * self.d * self.d + f1 * self.dd,
        }
    }

    /// The quintic smootherstep `S(x) = 6x⁵ − 15x⁴ + 10x³`, clamped to 0 below 0 and 1 above 1.
    ///
    /// `S` has zero first and second derivatives at both ends, so a blend through it is C².
    pub fn smootherstep(self) -> Jet {
        let x = self.v;
        if x <= 0.0 {
            return Jet::constant(0.0);
        }
        if x >= 1.0 {
            return Jet::constant(1.0);
        }
        let (s0, s1, s2) = smootherstep3(x);
        self.chain(s0, s1, s2)
    }
}

/// `S(x)`, `S'(x)`, `S''(x)` of the quintic smootherstep, for `0 ≤ x ≤ 1`.
pub fn smootherstep3(x: f64) -> (f64, f64, f64) {
    let x2 = x * x;
    let s0 = x2 * x * (10.0 + x * (-15.0 + 6.0 * x));
    let s1 = 30.0 * x2 * (1.0 - x) * (1.0 - x);
    let s2 = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x);
    (s0, s1, s2)
}

/// `∫₀ˣ S(u) du = x⁶ − 3x⁵ + 5/2·x⁴` for `0 ≤ x ≤ 1` (equals 1/2 at x = 1).
pub fn smootherstep_integral(x: f64) -> f64 {
    let x4 = x * x * x * x;
    x4 * (2.5 + x * (-3.0 + x))
}

impl Add for Jet {
    type Output = Jet;
    fn add(self, o: Jet) -> Jet {
        Jet {
            v: self.v + o.v,
            d: self.d + o.d,
            dd: self.dd + o.dd,
        }
    }
}

impl Sub for Jet {
    type Output = Jet;
    fn sub(self, o: Jet) -> Jet {
        Jet {
            v: self.v - o.v,
            d: self.d - o.d,
            dd: self.dd - o.dd,
        }
    }
}

impl Neg for Jet {
    type Output = Jet;
    fn neg(self) -> Jet {
        Jet {
            v: -self.v,
            d: -self.d,
            dd: -self.dd,
        }
    }
}

impl Mul for Jet {
    type Output = Jet;
    /// Product rule: `(xy)˙ = ẋy + xẏ`, `(xy)¨ = ẍy + 2ẋẏ + xÿ`.
    fn mul(self, o: Jet) -> Jet {
        Jet {
            v: self.v * o.v,
            d: self.d * o.v + self.v * o.d,
            dd: self.dd * o.v + 2.0 * self.d * o.d + self.v * o.dd,
        }
    }
}

impl Mul<f64> for Jet {
    type Output = Jet;
    fn mul(self, k: f64) -> Jet {
        Jet {
            v: self.v * k,
            d: self.d * k,
            dd: self.dd * k,
        }
    }
}

impl Add<f64> for Jet {
    type Output = Jet;
    fn add(self, k: f64) -> Jet {
        Jet {
            v: self.v + k,
            ..self
        }
    }
}

/// A 3-vector with its first and second time derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VecJet {
    /// Value.
    pub p: Vector3<f64>,
    /// First time derivative.
    pub dp: Vector3<f64>,
    /// Second time derivative.
    pub ddp: Vector3<f64>,
}

impl VecJet {
    /// The zero vector at rest.
    pub fn zero() -> VecJet {
        VecJet {
            p: Vector3::zeros(),
            dp: Vector3::zeros(),
            ddp: Vector3::zeros(),
        }
    }

    /// A vector from three scalar jets.
    pub fn from_jets(x: Jet, y: Jet, z: Jet) -> VecJet {
        VecJet {
            p: Vector3::new(x.v, y.v, z.v),
            dp: Vector3::new(x.d, y.d, z.d),
            ddp: Vector3::new(x.dd, y.dd, z.dd),
        }
    }
}

impl Add for VecJet {
    type Output = VecJet;
    fn add(self, o: VecJet) -> VecJet {
        VecJet {
            p: self.p + o.p,
            dp: self.dp + o.dp,
            ddp: self.ddp + o.ddp,
        }
    }
}

/// A rotation matrix with its first and second time derivatives: `(R, Ṙ, R̈)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotJet {
    /// Rotation matrix (child frame → parent frame).
    pub r: Matrix3<f64>,
    /// First time derivative.
    pub dr: Matrix3<f64>,
    /// Second time derivative.
    pub ddr: Matrix3<f64>,
}

/// The skew-symmetric matrix `[a×]` with `[a×]·b = a × b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

impl RotJet {
    /// A rotation that does not change with time.
    pub fn constant(r: Matrix3<f64>) -> RotJet {
        RotJet {
            r,
            dr: Matrix3::zeros(),
            ddr: Matrix3::zeros(),
        }
    }

    /// Rotation by angle `q` (rad) about a fixed unit axis `e`: `R = exp(q·K)`, `K = [e×]`,
    /// `Ṙ = q̇·R·K`, `R̈ = q̈·R·K + q̇²·R·K²` (R and K commute).
    pub fn about(axis: &Vector3<f64>, q: Jet) -> RotJet {
        let k = skew(axis);
        let k2 = k * k;
        let (s, c) = q.v.sin_cos();
        // Rodrigues: exp(qK) = I + sin q·K + (1 − cos q)·K²
        let r = Matrix3::identity() + k * s + k2 * (1.0 - c);
        let rk = r * k;
        RotJet {
            r,
            dr: rk * q.d,
            ddr: rk * q.dd + r * k2 * (q.d * q.d),
        }
    }

    /// Rotation about the x axis.
    pub fn rx(q: Jet) -> RotJet {
        RotJet::about(&Vector3::x(), q)
    }

    /// Rotation about the y axis.
    pub fn ry(q: Jet) -> RotJet {
        RotJet::about(&Vector3::y(), q)
    }

    /// Rotation about the z axis.
    pub fn rz(q: Jet) -> RotJet {
        RotJet::about(&Vector3::z(), q)
    }

    /// Composition `A·B` (B's frame inside A's): `(AB)˙ = ȦB + AḂ`, `(AB)¨ = ÄB + 2ȦḂ + AB̈`.
    pub fn then(&self, b: &RotJet) -> RotJet {
        RotJet {
            r: self.r * b.r,
            dr: self.dr * b.r + self.r * b.dr,
            ddr: self.ddr * b.r + (self.dr * b.dr) * 2.0 + self.r * b.ddr,
        }
    }

    /// A fixed child-frame vector `v` in the parent frame, with its derivatives `(Rv, Ṙv, R̈v)`.
    pub fn apply_const(&self, v: &Vector3<f64>) -> VecJet {
        VecJet {
            p: self.r * v,
            dp: self.dr * v,
            ddp: self.ddr * v,
        }
    }

    /// A moving child-frame vector in the parent frame:
    /// `(Rv, Ṙv + Rv̇, R̈v + 2Ṙv̇ + Rv̈)`.
    pub fn apply(&self, v: &VecJet) -> VecJet {
        VecJet {
            p: self.r * v.p,
            dp: self.dr * v.p + self.r * v.dp,
            ddp: self.ddr * v.p + self.dr * v.dp * 2.0 + self.r * v.ddp,
        }
    }

    /// Angular velocity in the child (body) frame: `ω_b = vee(Rᵀ·Ṙ)`.
    pub fn body_rate(&self) -> Vector3<f64> {
        let w = self.r.transpose() * self.dr;
        // Average the two copies of each entry of the (exactly) skew matrix.
        Vector3::new(
            0.5 * (w[(2, 1)] - w[(1, 2)]),
            0.5 * (w[(0, 2)] - w[(2, 0)]),
            0.5 * (w[(1, 0)] - w[(0, 1)]),
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Central differences of a jet-valued function of time, for checking derivatives.
    fn fd<F: Fn(f64) -> f64>(f: F, t: f64) -> (f64, f64) {
        let h = 1e-4;
        (
            (f(t + h) - f(t - h)) / (2.0 * h),
            (f(t + h) - 2.0 * f(t) + f(t - h)) / (h * h),
        )
    }

    fn time(t: f64) -> Jet {
        Jet::new(t, 1.0, 0.0)
    }

    #[test]
    fn scalar_jets_match_finite_differences() {
        let f = |t: f64| {
            let x = time(t);
            (x * 1.3).sin() * (x * x * 0.2).exp() + (x * 0.7).cos() * 2.0 + (x * 0.4).smootherstep()
        };
        for &t in &[0.3, 1.1, 2.0] {
            let j = f(t);
            let (d, dd) = fd(|s| f(s).v, t);
            assert!((j.d - d).abs() < 1e-6, "d at {t}: {} vs {d}", j.d);
            assert!((j.dd - dd).abs() < 1e-4, "dd at {t}: {} vs {dd}", j.dd);
        }
    }

    #[test]
    fn smootherstep_integral_is_the_antiderivative() {
        let n = 10_000;
        let mut acc = 0.0;
        for k in 0..n {
            let x = (k as f64 + 0.5) / n as f64;
            acc += smootherstep3(x).0 / n as f64;
        }
        assert!((acc - smootherstep_integral(1.0)).abs() < 1e-8);
        assert!((smootherstep_integral(1.0) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn rotation_jets_match_finite_differences_and_body_rate() {
        let rot = |t: f64| {
            let x = time(t);
            RotJet::rz(x * 0.5)
                .then(&RotJet::rx((x * 2.0).sin() * 0.3))
                .then(&RotJet::ry(x * x * 0.4))
        };
        let t = 0.8;
        let j = rot(t);
        let h = 1e-5;
        let dr = (rot(t + h).r - rot(t - h).r) / (2.0 * h);
        let ddr = (rot(t + h).r - j.r * 2.0 + rot(t - h).r) / (h * h);
        assert!((j.dr - dr).norm() < 1e-7);
        assert!((j.ddr - ddr).norm() < 1e-3);
        // Body rate from the small rotation between t and t + h.
        let delta = j.r.transpose() * rot(t + h).r;
        let w_fd = Vector3::new(delta[(2, 1)], delta[(0, 2)], delta[(1, 0)]) / h;
        assert!((j.body_rate() - w_fd).norm() < 1e-4);
        assert!((j.r.transpose() * j.r - Matrix3::identity()).norm() < 1e-12);
    }
}
