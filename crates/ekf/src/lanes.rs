//! Several recordings through the causal filter at once, one per SIMD lane.
//!
//! One 14-state filter step is a chain of short dependent operations on small matrices, which
//! leaves most of a vector unit idle. Four independent recordings stepped together fill it:
//! every scalar operation of [`Ekf::step`] becomes one operation on four lanes, in the same
//! order (only products by an exact zero are left out), so each lane's results are those of
//! [`Ekf::step`] on its own recording, value for value. What the common path does not cover (the first sample, missing, saturated or invalid
//! readings, bad time steps and gaps, sequence switches, covariance checks and repairs) a lane
//! hands to its own scalar [`Ekf`] for that sample and takes the state back afterwards.
//!
//! [`incline_many`] is the entry point: the outputs of each recording equal [`crate::incline`]'s.

// Index loops say which element meets which, as the scalar filter's do; `!(a < b)` is true for
// NaN, as the scalar filter's tests are.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use crate::batch::{check_inputs, first_sample, initial_conditions, run_from, start_filter, InitialConditions};
use crate::error::{Error, Result};
use crate::euler::{Sequence, Trig};
use crate::filter::{idx, make_output, wrap_pi, Ekf, Flags, Output, StepCache, N_STATES};
use crate::params::{AngleIntegration, Params};
use crate::trig::{sin_cos_lanes, Arith};

/// Recordings stepped together.
pub const LANES: usize = 4;
const N: usize = N_STATES;
/// The most scalar updates in one sample: three gyro, three rest, three accelerometer.
const MAX_UPDATES: usize = 9;

/// One `f64` per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct V(pub(crate) [f64; LANES]);

/// One flag per lane.
type Mask = [bool; LANES];

impl V {
    #[inline(always)]
    pub(crate) fn splat(v: f64) -> V {
        V([v; LANES])
    }
    #[inline(always)]
    fn zip(self, o: V, f: impl Fn(f64, f64) -> f64) -> V {
        let mut r = self;
        for i in 0..LANES {
            r.0[i] = f(self.0[i], o.0[i]);
        }
        r
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> V {
        let mut r = self;
        for i in 0..LANES {
            r.0[i] = f(self.0[i]);
        }
        r
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl std::ops::$tr for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                self.zip(o, #[inline(always)] |a, b| a $op b)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl std::ops::Neg for V {
    type Output = V;
    #[inline(always)]
    fn neg(self) -> V {
        self.map(#[inline(always)] |a| -a)
    }
}

impl Arith for V {
    #[inline(always)]
    fn c(v: f64) -> V {
        V::splat(v)
    }
}

/// `c = P hᵀ − Σₘ κₘcₘ (cₘ·h)` over the `NP` pending updates, each element summed in the
/// filter's order (the h terms, then the corrections) and kept in a register meanwhile.
#[inline(always)]
fn gain_vector<const K: usize, const NP: usize>(p: &[[V; N]; N], pend: &PendV, h: &[(usize, V); K]) -> [V; N] {
    let t: [V; NP] = build(#[inline(always)] |m| {
        let cm = &pend.c[m];
        let mut acc = h[0].1 * cm[h[0].0];
        for &(j, hj) in &h[1..] {
            acc = acc + hj * cm[j];
        }
        acc
    });
    build(#[inline(always)] |i| {
        let mut acc = s(0.0);
        for &(j, hj) in h {
            acc = acc + hj * p[j][i];
        }
        for m in 0..NP {
            acc = acc - pend.kc[m][i] * t[m];
        }
        acc
    })
}

/// A value to fill arrays with before they are written.
trait Zero: Copy {
    fn zero() -> Self;
}
impl Zero for V {
    #[inline(always)]
    fn zero() -> V {
        V::splat(0.0)
    }
}
impl Zero for bool {
    #[inline(always)]
    fn zero() -> bool {
        false
    }
}
impl<T: Zero, const K: usize> Zero for [T; K] {
    #[inline(always)]
    fn zero() -> [T; K] {
        [T::zero(); K]
    }
}

/// `[f(0), f(1), …]`, inlined: `std::array::from_fn` may stay out of line, and so outside the
/// AVX2 code the lanes are compiled into.
#[inline(always)]
fn build<T: Zero, const M: usize>(f: impl Fn(usize) -> T) -> [T; M] {
    let mut a = [T::zero(); M];
    for (i, v) in a.iter_mut().enumerate() {
        *v = f(i);
    }
    a
}

#[inline(always)]
fn sel(m: Mask, a: V, b: V) -> V {
    let mut r = b;
    for i in 0..LANES {
        if m[i] {
            r.0[i] = a.0[i];
        }
    }
    r
}
#[inline(always)]
fn and(a: Mask, b: Mask) -> Mask {
    build(#[inline(always)] |i| a[i] & b[i])
}
#[inline(always)]
fn any(m: Mask) -> bool {
    m.iter().any(|&b| b)
}
#[inline(always)]
fn s(v: f64) -> V {
    V::splat(v)
}

/// Sines and cosines of roll and pitch, per lane.
#[derive(Clone, Copy, Debug)]
struct TrigV {
    sf: V,
    cf: V,
    st: V,
    ct: V,
}

impl TrigV {
    #[inline(always)]
    fn new(roll: V, pitch: V) -> TrigV {
        let (sf, cf) = sin_cos_lanes(roll);
        let (st, ct) = sin_cos_lanes(pitch);
        TrigV { sf, cf, st, ct }
    }
    fn lane(&self, l: usize) -> Trig {
        Trig { sf: self.sf.0[l], cf: self.cf.0[l], st: self.st.0[l], ct: self.ct.0[l] }
    }
    fn set_lane(&mut self, l: usize, t: &Trig) {
        self.sf.0[l] = t.sf;
        self.cf.0[l] = t.cf;
        self.st.0[l] = t.st;
        self.ct.0[l] = t.ct;
    }
}

/// The lanes' Euler sequences: all the same (the usual case, one set of formulas), or mixed
/// (both sets, each lane taking its own).
#[derive(Clone, Copy)]
enum Seqs {
    All(Sequence),
    Mixed(Mask),
}

impl Seqs {
    fn of(seq: &[Sequence; LANES]) -> Seqs {
        if seq.iter().all(|&q| q == seq[0]) {
            Seqs::All(seq[0])
        } else {
            Seqs::Mixed(build(#[inline(always)] |i| seq[i] == Sequence::E312))
        }
    }
    /// `f` for each lane's sequence.
    #[inline(always)]
    fn each<const K: usize>(self, f: impl Fn(Sequence) -> [V; K]) -> [V; K] {
        match self {
            Seqs::All(q) => f(q),
            Seqs::Mixed(is312) => {
                let a = f(Sequence::E321);
                let b = f(Sequence::E312);
                build(#[inline(always)] |k| sel(is312, b[k], a[k]))
            }
        }
    }
}

/// Euler rates `(φ̇, θ̇, ψ̇)`, as [`crate::euler::euler_rates_trig`].
#[inline(always)]
fn rates(seq: Sequence, w: &[V; 3], t: &TrigV) -> [V; 3] {
    let TrigV { sf, cf, st, ct } = *t;
    match seq {
        Sequence::E321 => {
            let q = w[1] * sf + w[2] * cf;
            [w[0] + q * st / ct, w[1] * cf - w[2] * sf, q / ct]
        }
        Sequence::E312 => {
            let q = -w[0] * st + w[2] * ct;
            let psi_dot = q / cf;
            [w[0] * ct + w[2] * st, w[1] - psi_dot * sf, psi_dot]
        }
    }
}

/// The Jacobians of [`crate::euler::euler_rates_jacobian_trig`], `je` (2×2) then `jw` (2×3),
/// row-major.
#[inline(always)]
fn rates_jacobian(seq: Sequence, w: &[V; 3], t: &TrigV) -> [V; 10] {
    let TrigV { sf, cf, st, ct } = *t;
    let (zero, one) = (s(0.0), s(1.0));
    match seq {
        Sequence::E321 => {
            let tt = st / ct;
            let q = w[1] * sf + w[2] * cf;
            let dq = w[1] * cf - w[2] * sf;
            [dq * tt, q / (ct * ct), -q, zero, one, sf * tt, cf * tt, zero, cf, -sf]
        }
        Sequence::E312 => {
            let tf = sf / cf;
            let q = -w[0] * st + w[2] * ct;
            let p = w[0] * ct + w[2] * st;
            [zero, q, -q / (cf * cf), p * tf, ct, zero, st, st * tf, one, -ct * tf]
        }
    }
}

/// `A·B` for small row-major matrices, summed as nalgebra does (left to right over k).
#[inline(always)]
fn mm<const R: usize, const K: usize, const C: usize>(a: &[[V; K]; R], b: &[[V; C]; K]) -> [[V; C]; R] {
    build(#[inline(always)] |i| {
        build(#[inline(always)] |j| {
            let mut acc = a[i][0] * b[0][j];
            for k in 1..K {
                acc = acc + a[i][k] * b[k][j];
            }
            acc
        })
    })
}

#[inline(always)]
fn mv<const R: usize, const K: usize>(a: &[[V; K]; R], x: &[V; K]) -> [V; R] {
    build(#[inline(always)] |i| {
        let mut acc = a[i][0] * x[0];
        for k in 1..K {
            acc = acc + a[i][k] * x[k];
        }
        acc
    })
}

#[inline(always)]
fn scale<const R: usize, const C: usize>(a: &[[V; C]; R], k: V) -> [[V; C]; R] {
    build(#[inline(always)] |i| build(#[inline(always)] |j| a[i][j] * k))
}

#[inline(always)]
fn plus<const R: usize, const C: usize>(a: &[[V; C]; R], b: &[[V; C]; R]) -> [[V; C]; R] {
    build(#[inline(always)] |i| build(#[inline(always)] |j| a[i][j] + b[i][j]))
}

#[inline(always)]
fn eye<const R: usize>() -> [[V; R]; R] {
    build(#[inline(always)] |i| build(#[inline(always)] |j| s(if i == j { 1.0 } else { 0.0 })))
}

/// `[v]×` as nalgebra's `cross_matrix`.
#[inline(always)]
fn cross(v: &[V; 3]) -> [[V; 3]; 3] {
    let z = s(0.0);
    [[z, -v[2], v[1]], [v[2], z, -v[0]], [-v[1], v[0], z]]
}

/// The seq-dependent part of [`crate::euler::specific_force_trig`]: `m` (9, row-major),
/// `∂f/∂φ` (3) and `∂f/∂θ` (3), for `b = R_zᵀ (a + g e_z)`.
#[inline(always)]
fn force_parts(seq: Sequence, t: &TrigV, b: &[V; 3]) -> [V; 15] {
    let TrigV { sf, cf, st, ct } = *t;
    let (z, o) = (s(0.0), s(1.0));
    let rxt = [[o, z, z], [z, cf, sf], [z, -sf, cf]];
    let ryt = [[ct, z, -st], [z, o, z], [st, z, ct]];
    let dxt = [[z, z, z], [z, -sf, cf], [z, -cf, -sf]];
    let dyt = [[-st, z, -ct], [z, z, z], [ct, z, -st]];
    let (m, d_roll, d_pitch) = match seq {
        Sequence::E321 => (mm(&rxt, &ryt), mv(&mm(&dxt, &ryt), b), mv(&mm(&rxt, &dyt), b)),
        Sequence::E312 => (mm(&ryt, &rxt), mv(&mm(&ryt, &dxt), b), mv(&mm(&dyt, &rxt), b)),
    };
    [
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2], d_roll[0], d_roll[1], d_roll[2], d_pitch[0],
        d_pitch[1], d_pitch[2],
    ]
}

/// Constants of the parameters.
struct Ctx {
    max_step_s: f64,
    max_gap_s: f64,
    gyro_range: f64,
    accel_range: f64,
    accel_small2: f64,
    gravity: f64,
    gyro_var: f64,
    accel_var: f64,
    adapt_s: f64,
    gate: f64,
    reject: f64,
    rest_min_s: f64,
    rest_gyro_dev: f64,
    rest_accel_dev: f64,
    rest_gyro_max: f64,
    rest_var: f64,
    switch_rad: f64,
}

impl Ctx {
    fn new(e: &Ekf) -> Ctx {
        let p = &e.params;
        Ctx {
            max_step_s: p.max_step_s,
            max_gap_s: p.max_gap_s,
            gyro_range: e.derived.gyro_range_rad_s,
            accel_range: e.derived.accel_range_m_s2,
            accel_small2: (1e-3 * p.gravity_m_s2).powi(2),
            gravity: p.gravity_m_s2,
            gyro_var: e.derived.gyro_var,
            accel_var: e.derived.accel_var,
            adapt_s: p.accel_noise_adapt_s,
            gate: p.outlier_gate_sigma,
            reject: p.outlier_reject_sigma,
            rest_min_s: p.rest_min_s,
            rest_gyro_dev: p.rest_gyro_dev_rad_s,
            rest_accel_dev: p.rest_accel_dev_m_s2,
            rest_gyro_max: p.rest_gyro_max_rad_s,
            rest_var: p.rest_rate_std_rad_s.powi(2),
            switch_rad: e.derived.switch_rad,
        }
    }

    /// Whether a sample takes the common path: a normal time step and every reading usable.
    #[inline(always)]
    fn common(&self, dt_s: f64, gyro: &[f64; 3], accel: &[f64; 3]) -> bool {
        let a2 = accel[0] * accel[0] + accel[1] * accel[1] + accel[2] * accel[2];
        dt_s.is_finite()
            && dt_s > 0.0
            && dt_s <= self.max_gap_s
            && dt_s <= self.max_step_s
            && gyro.iter().all(|v| v.is_finite() && v.abs() < self.gyro_range)
            && accel.iter().all(|v| v.is_finite() && v.abs() < self.accel_range)
            && !(a2 < self.accel_small2)
    }
}

/// [`StepCache`] per lane.
#[derive(Clone, Copy)]
struct CacheV {
    dt: V,
    ea: V,
    ew: V,
    eg: V,
    gamma: V,
    q_acc: V,
    q_rate: V,
    q_bias: V,
}

impl CacheV {
    fn set_lane(&mut self, l: usize, c: &StepCache) {
        (self.dt.0[l], self.ea.0[l], self.ew.0[l], self.eg.0[l]) = (c.dt_s, c.ea, c.ew, c.eg);
        (self.gamma.0[l], self.q_acc.0[l], self.q_rate.0[l], self.q_bias.0[l]) = (c.gamma, c.q_acc, c.q_rate, c.q_bias);
    }

    fn lane(&self, l: usize) -> StepCache {
        StepCache {
            dt_s: self.dt.0[l],
            ea: self.ea.0[l],
            ew: self.ew.0[l],
            eg: self.eg.0[l],
            gamma: self.gamma.0[l],
            q_acc: self.q_acc.0[l],
            q_rate: self.q_rate.0[l],
            q_bias: self.q_bias.0[l],
        }
    }
}

/// The deferred scalar updates, per lane (an update a lane does not take has κ = 0 there).
struct PendV {
    c: [[V; N]; MAX_UPDATES],
    kc: [[V; N]; MAX_UPDATES],
    kappa: [V; MAX_UPDATES],
    n: usize,
}

/// Four filters' state, lane by lane.
struct Pack {
    x: [V; N],
    /// Column-major, `p[col][row]`, exactly symmetric as the filter's.
    p: [[V; N]; N],
    yaw: V,
    /// Of the angles in `x`.
    trig: TrigV,
    seq: [Sequence; LANES],
    checks: [u32; LANES],
    innov_ms: [V; 3],
    last_dt: V,
    gyro_lp: [V; 3],
    accel_lp: [V; 3],
    still_for: V,
    primed: Mask,
    cache: CacheV,
    fp: [[V; N]; N],
    pend: PendV,
}

/// How a scalar update's measurement variance is found.
#[derive(Clone, Copy)]
enum Var {
    Fixed(f64),
    Accel(usize),
}

impl Pack {
    fn new() -> Box<Pack> {
        let z = s(0.0);
        let zn = [z; N];
        Box::new(Pack {
            x: zn,
            p: [zn; N],
            yaw: z,
            trig: TrigV { sf: z, cf: s(1.0), st: z, ct: s(1.0) },
            seq: [Sequence::E321; LANES],
            checks: [0; LANES],
            innov_ms: [z; 3],
            last_dt: z,
            gyro_lp: [z; 3],
            accel_lp: [z; 3],
            still_for: z,
            primed: [false; LANES],
            cache: CacheV { dt: s(f64::NAN), ea: z, ew: z, eg: z, gamma: z, q_acc: z, q_rate: z, q_bias: z },
            fp: [zn; N],
            pend: PendV { c: [zn; MAX_UPDATES], kc: [zn; MAX_UPDATES], kappa: [z; MAX_UPDATES], n: 0 },
        })
    }

    /// Take lane `l` from a filter.
    fn load(&mut self, l: usize, e: &Ekf) {
        for i in 0..N {
            self.x[i].0[l] = e.x[i];
        }
        let p = &e.p.data.0;
        for c in 0..N {
            for r in 0..N {
                self.p[c][r].0[l] = p[c][r];
            }
        }
        self.yaw.0[l] = e.yaw_rad;
        self.seq[l] = e.seq;
        self.checks[l] = e.samples_since_check;
        for k in 0..3 {
            self.innov_ms[k].0[l] = e.accel_innov_ms[k];
            self.gyro_lp[k].0[l] = e.rest.gyro_lp[k];
            self.accel_lp[k].0[l] = e.rest.accel_lp[k];
        }
        self.last_dt.0[l] = e.last_dt_s;
        self.still_for.0[l] = e.rest.still_for_s;
        self.primed[l] = e.rest.primed;
        self.cache.set_lane(l, &e.step_cache);
        let (roll, pitch) = (e.x[idx::ROLL], e.x[idx::PITCH]);
        let (r0, p0, t0) = e.trig_cache;
        let t = if r0 == roll && p0 == pitch { t0 } else { Trig::new(roll, pitch) };
        self.trig.set_lane(l, &t);
    }

    /// Give lane `l` back to a filter (made with the same parameters and initialised).
    fn store(&self, l: usize, e: &mut Ekf) {
        for i in 0..N {
            e.x[i] = self.x[i].0[l];
        }
        let p = &mut e.p.data.0;
        for c in 0..N {
            for r in 0..N {
                p[c][r] = self.p[c][r].0[l];
            }
        }
        e.yaw_rad = self.yaw.0[l];
        e.seq = self.seq[l];
        e.samples_since_check = self.checks[l];
        for k in 0..3 {
            e.accel_innov_ms[k] = self.innov_ms[k].0[l];
            e.rest.gyro_lp[k] = self.gyro_lp[k].0[l];
            e.rest.accel_lp[k] = self.accel_lp[k].0[l];
        }
        e.last_dt_s = self.last_dt.0[l];
        e.rest.still_for_s = self.still_for.0[l];
        e.rest.primed = self.primed[l];
        e.step_cache = self.cache.lane(l);
        e.trig_cache = (self.x[idx::ROLL].0[l], self.x[idx::PITCH].0[l], self.trig.lane(l));
    }

    /// Lane `l`'s output from the state.
    fn output(&self, l: usize, flags: Flags) -> Output {
        let x = |i: usize| self.x[i].0[l];
        let angle_cov = [self.p[idx::ROLL][idx::ROLL].0[l], self.p[idx::PITCH][idx::ROLL].0[l], self.p[idx::PITCH][idx::PITCH].0[l]];
        let bias = [x(idx::BIAS), x(idx::BIAS + 1), x(idx::BIAS + 2)];
        let rate = [x(idx::RATE), x(idx::RATE + 1), x(idx::RATE + 2)];
        make_output(self.seq[l], x(idx::ROLL), x(idx::PITCH), angle_cov, bias, rate, self.yaw.0[l], &self.trig.lane(l), flags)
    }

    /// [`Ekf::predict_to`] then [`Ekf::update`]'s mid-step form, for every lane, as
    /// [`Ekf::step`] does for a sample on the common path with `angle_integration = "latest"`.
    /// Returns each lane's flags.
    #[inline(always)]
    fn step(&mut self, ctx: &Ctx, params: &Params, dt: V, gyro: &[V; 3], accel: &[V; 3]) -> [u16; LANES] {
        let seqs = Seqs::of(&self.seq);
        // Per-step constants.
        for l in 0..LANES {
            if dt.0[l] != self.cache.dt.0[l] {
                self.cache.set_lane(l, &StepCache::new(params, dt.0[l]));
            }
        }
        self.last_dt = dt;
        self.predict(ctx, seqs, dt, gyro);
        self.update(ctx, seqs, dt * s(0.5), gyro, accel)
    }

    #[inline(always)]
    fn predict(&mut self, ctx: &Ctx, seqs: Seqs, dt: V, z: &[V; 3]) {
        let CacheV { ea, ew, eg, gamma, q_acc, q_rate, q_bias, .. } = self.cache;
        let x = &mut self.x;
        let (roll, pitch) = (x[idx::ROLL], x[idx::PITCH]);

        // The angle step (latest rule: the rate over the step is the next gyro sample less the
        // bias; its weight c of the rate state is 0).
        let c = 0.0;
        let wm: [V; 3] = build(#[inline(always)] |k| s(c) * x[idx::RATE + k] + s(1.0 - c) * (z[k] - x[idx::BIAS + k]));
        let t0 = self.trig;
        let [r1, p1, _] = seqs.each(#[inline(always)] |q| rates(q, &wm, &t0));
        let j0 = seqs.each(#[inline(always)] |q| rates_jacobian(q, &wm, &t0));
        let half = s(0.5) * dt;
        let th = TrigV::new(roll + half * r1, pitch + half * p1);
        let [roll_dot, pitch_dot, yaw_dot] = seqs.each(#[inline(always)] |q| rates(q, &wm, &th));
        let jh = seqs.each(#[inline(always)] |q| rates_jacobian(q, &wm, &th));
        let je0 = [[j0[0], j0[1]], [j0[2], j0[3]]];
        let jw0 = [[j0[4], j0[5], j0[6]], [j0[7], j0[8], j0[9]]];
        let jeh = [[jh[0], jh[1]], [jh[2], jh[3]]];
        let jwh = [[jh[4], jh[5], jh[6]], [jh[7], jh[8], jh[9]]];
        let fee = plus(&eye(), &scale(&mm(&jeh, &plus(&eye(), &scale(&je0, half))), dt));
        let d_wm = scale(&plus(&jwh, &scale(&mm(&jeh, &jw0), half)), dt);
        // ∂/∂ω is d_wm·c = 0 under the latest rule, and left out of F's angle rows.
        let feb = scale(&d_wm, s(c - 1.0));

        // State.
        for k in 0..3 {
            let v = x[idx::VEL + k];
            let a = x[idx::ACC + k];
            x[idx::VEL + k] = v + a * dt;
            x[idx::ACC + k] = a * ea - gamma * v;
            x[idx::RATE + k] = x[idx::RATE + k] * ew;
            x[idx::BIAS + k] = x[idx::BIAS + k] * eg;
        }
        x[idx::ROLL] = roll + roll_dot * dt;
        x[idx::PITCH] = pitch + pitch_dot * dt;
        self.yaw = wrap_lanes(self.yaw + yaw_dot * dt);

        // Covariance: X = F P by rows (P symmetric: its columns are its rows), then the lower
        // triangle of F Xᵀ, mirrored.
        let p = &mut self.p;
        let fp = &mut self.fp;
        for k in 0..3 {
            let (v, a, w, b) = (idx::VEL + k, idx::ACC + k, idx::RATE + k, idx::BIAS + k);
            for i in 0..N {
                let (xv, xa) = (p[v][i], p[a][i]);
                fp[v][i] = xv + dt * xa;
                fp[a][i] = ea * xa - gamma * xv;
                fp[w][i] = ew * p[w][i];
                fp[b][i] = eg * p[b][i];
            }
        }
        for r in 0..2 {
            let (e0, e1) = (fee[r][0], fee[r][1]);
            let (d0, d1, d2) = (feb[r][0], feb[r][1], feb[r][2]);
            for i in 0..N {
                fp[idx::ROLL + r][i] = e0 * p[idx::ROLL][i]
                    + e1 * p[idx::PITCH][i]
                    + d0 * p[idx::BIAS][i]
                    + d1 * p[idx::BIAS + 1][i]
                    + d2 * p[idx::BIAS + 2][i];
            }
        }
        for col in 0..N {
            let u = &fp[col];
            let out = &mut p[col];
            for k in 0..3 {
                let (v, a, w, b) = (idx::VEL + k, idx::ACC + k, idx::RATE + k, idx::BIAS + k);
                if v >= col {
                    out[v] = u[v] + dt * u[a];
                }
                if a >= col {
                    out[a] = ea * u[a] - gamma * u[v];
                }
                if w >= col {
                    out[w] = ew * u[w];
                }
                if b >= col {
                    out[b] = eg * u[b];
                }
            }
            for r in 0..2 {
                let mut acc = fee[r][0] * u[idx::ROLL] + fee[r][1] * u[idx::PITCH];
                for k in 0..3 {
                    acc = acc + feb[r][k] * u[idx::BIAS + k];
                }
                out[idx::ROLL + r] = acc;
            }
        }
        for c in 0..N {
            for r in (c + 1)..N {
                p[r][c] = p[c][r];
            }
        }
        for (off, var) in [(idx::ACC, q_acc), (idx::RATE, q_rate), (idx::BIAS, q_bias)] {
            for k in 0..3 {
                p[off + k][off + k] = p[off + k][off + k] + var;
            }
        }
        // The gyro sample's noise in the angles, G σ² Gᵀ with G = −∂Δ/∂b.
        let gv = s(ctx.gyro_var);
        let qa: [[V; 2]; 2] = build(#[inline(always)] |r| {
            build(#[inline(always)] |c| (feb[r][0] * feb[c][0] + feb[r][1] * feb[c][1] + feb[r][2] * feb[c][2]) * gv)
        });
        for r in 0..2 {
            for c in 0..2 {
                p[idx::ROLL + c][idx::ROLL + r] = p[idx::ROLL + c][idx::ROLL + r] + qa[r][c];
            }
        }
    }

    #[inline(always)]
    fn update(&mut self, ctx: &Ctx, seqs: Seqs, half_step: V, gyro: &[V; 3], accel: &[V; 3]) -> [u16; LANES] {
        let mut flags = [0u16; LANES];
        let x0 = self.x;
        self.pend.n = 0;
        let all = [true; LANES];

        // Gyro: h = ω + b.
        for k in 0..3 {
            let h = [(idx::RATE + k, s(1.0)), (idx::BIAS + k, s(1.0))];
            let pred = x0[idx::RATE + k] + x0[idx::BIAS + k];
            let nu = gyro[k] - pred - self.lin_delta(&h, &x0);
            self.scalar_update(ctx, &h, nu, Var::Fixed(ctx.gyro_var), false, all, &mut flags);
        }

        // Rest: ω = 0.
        let rest = self.detect_rest(ctx, gyro, accel);
        if any(rest) {
            for (l, f) in flags.iter_mut().enumerate() {
                if rest[l] {
                    *f |= Flags::REST;
                }
            }
            for k in 0..3 {
                let h = [(idx::RATE + k, s(1.0))];
                let nu = -x0[idx::RATE + k] - self.lin_delta(&h, &x0);
                self.scalar_update(ctx, &h, nu, Var::Fixed(ctx.rest_var), false, rest, &mut flags);
            }
        }

        // Accelerometer, predicted at the middle of the step.
        let yaw = sin_cos_lanes(self.yaw);
        let t = TrigV::new(x0[idx::ROLL], x0[idx::PITCH]);
        let (sy, cy) = yaw;
        let (z, o) = (s(0.0), s(1.0));
        let rzt = [[cy, sy, z], [-sy, cy, z], [z, z, o]];
        let ap = [x0[idx::ACC] + z, x0[idx::ACC + 1] + z, x0[idx::ACC + 2] + s(ctx.gravity)];
        let b = mv(&rzt, &ap);
        let parts = seqs.each(#[inline(always)] |q| force_parts(q, &t, &b));
        let m = [[parts[0], parts[1], parts[2]], [parts[3], parts[4], parts[5]], [parts[6], parts[7], parts[8]]];
        let f = mv(&m, &b);
        let ja = mm(&m, &rzt);
        let je = [[parts[9], parts[12]], [parts[10], parts[13]], [parts[11], parts[14]]];
        let w: [V; 3] = build(#[inline(always)] |k| gyro[k] - x0[idx::BIAS + k]);
        let turn = plus(&eye(), &scale(&cross(&w), half_step));
        let jb = scale(&cross(&f), half_step);
        let f = mv(&turn, &f);
        let ja = mm(&turn, &ja);
        let je = mm(&turn, &je);
        for k in 0..3 {
            let h = [
                (idx::ACC, ja[k][0]),
                (idx::ACC + 1, ja[k][1]),
                (idx::ACC + 2, ja[k][2]),
                (idx::ROLL, je[k][0]),
                (idx::PITCH, je[k][1]),
                (idx::BIAS, jb[k][0]),
                (idx::BIAS + 1, jb[k][1]),
                (idx::BIAS + 2, jb[k][2]),
            ];
            let nu = accel[k] - f[k] - self.lin_delta(&h, &x0);
            self.scalar_update(ctx, &h, nu, Var::Accel(k), true, all, &mut flags);
        }
        self.fold();
        self.x[idx::ROLL] = wrap_lanes(self.x[idx::ROLL]);
        self.x[idx::PITCH] = wrap_lanes(self.x[idx::PITCH]);
        flags
    }

    /// `Σ h_j (x_j − x0_j)`.
    #[inline(always)]
    fn lin_delta<const K: usize>(&self, h: &[(usize, V); K], x0: &[V; N]) -> V {
        let mut acc = h[0].1 * (self.x[h[0].0] - x0[h[0].0]);
        for &(j, hj) in &h[1..] {
            acc = acc + hj * (self.x[j] - x0[j]);
        }
        acc
    }

    /// [`Ekf`]'s rest detector, per lane.
    #[inline(always)]
    fn detect_rest(&mut self, ctx: &Ctx, gyro: &[V; 3], accel: &[V; 3]) -> Mask {
        if ctx.rest_min_s <= 0.0 {
            self.still_for = s(0.0);
            return [false; LANES];
        }
        let primed = self.primed;
        let w = (self.last_dt / s(0.25)).map(#[inline(always)] |v| v.clamp(0.0, 1.0));
        let (mut dg, mut da, mut corrected, mut raw, mut an) = (s(0.0), s(0.0), s(0.0), s(0.0), s(0.0));
        for k in 0..3 {
            let glp = self.gyro_lp[k] + w * (gyro[k] - self.gyro_lp[k]);
            let alp = self.accel_lp[k] + w * (accel[k] - self.accel_lp[k]);
            self.gyro_lp[k] = sel(primed, glp, gyro[k]);
            self.accel_lp[k] = sel(primed, alp, accel[k]);
            let dgk = gyro[k] - glp;
            let dak = accel[k] - alp;
            dg = dg + dgk * dgk;
            da = da + dak * dak;
            let ck = gyro[k] - self.x[idx::BIAS + k];
            corrected = corrected + ck * ck;
            raw = raw + gyro[k] * gyro[k];
            an = an + accel[k] * accel[k];
        }
        let mut rest = [false; LANES];
        for l in 0..LANES {
            if !primed[l] {
                self.primed[l] = true;
                continue;
            }
            let still = dg.0[l].sqrt() < ctx.rest_gyro_dev
                && da.0[l].sqrt() < ctx.rest_accel_dev
                && corrected.0[l].min(raw.0[l]).sqrt() < ctx.rest_gyro_max
                && (an.0[l].sqrt() - ctx.gravity).abs() < ctx.rest_accel_dev;
            let sf = &mut self.still_for.0[l];
            *sf = if still { *sf + self.last_dt.0[l] } else { 0.0 };
            rest[l] = *sf >= ctx.rest_min_s;
        }
        rest
    }

    /// [`Ekf`]'s scalar update, per lane; lanes outside `on` are left as they were.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn scalar_update<const K: usize>(&mut self, ctx: &Ctx, h: &[(usize, V); K], nu: V, var: Var, gated: bool, on: Mask, flags: &mut [u16; LANES]) {
        let p = &self.p;
        let pend = &mut self.pend;
        let n = pend.n;
        let c = match n {
            0 => gain_vector::<K, 0>(p, pend, h),
            1 => gain_vector::<K, 1>(p, pend, h),
            2 => gain_vector::<K, 2>(p, pend, h),
            3 => gain_vector::<K, 3>(p, pend, h),
            4 => gain_vector::<K, 4>(p, pend, h),
            5 => gain_vector::<K, 5>(p, pend, h),
            6 => gain_vector::<K, 6>(p, pend, h),
            7 => gain_vector::<K, 7>(p, pend, h),
            _ => gain_vector::<K, 8>(p, pend, h),
        };
        let mut hph = h[0].1 * c[h[0].0];
        for &(j, hj) in &h[1..] {
            hph = hph + hj * c[j];
        }
        let nu_ok: Mask = build(#[inline(always)] |l| nu.0[l].is_finite());
        let var = match var {
            Var::Fixed(v) => s(v),
            Var::Accel(k) => {
                let r0 = s(ctx.accel_var);
                if ctx.adapt_s <= 0.0 {
                    r0
                } else {
                    let w = (self.last_dt / s(ctx.adapt_s)).map(#[inline(always)] |v| v.clamp(0.0, 1.0));
                    let ms = self.innov_ms[k];
                    let m = ms + w * (nu * nu - ms);
                    let upd = and(on, nu_ok);
                    self.innov_ms[k] = sel(upd, m, ms);
                    sel(nu_ok, r0.zip(m - hph, f64::max), r0)
                }
            }
        };
        let sv = hph + var;
        let mut apply: Mask = build(#[inline(always)] |l| on[l] && nu_ok[l] && sv.0[l].is_finite() && sv.0[l] > 0.0);
        let mut s_eff = sv;
        if gated {
            let m2 = nu * nu / sv;
            let g2 = ctx.gate * ctx.gate;
            let rej2 = ctx.reject * ctx.reject;
            let down = nu * nu / s(g2);
            for l in 0..LANES {
                if !apply[l] {
                    continue;
                }
                if m2.0[l] > rej2 {
                    flags[l] |= Flags::OUTLIER_REJECTED;
                    apply[l] = false;
                } else if m2.0[l] > g2 {
                    flags[l] |= Flags::OUTLIER_DOWNWEIGHTED;
                    s_eff.0[l] = down.0[l];
                }
            }
        }
        let gain = nu / s_eff;
        if apply.iter().all(|&a| a) {
            for i in 0..N {
                self.x[i] = self.x[i] + c[i] * gain;
            }
        } else {
            for i in 0..N {
                self.x[i] = sel(apply, self.x[i] + c[i] * gain, self.x[i]);
            }
        }
        let kappa = sel(apply, (s(2.0) * s_eff - sv) / (s_eff * s_eff), s(0.0));
        pend.c[n] = c;
        pend.kc[n] = build(#[inline(always)] |i| c[i] * kappa);
        pend.kappa[n] = kappa;
        pend.n = n + 1;
    }

    /// `P ← P − Σ dₘ dₘᵀ`, `dₘ = √κₘ·cₘ`, on the lower triangle, mirrored (each element sees
    /// the products of the filter's fold in the same order).
    #[inline(always)]
    fn fold(&mut self) {
        match self.pend.n {
            6 => self.fold_n::<6>(),
            9 => self.fold_n::<9>(),
            n => {
                for m in n..MAX_UPDATES {
                    // Updates no lane took: κ = 0 leaves every element as it is.
                    self.pend.c[m] = [s(0.0); N];
                    self.pend.kappa[m] = s(0.0);
                }
                self.fold_n::<MAX_UPDATES>()
            }
        }
        self.pend.n = 0;
    }

    #[inline(always)]
    fn fold_n<const M: usize>(&mut self) {
        let pend = &self.pend;
        // dₘ by state, so that element (i, j) reads two short rows.
        let mut d = [[s(0.0); M]; N];
        for m in 0..M {
            let sq = pend.kappa[m].map(f64::sqrt);
            for i in 0..N {
                d[i][m] = pend.c[m][i] * sq;
            }
        }
        let p = &mut self.p;
        for j in 0..N {
            let dj = d[j];
            for i in j..N {
                let di = &d[i];
                let mut acc = p[j][i];
                for m in 0..M {
                    acc = acc - di[m] * dj[m];
                }
                p[j][i] = acc;
                p[i][j] = acc;
            }
        }
    }

    /// Which lanes need the filter's own end of step: a sequence switch, a non-finite state, a
    /// covariance diagonal that is not positive and finite, or the periodic Cholesky test.
    #[inline(always)]
    fn needs_finish(&self, ctx: &Ctx) -> Mask {
        let mut m = [false; LANES];
        for l in 0..LANES {
            let singular = self.seq[l].singular_angle(self.x[idx::ROLL].0[l], self.x[idx::PITCH].0[l]);
            let mut ok = singular.abs() <= ctx.switch_rad && self.yaw.0[l].is_finite() && self.checks[l] + 1 < 256;
            for i in 0..N {
                let d = self.p[i][i].0[l];
                ok &= self.x[i].0[l].is_finite() & (d > 0.0) & (d < f64::INFINITY);
            }
            m[l] = !ok;
        }
        m
    }
}

/// [`wrap_pi`] per lane (lanes already in (−π, π] are left untouched, as it leaves them).
#[inline(always)]
fn wrap_lanes(a: V) -> V {
    use std::f64::consts::PI;
    let mut r = a;
    for i in 0..LANES {
        let v = a.0[i];
        if v > PI || v <= -PI {
            r.0[i] = wrap_pi(v);
        }
    }
    r
}

/// One recording for [`incline_many`]: as the arguments of [`crate::incline`].
#[derive(Debug, Clone, Copy)]
pub struct Recording<'a> {
    /// Sample times, s, finite and strictly increasing.
    pub t_s: &'a [f64],
    /// Gyro, rad/s, sensor frame.
    pub gyro_rad_s: &'a [[f64; 3]],
    /// Accelerometer, m/s², sensor frame.
    pub accel_m_s2: &'a [[f64; 3]],
}

/// Run the causal inclination filter over several recordings, [`LANES`] at a time on one core.
///
/// The outputs of each recording are those of [`crate::incline`] on it, value for value; only
/// the work is shared. A recording that [`crate::incline`] would refuse makes the whole call fail
/// with [`Error::InRecording`] naming it (before any output). With parameters other than the
/// default `angle_integration = "latest"`, the recordings are run one after the other.
pub fn incline_many(recordings: &[Recording<'_>], params: &Params) -> Result<Vec<Vec<Output>>> {
    let mut out: Vec<Vec<Output>> = recordings.iter().map(#[inline(always)] |r| Vec::with_capacity(r.t_s.len())).collect();
    incline_many_into(recordings, params, |k, o| out[k].push(o))?;
    Ok(out)
}

/// [`incline_many`], handing each output to `sink` with its recording's index instead of
/// collecting them. Each recording's outputs arrive in order; recordings interleave (the
/// longest are started first).
pub fn incline_many_into(recordings: &[Recording<'_>], params: &Params, mut sink: impl FnMut(usize, Output)) -> Result<()> {
    many_into(recordings, params, &mut sink)
}

/// [`incline_many_into`] with the sink behind a pointer, so that the lanes are compiled once,
/// here, and not again for every sink of every crate that calls them.
pub(crate) fn many_into(recordings: &[Recording<'_>], params: &Params, sink: &mut dyn FnMut(usize, Output)) -> Result<()> {
    let template = Ekf::new(params.clone())?;
    let mut starts: Vec<Option<InitialConditions>> = Vec::with_capacity(recordings.len());
    for (k, r) in recordings.iter().enumerate() {
        let wrap = |e: Error| Error::InRecording { index: k, source: Box::new(e) };
        check_inputs(r.t_s, r.gyro_rad_s, r.accel_m_s2).map_err(wrap)?;
        starts.push(if r.t_s.is_empty() { None } else { Some(initial_conditions(r.t_s, r.gyro_rad_s, r.accel_m_s2, params).map_err(wrap)?) });
    }
    if params.angle_integration != AngleIntegration::Latest {
        for (k, r) in recordings.iter().enumerate() {
            crate::incline_into(r.t_s, r.gyro_rad_s, r.accel_m_s2, params, |o| sink(k, o))?;
        }
        return Ok(());
    }
    #[cfg(target_arch = "x86_64")]
    {
        if crate::simd::uses_avx2() {
            // SAFETY: `run_avx2` only requires AVX2, which the CPU was just seen to have.
            #[allow(unsafe_code)]
            unsafe {
                run_avx2(recordings, &starts, params, &template, sink)
            };
            return Ok(());
        }
    }
    run(recordings, &starts, params, &template, sink);
    Ok(())
}

/// [`run`] compiled for AVX2: the same operations in the same order (no FMA contraction).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(unsafe_code)]
unsafe fn run_avx2(recs: &[Recording<'_>], starts: &[Option<InitialConditions>], params: &Params, template: &Ekf, sink: &mut dyn FnMut(usize, Output)) {
    run(recs, starts, params, template, sink)
}

/// Sample `i` (after the first) of a recording as [`Ekf::step`] takes it.
#[inline(always)]
fn sample(r: &Recording<'_>, i: usize) -> (f64, [f64; 3], [f64; 3]) {
    (r.t_s[i] - r.t_s[i - 1], r.gyro_rad_s[i], r.accel_m_s2[i])
}

/// What a lane is doing.
#[derive(Clone, Copy)]
struct Slot {
    rec: usize,
    next: usize,
}

#[inline(always)]
fn run(recs: &[Recording<'_>], starts: &[Option<InitialConditions>], params: &Params, template: &Ekf, sink: &mut dyn FnMut(usize, Output)) {
    let ctx = Ctx::new(template);
    let mut pack = Pack::new();
    let mut engines: Vec<Ekf> = (0..LANES).map(#[inline(always)] |_| template.clone()).collect();
    // Longest first, so that the lanes run out of work as late and as evenly as they can.
    let mut order: Vec<usize> = (0..recs.len()).filter(|&k| starts[k].is_some()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(recs[k].t_s.len()));
    let mut queue = order.into_iter();
    let mut slots: [Option<Slot>; LANES] = [None; LANES];
    // A lane with nothing to do steps a still sensor, whose outputs nobody reads.
    let idle_gyro = [0.0; 3];
    let idle_accel = [0.0, 0.0, params.gravity_m_s2];
    let idle_dt = 0.01f64.min(params.max_step_s);

    // Start a recording in lane `l`: its first sample through the filter, as `incline` does.
    let start = |l: usize, k: usize, pack: &mut Pack, engine: &mut Ekf, sink: &mut dyn FnMut(usize, Output)| -> Slot {
        let r = &recs[k];
        // Cannot fail: the parameters were validated and the initial conditions found above.
        *engine = start_filter(starts[k].as_ref().expect("only started with initial conditions"), params).expect("parameters already validated");
        sink(k, first_sample(engine, r.gyro_rad_s[0], r.accel_m_s2[0]));
        pack.load(l, engine);
        Slot { rec: k, next: 1 }
    };

    for l in 0..LANES {
        if let Some(k) = queue.next() {
            slots[l] = Some(start(l, k, &mut pack, &mut engines[l], sink));
        }
    }
    loop {
        // Lanes whose recording ended take the next one.
        for l in 0..LANES {
            while let Some(sl) = slots[l] {
                if sl.next < recs[sl.rec].t_s.len() {
                    break;
                }
                slots[l] = queue.next().map(#[inline(always)] |k| start(l, k, &mut pack, &mut engines[l], sink));
            }
        }
        let busy = slots.iter().filter(|s| s.is_some()).count();
        if busy == 0 {
            return;
        }
        if busy <= 2 {
            // Nothing left to start (the lanes were refilled above): the last one or two
            // recordings each through their own filter, which is faster than a pack half empty.
            for l in 0..LANES {
                let Some(sl) = slots[l] else { continue };
                let e = &mut engines[l];
                pack.store(l, e);
                let (r, i) = (&recs[sl.rec], sl.next);
                run_from(e, Some(r.t_s[i - 1]), &r.t_s[i..], &r.gyro_rad_s[i..], &r.accel_m_s2[i..], &mut |o| sink(sl.rec, o));
            }
            return;
        }

        // One sample per lane.
        let mut dt = s(idle_dt);
        let mut gyro = [s(0.0); 3];
        let mut accel = [s(0.0); 3];
        let mut own = [false; LANES];
        for l in 0..LANES {
            let (d, g, a) = match slots[l] {
                Some(sl) => sample(&recs[sl.rec], sl.next),
                None => (idle_dt, idle_gyro, idle_accel),
            };
            let common = ctx.common(d, &g, &a);
            let (d, g, a) = if common {
                (d, g, a)
            } else {
                // This sample goes through the lane's own filter; the pack steps a still one.
                own[l] = true;
                pack.store(l, &mut engines[l]);
                (idle_dt, idle_gyro, idle_accel)
            };
            dt.0[l] = d;
            for k in 0..3 {
                gyro[k].0[l] = g[k];
                accel[k].0[l] = a[k];
            }
        }
        let flags = pack.step(&ctx, params, dt, &gyro, &accel);
        let finish = pack.needs_finish(&ctx);
        let t = TrigV::new(pack.x[idx::ROLL], pack.x[idx::PITCH]);
        pack.trig = t;
        for l in 0..LANES {
            let Some(sl) = slots[l].as_mut() else { continue };
            let r = &recs[sl.rec];
            let i = sl.next;
            sl.next += 1;
            let o = if own[l] {
                let e = &mut engines[l];
                let (d, g, a) = sample(r, i);
                let o = e.step(d, g, a);
                pack.load(l, e);
                o
            } else if finish[l] {
                let e = &mut engines[l];
                pack.store(l, e);
                let o = e.finish_step(Flags(flags[l]), r.accel_m_s2[i]);
                pack.load(l, e);
                o
            } else {
                pack.checks[l] += 1;
                pack.output(l, Flags(flags[l]))
            };
            sink(sl.rec, o);
        }
    }
}
