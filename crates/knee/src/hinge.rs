//! Hinge geometry of paper §2.2 and Appendix C: `M_ROT`, the predicted and measured `up`
//! vectors of eqs. 11–13, and the closed-form angle that minimises the error angle ε.

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};

/// A 3-vector in one IMU's frame.
pub type Vec3 = Vector3<f64>;
/// A 3×3 rotation matrix.
pub type Mat3 = Matrix3<f64>;

/// Unit vector of `v`, or a [`Error::DegenerateVector`] naming `what`.
pub(crate) fn unit(v: [f64; 3], what: &str) -> Result<Vec3> {
    let v = Vec3::from(v);
    let n = v.norm();
    if !n.is_finite() || n < 1e-12 {
        return Err(Error::DegenerateVector { what: what.to_string(), found: v.into() });
    }
    Ok(v / n)
}

/// `M_ROT(Δα)` of paper Appendix C: the matrix that maps a vector's IMU2 coordinates before a
/// rotation of the shank by `Δα` about the hinge axis `h2` to its coordinates after it.
///
/// From the unit quaternion (eq. A1) `q = (sin(Δα/2)·h2, cos(Δα/2)) = (q1, q2, q3, q0)`:
///
/// ```text
///          | q0²+q1²−q2²−q3²   2q1q2+2q0q3       2q1q3−2q0q2     |
/// M_ROT =  | 2q1q2−2q0q3       q0²−q1²+q2²−q3²   2q2q3+2q0q1     |     (eq. A2)
///          | 2q1q3+2q0q2       2q2q3−2q0q1       q0²−q1²−q2²+q3² |
/// ```
///
/// This is the frame (passive) rotation: a fixed vector such as gravity turns by `−Δα` about
/// `h2` when seen from the rotated frame. With the project's sign convention (DESIGN §3) `Δα`
/// is the change of knee flexion, `Δα = knee − knee0`. `h2` is normalised here.
pub fn m_rot(h2: [f64; 3], dalpha_rad: f64) -> Result<[[f64; 3]; 3]> {
    let h = unit(h2, "hinge axis h2")?;
    let (s, c) = (0.5 * dalpha_rad).sin_cos();
    let (q1, q2, q3, q0) = (s * h.x, s * h.y, s * h.z, c);
    Ok([
        [
            q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3,
            2.0 * q1 * q2 + 2.0 * q0 * q3,
            2.0 * q1 * q3 - 2.0 * q0 * q2,
        ],
        [
            2.0 * q1 * q2 - 2.0 * q0 * q3,
            q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3,
            2.0 * q2 * q3 + 2.0 * q0 * q1,
        ],
        [
            2.0 * q1 * q3 + 2.0 * q0 * q2,
            2.0 * q2 * q3 - 2.0 * q0 * q1,
            q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
        ],
    ])
}

/// Paper eq. 11 with `V_i = e_z`: the inertial up vector predicted in the IMU2 frame,
/// `Z_IMU2,PRED = M_ROT(Δα) · M12_0 · up1`, where `up1 = M_i→1 · e_z` is the thigh IMU's
/// inclination output.
pub fn predicted_up_shank(
    up_thigh: [f64; 3],
    m12_0: &[[f64; 3]; 3],
    h2: [f64; 3],
    dalpha_rad: f64,
) -> Result<[f64; 3]> {
    let m_rot = mat_from_rows(&m_rot(h2, dalpha_rad)?);
    let m12 = mat_from_rows(m12_0);
    let v = m_rot * m12 * unit(up_thigh, "up_thigh")?;
    Ok(v.into())
}

/// Paper eq. 13: the error angle ε between the predicted (eq. 11) and the measured (eq. 12,
/// `Z_IMU2,MEAS = up2`) up vectors in the IMU2 frame, `cos ε = Z_PRED · Z_MEAS`, in radians.
pub fn error_angle(
    up_thigh: [f64; 3],
    up_shank: [f64; 3],
    m12_0: &[[f64; 3]; 3],
    h2: [f64; 3],
    dalpha_rad: f64,
) -> Result<f64> {
    let pred = Vec3::from(predicted_up_shank(up_thigh, m12_0, h2, dalpha_rad)?);
    let meas = unit(up_shank, "up_shank")?;
    // atan2 of |a×b| and a·b is accurate near 0 where acos is not.
    Ok(pred.cross(&meas).norm().atan2(pred.dot(&meas)))
}

/// The closed-form minimiser of ε (paper eq. 13) for one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HingeSolution {
    /// `α`, the right-handed rotation about `h2` that takes `u = M12_0·up1` closest to
    /// `w = up2`, in `(−π, π]`. The knee angle is `knee0 − α` (DESIGN §3).
    pub alpha_rad: f64,
    /// The observability amplitude `A = hypot(w·(h2×u), w·u − (w·h2)(h2·u))`
    /// `= |u⊥|·|w⊥|`, the product of the lengths of `u` and `w` projected on the plane normal
    /// to `h2`: 1 when gravity is normal to the hinge axis, 0 when it is along it.
    pub amplitude: f64,
    /// `|u⊥| = sqrt(1 − (h2·u)²)`, how far the predicted up vector is from the hinge axis.
    pub u_perp: f64,
    /// `|w⊥| = sqrt(1 − (h2·w)²)`, how far the measured up vector is from the hinge axis.
    pub w_perp: f64,
}

/// The angle `α` about the unit axis `h` that minimises the angle between `R(h, α)·u` and `w`.
///
/// With Rodrigues' formula `R(h,α)·u = u cosα + (h×u) sinα + h(h·u)(1−cosα)`,
/// `w·R(h,α)·u = (w·h)(h·u) + cosα·(w·u − (w·h)(h·u)) + sinα·w·(h×u)`, which is largest at
///
/// ```text
/// α = atan2( w·(h×u),  w·u − (w·h)(h·u) )
/// ```
///
/// so minimising ε of eq. 13 needs no iteration. `h`, `u`, `w` must be unit vectors.
pub fn solve_hinge(h: &Vec3, u: &Vec3, w: &Vec3) -> HingeSolution {
    let s = w.dot(&h.cross(u));
    let c = w.dot(u) - w.dot(h) * h.dot(u);
    let u_perp = (1.0 - h.dot(u).powi(2)).max(0.0).sqrt();
    let w_perp = (1.0 - h.dot(w).powi(2)).max(0.0).sqrt();
    HingeSolution { alpha_rad: s.atan2(c), amplitude: s.hypot(c), u_perp, w_perp }
}

/// Row-major `[[f64; 3]; 3]` to a matrix.
pub(crate) fn mat_from_rows(rows: &[[f64; 3]; 3]) -> Mat3 {
    Mat3::new(
        rows[0][0], rows[0][1], rows[0][2], rows[1][0], rows[1][1], rows[1][2], rows[2][0],
        rows[2][1], rows[2][2],
    )
}

/// A matrix to row-major `[[f64; 3]; 3]`.
pub(crate) fn mat_to_rows(m: &Mat3) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// The active rotation by `angle_rad` about the unit axis `h` (Rodrigues).
#[cfg(test)]
pub(crate) fn axis_angle(h: &Vec3, angle_rad: f64) -> Mat3 {
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(*h), angle_rad)
        .into_inner()
}

/// Wraps an angle into `(−π, π]`.
pub(crate) fn wrap_pi(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_unit(rng: &mut ChaCha8Rng) -> Vec3 {
        loop {
            let v = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            if v.norm() > 0.2 && v.norm() < 1.0 {
                return v.normalize();
            }
        }
    }

    fn random_rotation(rng: &mut ChaCha8Rng) -> Mat3 {
        axis_angle(&random_unit(rng), rng.random_range(-3.1..3.1))
    }

    #[test]
    fn m_rot_is_the_frame_rotation_of_eq_a2() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..50 {
            let h = random_unit(&mut rng);
            let a = rng.random_range(-7.0..7.0);
            let m = mat_from_rows(&m_rot(h.into(), a).unwrap());
            // A rotation, leaving h fixed, equal to the transpose of the active rotation.
            assert_relative_eq!(m * m.transpose(), Mat3::identity(), epsilon = 1e-12);
            assert_relative_eq!(m.determinant(), 1.0, epsilon = 1e-12);
            assert_relative_eq!(m * h, h, epsilon = 1e-12);
            assert_relative_eq!(m, axis_angle(&h, -a), epsilon = 1e-12);
        }
        assert!(m_rot([0.0, 0.0, 0.0], 0.1).is_err());
        assert!(m_rot([f64::NAN, 0.0, 1.0], 0.1).is_err());
    }

    #[test]
    fn closed_form_recovers_constructed_angles_including_past_180() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for i in 0..200 {
            let h = random_unit(&mut rng);
            let u = random_unit(&mut rng);
            let truth = std::f64::consts::PI * (-2.5 + 5.0 * f64::from(i) / 199.0);
            let w = axis_angle(&h, truth) * u;
            let sol = solve_hinge(&h, &u, &w);
            let expected_amp = 1.0 - h.dot(&u).powi(2);
            assert_relative_eq!(sol.amplitude, expected_amp, epsilon = 1e-12);
            if expected_amp > 1e-3 {
                assert!(wrap_pi(sol.alpha_rad - truth).abs() < 1e-9, "{} vs {}", sol.alpha_rad, truth);
            }
        }
    }

    #[test]
    fn closed_form_equals_numerical_minimum_of_eq_13() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..40 {
            let h2 = random_unit(&mut rng);
            let m12 = random_rotation(&mut rng);
            let up1 = random_unit(&mut rng);
            // The measured up2 is off the hinge circle (inclination errors), so ε > 0 at the optimum.
            let knee = rng.random_range(-3.0..3.0);
            let noise = axis_angle(&random_unit(&mut rng), 0.05);
            let up2 = noise * axis_angle(&h2, -knee) * m12 * up1;
            let rows = mat_to_rows(&m12);
            let sol = solve_hinge(&h2, &(m12 * up1), &up2);
            if sol.amplitude < 0.05 {
                continue;
            }
            // Dense scan of eq. 13 with M_ROT of eq. A2, then golden-section refinement.
            let eps = |d: f64| error_angle(up1.into(), up2.into(), &rows, h2.into(), d).unwrap();
            let n = 3600;
            let (mut best, mut best_e) = (0.0, f64::INFINITY);
            for k in 0..n {
                let d = -std::f64::consts::PI + std::f64::consts::TAU * f64::from(k) / f64::from(n);
                let e = eps(d);
                if e < best_e {
                    best = d;
                    best_e = e;
                }
            }
            let (mut a, mut b) = (best - 0.002, best + 0.002);
            let g = 0.5 * (5f64.sqrt() - 1.0);
            for _ in 0..80 {
                let (c, d) = (b - g * (b - a), a + g * (b - a));
                if eps(c) < eps(d) { b = d } else { a = c }
            }
            let numeric = 0.5 * (a + b);
            // Δα that minimises ε is −α of the closed form (M_ROT is the frame rotation).
            assert!(wrap_pi(numeric + sol.alpha_rad).abs() < 1e-6, "numeric {numeric}, closed {}", sol.alpha_rad);
            assert!(eps(-sol.alpha_rad) <= best_e + 1e-12);
        }
    }

    #[test]
    fn gravity_along_hinge_has_zero_amplitude() {
        let h = Vec3::new(0.0, 1.0, 0.0);
        let sol = solve_hinge(&h, &h, &h);
        assert!(sol.amplitude < 1e-12);
        let near = Vec3::new(0.01, 1.0, 0.0).normalize();
        let sol = solve_hinge(&h, &near, &near);
        assert!(sol.amplitude < 1e-3 && sol.amplitude > 0.0);
    }
}
