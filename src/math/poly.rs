//! Polynomials in power basis on `f64` and their sign on an interval.
//!
//! Why this module exists: the coverage solver (edge quadratics, the orientation
//! cubic) and the depth stage (crossings of two hit distances, degree ≤ 5) need the
//! *sign description* of a polynomial on an interval, robustly, without allocation.
//! It is pure numerics and touches nothing else.
//!
//! How roots are found:
//! * degree 1 and 2 in closed form; quadratics with the cancellation-free form
//!   `q = -(b + sign(b) √Δ) / 2`, roots `q / a` and `c / q`, and a discriminant
//!   computed with Kahan's FMA trick so it stays accurate when `b² ≈ 4ac`;
//! * higher degrees by Yuksel's method (HPG 2022): the interval is split at the
//!   sign changes of the derivative (found recursively), so every piece is monotone,
//!   and each piece whose end values have opposite signs gets one root by bracketed
//!   Newton (a Newton step that leaves the bracket becomes a bisection step), to full
//!   `f64` precision. No closed-form cubics.
//!
//! Exact-zero leading coefficients lower the degree. The sign of a monotone piece is
//! read from the values at its ends (critical points and interval ends), never from a
//! midpoint near a root.
//!
//! **Noise rule** (tangential roots): a value at a critical point or an interval end
//! whose magnitude is within the evaluation noise of the polynomial *at that point*
//! (`4 (deg + 1) ε Σ |c_i| |x|^i`, a bound on Horner's rounding error) counts as zero. So a double root, or a dip or bump whose depth is
//! indistinguishable from rounding, is a *touch*, not two sign changes: it creates no
//! sliver and drops no coverage; a root within noise of an interval end counts as being
//! at the end. The rule depends only on the coefficients, so two callers with the same
//! polynomial (the two triangles of a shared edge) get bit-identical answers.
//!
//! [`SignRuns`] is the result type: `[lo, hi]` cut where (and only where) the sign
//! changes. Sign 0 means "identically zero" (or non-finite coefficients) on the whole
//! interval.
//!
//! Size (about 900 lines of code, 300 of tests): one file on purpose. Evaluation with
//! its noise bound, the Bernstein bounds, the sign runs and the root isolation all
//! apply the one noise rule above through shared private helpers; split, those
//! helpers would become an interface that promises more than it should.

/// Up to degree 5 (depth crossings are `D_i N_j - D_j N_i`: cubic × quadratic).
pub const MAX_DEGREE: usize = 5;

/// Most coefficients a polynomial handled by the root finder may have.
pub const MAX_COEFFS: usize = MAX_DEGREE + 1;

/// `c[0] + c[1] x + ... + c[N-1] x^(N-1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poly<const N: usize> {
    pub c: [f64; N],
}

impl<const N: usize> Default for Poly<N> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<const N: usize> Poly<N> {
    /// The polynomial with coefficients `c` (`c[i]` multiplies `x^i`).
    pub const fn new(c: [f64; N]) -> Self {
        Self { c }
    }

    /// The zero polynomial.
    pub const fn zero() -> Self {
        Self { c: [0.0; N] }
    }

    /// Value at `x` (Horner; plain multiply-add, no `f64::mul_add`, which is a libm
    /// call on targets without FMA).
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let mut acc = 0.0f64;
        for i in (0..N).rev() {
            acc = acc * x + self.c[i];
        }
        acc
    }

    /// Value and first derivative at `x` (one Horner pass).
    #[inline]
    pub fn eval_with_derivative(&self, x: f64) -> (f64, f64) {
        let mut p = 0.0f64;
        let mut dp = 0.0f64;
        for i in (0..N).rev() {
            dp = dp * x + p;
            p = p * x + self.c[i];
        }
        (p, dp)
    }

    /// Degree, ignoring exact-zero leading coefficients; `None` for the zero
    /// polynomial.
    pub fn degree(&self) -> Option<usize> {
        (0..N).rev().find(|&i| self.c[i] != 0.0)
    }

    /// Whether every coefficient is exactly zero.
    pub fn is_zero(&self) -> bool {
        self.c.iter().all(|&x| x == 0.0)
    }

    /// Whether every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.c.iter().all(|x| x.is_finite())
    }

    /// The derivative (same storage size; the top coefficient becomes 0).
    pub fn derivative(&self) -> Self {
        let mut d = [0.0; N];
        for i in 1..N {
            d[i - 1] = self.c[i] * i as f64;
        }
        Self { c: d }
    }

    /// `-p`.
    pub fn neg(&self) -> Self {
        Self {
            c: self.c.map(|x| -x),
        }
    }

    /// `k p`.
    pub fn scale(&self, k: f64) -> Self {
        Self {
            c: self.c.map(|x| x * k),
        }
    }

    /// `p + q`.
    pub fn add(&self, other: &Self) -> Self {
        let mut c = self.c;
        for (a, b) in c.iter_mut().zip(other.c.iter()) {
            *a += *b;
        }
        Self { c }
    }

    /// `p - q`.
    pub fn sub(&self, other: &Self) -> Self {
        let mut c = self.c;
        for (a, b) in c.iter_mut().zip(other.c.iter()) {
            *a -= *b;
        }
        Self { c }
    }

    /// The same polynomial stored with `M >= N` coefficients.
    pub fn widen<const M: usize>(&self) -> Poly<M> {
        const { assert!(M >= N, "widen: M must be at least N") };
        let mut c = [0.0; M];
        c[..N].copy_from_slice(&self.c);
        Poly { c }
    }

    /// The product `p q`, stored with `R >= N + M - 1` coefficients (for example
    /// `Poly<4> × Poly<3> -> Poly<6>`: cubic × quadratic, degree 5).
    pub fn mul<const M: usize, const R: usize>(&self, other: &Poly<M>) -> Poly<R> {
        const { assert!(N >= 1 && M >= 1 && R + 1 >= N + M, "mul: R too small") };
        let mut c = [0.0; R];
        for i in 0..N {
            for j in 0..M {
                c[i + j] += self.c[i] * other.c[j];
            }
        }
        Poly { c }
    }

    /// `w -> p(alpha + beta w)`: re-parametrises `p` by an affine map, e.g. onto a
    /// sub-interval `[lo, hi]` with `alpha = lo`, `beta = hi - lo`.
    pub fn compose_affine(&self, alpha: f64, beta: f64) -> Self {
        // Horner in the polynomial ring: r = r * (alpha + beta w) + c_i.
        let mut r = [0.0; N];
        for i in (0..N).rev() {
            // r <- r * (alpha + beta w)
            let mut next = [0.0; N];
            for j in 0..N {
                if r[j] != 0.0 {
                    next[j] += r[j] * alpha;
                    if j + 1 < N {
                        next[j + 1] += r[j] * beta;
                    }
                }
            }
            next[0] += self.c[i];
            r = next;
        }
        Self { c: r }
    }

    /// `Σ |c_i| m^i` with `m = max(|lo|, |hi|)`: bounds `|p|` and the magnitude of the
    /// terms summed when evaluating anywhere on `[lo, hi]`.
    pub fn magnitude(&self, lo: f64, hi: f64) -> f64 {
        let m = lo.abs().max(hi.abs());
        let mut acc = 0.0;
        for i in (0..N).rev() {
            acc = acc * m + self.c[i].abs();
        }
        acc
    }

    /// Evaluation noise on `[lo, hi]`: a bound on the rounding error of [`Self::eval`]
    /// anywhere there (`4 N ε Σ|c_i| m^i`). (The root finder uses the same bound
    /// *locally*, at each point it evaluates; see the module docs.)
    pub fn noise(&self, lo: f64, hi: f64) -> f64 {
        4.0 * N as f64 * f64::EPSILON * self.magnitude(lo, hi)
    }

    /// Bernstein coefficients of `p` on `[lo, hi]` (degree `N - 1`): `p` lies in their
    /// convex hull there.
    pub fn bernstein(&self, lo: f64, hi: f64) -> [f64; N] {
        let q = if lo == 0.0 && hi == 1.0 {
            self.c
        } else {
            self.compose_affine(lo, hi - lo).c
        };
        let n = N.saturating_sub(1);
        let mut b = [0.0; N];
        // b_k = Σ_{i<=k} C(k,i)/C(n,i) q_i
        for (k, bk) in b.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (i, qi) in q.iter().enumerate().take(k + 1) {
                acc += bernstein_weight(n, k, i) * qi;
            }
            *bk = acc;
        }
        b
    }

    /// Conservative range `(min, max)` of `p` on `[lo, hi]`: the Bernstein hull widened
    /// by a rounding margin, so `min > 0` guarantees that every [`Self::eval`] on
    /// `[lo, hi]` is positive and above [`Self::noise`] (and so that [`Self::sign_runs`]
    /// returns one positive run).
    pub fn bounds(&self, lo: f64, hi: f64) -> (f64, f64) {
        if lo == 0.0 && hi == 1.0 {
            return self.bounds_unit();
        }
        let b = self.bernstein(lo, hi);
        let (mut mn, mut mx) = (f64::INFINITY, f64::NEG_INFINITY);
        for &x in &b {
            mn = mn.min(x);
            mx = mx.max(x);
        }
        let mag = self.magnitude(lo, hi) + self.magnitude(0.0, (hi - lo).abs() + lo.abs());
        let margin = 16.0 * N as f64 * f64::EPSILON * mag + f64::MIN_POSITIVE;
        (mn - margin, mx + margin)
    }

    /// [`Self::bounds`] on `[0, 1]` (the hot path of the coverage solver: no
    /// composition, weights from a table).
    #[inline]
    pub fn bounds_unit(&self) -> (f64, f64) {
        let n = N.saturating_sub(1);
        let (mut mn, mut mx) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut mag = 0.0;
        for k in 0..N {
            let mut acc = 0.0;
            for i in 0..=k {
                acc += bernstein_weight(n, k, i) * self.c[i];
            }
            mn = mn.min(acc);
            mx = mx.max(acc);
            mag += self.c[k].abs();
        }
        // Same margin as the general case with lo = 0, hi = 1 (two magnitudes).
        let margin = 16.0 * N as f64 * f64::EPSILON * (mag + mag) + f64::MIN_POSITIVE;
        (mn - margin, mx + margin)
    }

    /// [`Self::fixed_sign`] on `[0, 1]`.
    #[inline]
    pub fn fixed_sign_unit(&self) -> i8 {
        let (mn, mx) = self.bounds_unit();
        if mn > 0.0 {
            1
        } else if mx < 0.0 {
            -1
        } else {
            0
        }
    }

    /// `+1` or `-1` when [`Self::bounds`] prove that sign on all of `[lo, hi]`, else 0.
    pub fn fixed_sign(&self, lo: f64, hi: f64) -> i8 {
        let (mn, mx) = self.bounds(lo, hi);
        if mn > 0.0 {
            1
        } else if mx < 0.0 {
            -1
        } else {
            0
        }
    }

    /// The sign description of `p` on `[lo, hi]` (`lo < hi`); see [`SignRuns`].
    /// Degree at most [`MAX_DEGREE`] (checked at compile time).
    pub fn sign_runs(&self, lo: f64, hi: f64) -> SignRuns {
        self.sign_runs_with_noise(lo, hi, &[0.0; N])
    }

    /// [`Self::sign_runs`] for a polynomial whose coefficients are known only to
    /// `±coeff_noise[i]` (for example computed from geometry with cancellation): the
    /// noise rule then uses `Σ coeff_noise[i] |x|^i` on top of the evaluation noise, so
    /// a dip or bump that the coefficients cannot resolve is a touch.
    pub fn sign_runs_with_noise(&self, lo: f64, hi: f64, coeff_noise: &[f64; N]) -> SignRuns {
        const { assert!(N <= MAX_COEFFS, "sign_runs: degree above MAX_DEGREE") };
        let mut c = [0.0; MAX_COEFFS];
        c[..N].copy_from_slice(&self.c);
        let mut cn = [0.0; MAX_COEFFS];
        cn[..N].copy_from_slice(coeff_noise);
        if !self.is_finite() || !lo.is_finite() || !hi.is_finite() || lo >= hi {
            return SignRuns::constant(0, lo, hi);
        }
        let deg = match self.degree() {
            None => return SignRuns::constant(0, lo, hi),
            Some(d) => d,
        };
        if deg == 0 {
            return SignRuns::constant(sign(c[0]), lo, hi);
        }
        let s = self.fixed_sign(lo, hi);
        if s != 0 {
            return SignRuns::constant(s, lo, hi);
        }
        runs_rec(&c, &cn, deg, lo, hi)
    }

    /// The points of `(lo, hi)` where `p` changes sign, ascending (the interior
    /// breakpoints of [`Self::sign_runs`]). Even-multiplicity roots are not included.
    pub fn sign_change_roots(&self, lo: f64, hi: f64) -> Roots {
        let r = self.sign_runs(lo, hi);
        let mut out = Roots {
            x: [0.0; MAX_DEGREE],
            len: 0,
        };
        for &x in &r.breaks()[1..r.len()] {
            out.x[out.len] = x;
            out.len += 1;
        }
        out
    }
}

/// At most [`MAX_DEGREE`] roots, ascending, without allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roots {
    x: [f64; MAX_DEGREE],
    len: usize,
}

impl Roots {
    /// The roots, ascending.
    pub fn as_slice(&self) -> &[f64] {
        &self.x[..self.len]
    }
}

/// The sign of a polynomial on `[lo, hi]`: the interval cut at breakpoints
/// `lo = x0 < x1 < ... < xm = hi`, with a sign in `{-1, 0, +1}` on each open piece
/// `(x_i, x_{i+1})`. Breakpoints are exactly the points where the sign changes
/// (consecutive pieces have different signs). Sign 0 occurs only as the single piece
/// of an identically-zero (or non-finite) polynomial. Fixed capacity: at most
/// [`MAX_DEGREE`] + 1 pieces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignRuns {
    breaks: [f64; MAX_DEGREE + 2],
    signs: [i8; MAX_DEGREE + 1],
    len: u8,
}

impl SignRuns {
    /// One piece `[lo, hi]` of sign `s`.
    #[inline]
    pub fn constant(s: i8, lo: f64, hi: f64) -> Self {
        let mut breaks = [0.0; MAX_DEGREE + 2];
        breaks[0] = lo;
        breaks[1] = hi;
        let mut signs = [0; MAX_DEGREE + 1];
        signs[0] = s;
        Self {
            breaks,
            signs,
            len: 1,
        }
    }

    /// Number of pieces (`m >= 1`).
    #[allow(clippy::len_without_is_empty)]
    #[inline]
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// The `m + 1` breakpoints `x0 = lo, ..., xm = hi`.
    #[inline]
    pub fn breaks(&self) -> &[f64] {
        &self.breaks[..self.len as usize + 1]
    }

    /// The `m` signs, one per piece.
    #[inline]
    pub fn signs(&self) -> &[i8] {
        &self.signs[..self.len as usize]
    }

    /// The pieces as `(x_i, x_{i+1}, sign)`.
    pub fn pieces(&self) -> impl Iterator<Item = (f64, f64, i8)> + '_ {
        (0..self.len as usize).map(|i| (self.breaks[i], self.breaks[i + 1], self.signs[i]))
    }

    /// Breakpoint `i` (`0 <= i <= len()`).
    #[inline]
    pub fn break_at(&self, i: usize) -> f64 {
        self.breaks[i]
    }

    /// Sign of piece `i` (`0 <= i < len()`).
    #[inline]
    pub fn sign_of(&self, i: usize) -> i8 {
        self.signs[i]
    }

    /// The sign when it is the same on the whole interval.
    #[inline]
    pub fn single_sign(&self) -> Option<i8> {
        (self.len == 1).then_some(self.signs[0])
    }

    /// The sign on the piece containing `x` (the right-hand piece at a breakpoint).
    pub fn sign_at(&self, x: f64) -> i8 {
        let n = self.len as usize;
        let i = self.breaks[1..n].iter().take_while(|&&b| b <= x).count();
        self.signs[i]
    }

    /// The description of `-p`: same breakpoints, opposite signs.
    #[inline]
    pub fn negated(&self) -> Self {
        let mut r = *self;
        for s in r.signs.iter_mut() {
            *s = -*s;
        }
        r
    }
}

/// Builds [`SignRuns`] from consecutive pieces, merging equal signs and skipping
/// empty pieces. `UNKNOWN` pieces (both ends within noise) join a neighbour.
struct RunsBuilder {
    runs: SignRuns,
    /// Sign of the open (last) piece; `UNKNOWN` while not yet known.
    cur: i8,
    /// End of the open piece so far.
    end: f64,
}

const UNKNOWN: i8 = i8::MIN;

impl RunsBuilder {
    fn new(lo: f64) -> Self {
        let mut runs = SignRuns::constant(0, lo, lo);
        runs.len = 0;
        Self {
            runs,
            cur: UNKNOWN,
            end: lo,
        }
    }

    #[inline]
    fn push(&mut self, to: f64, s: i8) {
        if to.partial_cmp(&self.end) != Some(std::cmp::Ordering::Greater) {
            return;
        }
        if s == UNKNOWN || s == self.cur || self.cur == UNKNOWN {
            if self.cur == UNKNOWN {
                self.cur = s;
            }
            self.end = to;
            return;
        }
        // Sign change at self.end: close the open piece.
        let n = self.runs.len as usize;
        if n + 1 < MAX_DEGREE + 1 {
            self.runs.signs[n] = self.cur;
            self.runs.breaks[n + 1] = self.end;
            self.runs.len += 1;
        }
        // (If capacity ran out, which exact arithmetic excludes, the extra piece is
        // merged into the last one.)
        self.cur = s;
        self.end = to;
    }

    fn finish(mut self, hi: f64) -> SignRuns {
        let n = self.runs.len as usize;
        let s = if self.cur == UNKNOWN {
            // Every piece was within noise: not identically zero, so take + as a
            // convention (a polynomial indistinguishable from 0 everywhere).
            if n > 0 {
                self.runs.signs[n - 1]
            } else {
                1
            }
        } else {
            self.cur
        };
        if n > 0 && self.runs.signs[n - 1] == s {
            self.runs.breaks[n] = hi;
        } else {
            self.runs.signs[n] = s;
            self.runs.breaks[n + 1] = hi;
            self.runs.len += 1;
        }
        self.runs
    }
}

#[inline]
fn sign(x: f64) -> i8 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}

/// `C(k, i) / C(n, i)` for `n, k, i <= MAX_DEGREE` (computed at compile time).
const BERNSTEIN_WEIGHTS: [[[f64; MAX_COEFFS]; MAX_COEFFS]; MAX_COEFFS] = {
    const fn c(n: usize, k: usize) -> f64 {
        let mut r = 1.0;
        let mut i = 0;
        while i < k {
            r = r * (n - i) as f64 / (i + 1) as f64;
            i += 1;
        }
        r
    }
    let mut w = [[[0.0; MAX_COEFFS]; MAX_COEFFS]; MAX_COEFFS];
    let mut n = 0;
    while n < MAX_COEFFS {
        let mut k = 0;
        while k <= n {
            let mut i = 0;
            while i <= k {
                w[n][k][i] = c(k, i) / c(n, i);
                i += 1;
            }
            k += 1;
        }
        n += 1;
    }
    w
};

/// `C(k, i) / C(n, i)`: weight of power coefficient `i` in Bernstein coefficient `k`
/// of a degree-`n` polynomial on `[0, 1]`.
#[inline(always)]
fn bernstein_weight(n: usize, k: usize, i: usize) -> f64 {
    if n < MAX_COEFFS {
        BERNSTEIN_WEIGHTS[n][k][i]
    } else {
        binom(k, i) / binom(n, i)
    }
}

#[inline]
fn binom(n: usize, k: usize) -> f64 {
    const T: [[f64; MAX_COEFFS]; MAX_COEFFS] = [
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, 2.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 3.0, 3.0, 1.0, 0.0, 0.0],
        [1.0, 4.0, 6.0, 4.0, 1.0, 0.0],
        [1.0, 5.0, 10.0, 10.0, 5.0, 1.0],
    ];
    if n < MAX_COEFFS && k <= n {
        T[n][k]
    } else {
        // Generic fallback (not used by the solver's degrees).
        let mut r = 1.0;
        for i in 0..k {
            r = r * (n - i) as f64 / (i + 1) as f64;
        }
        r
    }
}

/// Value at `x` and its evaluation noise there (`4 (deg + 1) ε Σ |c_i| |x|^i`).
#[inline]
fn eval_raw_noise(c: &[f64; MAX_COEFFS], deg: usize, x: f64) -> (f64, f64) {
    let ax = x.abs();
    let mut acc = c[deg];
    let mut mag = c[deg].abs();
    for i in (0..deg).rev() {
        acc = acc * x + c[i];
        mag = mag * ax + c[i].abs();
    }
    (acc, 4.0 * (deg + 1) as f64 * f64::EPSILON * mag)
}

/// `v`, or 0 when within the local noise (evaluation noise plus the coefficient
/// noise `cn`).
#[inline]
fn eval_snapped(c: &[f64; MAX_COEFFS], cn: &[f64; MAX_COEFFS], deg: usize, x: f64) -> f64 {
    let (v, n) = eval_raw_noise(c, deg, x);
    let ax = x.abs();
    let mut m = 0.0;
    for i in (0..=deg).rev() {
        m = m * ax + cn[i];
    }
    if v.abs() <= n + m {
        0.0
    } else {
        v
    }
}

#[inline]
fn eval_raw_d(c: &[f64; MAX_COEFFS], deg: usize, x: f64) -> (f64, f64) {
    let mut p = c[deg];
    let mut dp = 0.0;
    for i in (0..deg).rev() {
        dp = dp * x + p;
        p = p * x + c[i];
    }
    (p, dp)
}

/// `b² - 4ac`, accurate when `b² ≈ 4ac` (Kahan: the FMA only in that case).
#[inline]
pub fn discriminant(a: f64, b: f64, c: f64) -> f64 {
    let p = b * b;
    let q = 4.0 * a * c;
    let d = p - q;
    if 3.0 * d.abs() >= p + q.abs() {
        return d;
    }
    let dp = b.mul_add(b, -p);
    let dq = (4.0 * a).mul_add(c, -q);
    (p - q) + (dp - dq)
}

/// Sign runs of the polynomial `c` of exact degree `deg >= 1` on `[lo, hi]`; values
/// within the local evaluation noise count as zero.
fn runs_rec(
    c: &[f64; MAX_COEFFS],
    cn: &[f64; MAX_COEFFS],
    deg: usize,
    lo: f64,
    hi: f64,
) -> SignRuns {
    match deg {
        1 => quadratic_sign_runs([c[0], c[1], 0.0], [cn[0], cn[1], 0.0], lo, hi),
        2 => quadratic_runs(c, cn, lo, hi),
        _ => {
            // Critical points: sign changes of the derivative.
            let mut dc = [0.0; MAX_COEFFS];
            for i in 1..=deg {
                dc[i - 1] = c[i] * i as f64;
            }
            let mut dcn = [0.0; MAX_COEFFS];
            for i in 1..=deg {
                dcn[i - 1] = cn[i] * i as f64;
            }
            let druns = runs_rec(&dc, &dcn, deg - 1, lo, hi);
            let pts = druns.breaks();
            let mut b = RunsBuilder::new(lo);
            let mut x0 = pts[0];
            let mut v0 = eval_snapped(c, cn, deg, x0);
            for &x1 in &pts[1..] {
                let v1 = eval_snapped(c, cn, deg, x1);
                let (s0, s1) = (sign(v0), sign(v1));
                if s0 * s1 < 0 {
                    let r = bracketed_newton(c, deg, x0, x1, v0, v1);
                    b.push(r, s0);
                    b.push(x1, s1);
                } else if s0 != 0 {
                    b.push(x1, s0);
                } else if s1 != 0 {
                    b.push(x1, s1);
                } else {
                    b.push(x1, UNKNOWN);
                }
                x0 = x1;
                v0 = v1;
            }
            b.finish(hi)
        }
    }
}

/// Closed-form quadratic `c[2] x² + c[1] x + c[0]` (`c[2] != 0`) on `[lo, hi]`.
#[inline]
fn quadratic_runs(cc: &[f64; MAX_COEFFS], cn: &[f64; MAX_COEFFS], lo: f64, hi: f64) -> SignRuns {
    quadratic_sign_runs([cc[0], cc[1], cc[2]], [cn[0], cn[1], cn[2]], lo, hi)
}

/// The sign description of a polynomial in compact form: the sign `s0` of the first
/// piece and the interior breakpoints `x[..n]` (ascending); signs alternate at each
/// breakpoint. [`SignRuns`] expands it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignChanges<const M: usize> {
    pub s0: i8,
    pub n: u8,
    pub x: [f64; M],
}

impl<const M: usize> SignChanges<M> {
    /// One piece of sign `s`.
    #[inline]
    pub fn constant(s: i8) -> Self {
        Self {
            s0: s,
            n: 0,
            x: [0.0; M],
        }
    }

    /// The full description on `[lo, hi]`.
    pub fn to_runs(&self, lo: f64, hi: f64) -> SignRuns {
        let mut r = SignRuns::constant(self.s0, lo, hi);
        let n = (self.n as usize).min(MAX_DEGREE);
        let mut s = self.s0;
        for i in 0..n {
            r.breaks[i + 1] = self.x[i];
            r.signs[i] = s;
            s = -s;
        }
        r.signs[n] = s;
        r.breaks[n + 1] = hi;
        r.len = n as u8 + 1;
        r
    }
}

/// Sign runs of `c[0] + c[1] x + c[2] x²` on `[lo, hi]` (any degree ≤ 2; `lo < hi`;
/// finite coefficients), with coefficient noise `cn` (see
/// [`Poly::sign_runs_with_noise`]; no fixed-sign shortcut here). Same rules as the
/// general path: closed form, a dip within noise is a touch, an interior root nearest
/// to an end whose value is within noise counts as at that end.
#[inline]
pub fn quadratic_sign_runs(c: [f64; 3], cn: [f64; 3], lo: f64, hi: f64) -> SignRuns {
    quadratic_sign_changes(c, cn, lo, hi).to_runs(lo, hi)
}

/// [`quadratic_sign_runs`] in compact form: straight-line code, the hot path of the
/// coverage solver.
#[inline]
pub fn quadratic_sign_changes(c: [f64; 3], cn: [f64; 3], lo: f64, hi: f64) -> SignChanges<2> {
    let [c0, c1, c2] = c;
    // |p(x)| within the evaluation plus coefficient noise at x.
    let snapped = |x: f64| {
        let ax = x.abs();
        let v = (c2 * x + c1) * x + c0;
        let mag = (c2.abs() * ax + c1.abs()) * ax + c0.abs();
        let n = (cn[2] * ax + cn[1]) * ax + cn[0];
        v.abs() <= 12.0 * f64::EPSILON * mag + n
    };
    let (r1, r2, s_left, n_roots) = if c2 != 0.0 {
        let sa = sign(c2);
        let disc = discriminant(c2, c1, c0);
        let xv = -c1 / (2.0 * c2);
        let ax = xv.abs();
        let noise = 12.0 * f64::EPSILON * (c0.abs() + (c1 * xv).abs() + (c2 * xv * xv).abs())
            + cn[0]
            + cn[1] * ax
            + cn[2] * ax * ax;
        // A tangency (double root) only where the vertex is: in or at the interval.
        // Far outside it (a tiny leading coefficient, e.g. from f32 rounding of a
        // pure translation) the noise there says nothing about the interval, where
        // the quadratic is monotone and the ends decide.
        let vertex_here = xv >= lo && xv <= hi;
        if disc <= 0.0 || (vertex_here && disc <= 4.0 * c2.abs() * noise) {
            return SignChanges::constant(sa);
        }
        let q = -0.5 * (c1 + disc.sqrt().copysign(c1));
        let (a, b) = (q / c2, c0 / q);
        let (r1, r2) = if a <= b { (a, b) } else { (b, a) };
        (r1, r2, sa, 2)
    } else if c1 != 0.0 {
        let r = -c0 / c1;
        (r, f64::INFINITY, -sign(c1), 1)
    } else {
        return SignChanges::constant(sign(c0));
    };
    // Signs: s_left left of r1, -s_left between, s_left right of r2 (two roots); for
    // one root r2 = +inf, so "between" is right of r1.
    let in1 = r1 > lo && r1 < hi;
    let in2 = n_roots == 2 && r2 > lo && r2 < hi;
    if in1 {
        // lo: r1 is the nearest root (nothing at or left of lo).
        let snap_lo = snapped(lo);
        if in2 {
            // Pieces (lo, r1), (r1, r2), (r2, hi) with signs s, -s, s; snapping copies
            // the neighbour's sign; then keep the breakpoints where the sign changes.
            let mut sg = [s_left, -s_left, s_left];
            if snap_lo {
                sg[0] = sg[1];
            }
            if snapped(hi) {
                sg[2] = sg[1];
            }
            let mut out = SignChanges::constant(sg[0]);
            let mut cur = sg[0];
            let mut k = 0;
            for (x, s) in [(r1, sg[1]), (r2, sg[2])] {
                if s != cur && (k == 0 || x > out.x[k - 1]) {
                    out.x[k] = x;
                    k += 1;
                    cur = s;
                } else if s != cur {
                    // Zero-length piece: the previous change is undone.
                    k -= 1;
                    cur = s;
                }
            }
            out.n = k as u8;
            return out;
        }
        // One interior root r1; the other (if any) at or right of hi.
        let hi_nearest = n_roots == 1 || hi - r1 <= r2 - hi;
        let snap_hi = hi_nearest && snapped(hi);
        return match (snap_lo, snap_hi) {
            (false, false) => SignChanges {
                s0: s_left,
                n: 1,
                x: [r1, 0.0],
            },
            (true, _) => SignChanges::constant(-s_left),
            (false, true) => SignChanges::constant(s_left),
        };
    }
    if in2 {
        // r1 <= lo < r2 < hi.
        let snap_lo = r2 - lo < lo - r1 && snapped(lo);
        let snap_hi = snapped(hi);
        return match (snap_lo, snap_hi) {
            (false, false) => SignChanges {
                s0: -s_left,
                n: 1,
                x: [r2, 0.0],
            },
            (true, _) => SignChanges::constant(s_left),
            (false, true) => SignChanges::constant(-s_left),
        };
    }
    let s = if r1 <= lo && (n_roots == 1 || r2 >= hi) {
        -s_left
    } else {
        s_left
    };
    SignChanges::constant(s)
}

/// One root of the monotone polynomial `c` on `[a, b]`, where `fa` and `fb` have
/// opposite signs: Newton steps, bisection when a step leaves the bracket.
fn bracketed_newton(
    c: &[f64; MAX_COEFFS],
    deg: usize,
    mut a: f64,
    mut b: f64,
    fa: f64,
    fb: f64,
) -> f64 {
    let neg_a = fa < 0.0;
    // Regula-falsi start.
    let mut x = a + (b - a) * (fa / (fa - fb));
    if !(x > a && x < b) {
        x = 0.5 * (a + b);
    }
    let mut width = b - a;
    for _ in 0..100 {
        let (f, df) = eval_raw_d(c, deg, x);
        if f == 0.0 {
            return x;
        }
        if (f < 0.0) == neg_a {
            a = x;
        } else {
            b = x;
        }
        let mut xn = x - f / df;
        if !(xn > a && xn < b) {
            xn = 0.5 * (a + b);
            if !(xn > a && xn < b) {
                return x;
            }
        }
        let step = (xn - x).abs();
        if step <= 2.0 * f64::EPSILON * xn.abs() || step < f64::MIN_POSITIVE {
            return xn;
        }
        // Force progress if Newton crawls (e.g. next to a critical point).
        let w = b - a;
        if w > 0.5 * width {
            let mid = 0.5 * (a + b);
            if mid > a && mid < b && (xn - mid).abs() > 0.25 * w {
                xn = mid;
            }
        }
        width = w;
        x = xn;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn cases() -> u32 {
        std::env::var("STAA_PROPTEST_CASES")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(10_000)
    }

    /// Exact `b² - 4ac` for integer coefficients.
    fn exact_disc(a: i64, b: i64, c: i64) -> i128 {
        (b as i128) * (b as i128) - 4 * (a as i128) * (c as i128)
    }

    #[test]
    fn discriminant_is_accurate_when_b2_close_to_4ac() {
        // Integers below 2^26 are exact in f64; products are not exact in f64.
        let cases: [(i64, i64, i64); 4] = [
            (94_906_267, 189_812_533, 94_906_266),
            (33_554_431, 67_108_861, 33_554_430),
            (1 << 25, (1 << 26) + 1, 1 << 25),
            (12_345_679, 24_691_357, 12_345_678),
        ];
        for (a, b, c) in cases {
            let exact = exact_disc(a, b, c) as f64;
            let got = discriminant(a as f64, b as f64, c as f64);
            let naive = (b as f64) * (b as f64) - 4.0 * (a as f64) * (c as f64);
            assert!(
                (got - exact).abs() <= 1e-15 * exact.abs().max(1.0),
                "{a} {b} {c}: {got} vs {exact} (naive {naive})"
            );
        }
    }

    #[test]
    fn quadratic_tiny_root_no_cancellation() {
        // x² - 1e8 x + 1: roots 1e-8 (cancellation-prone) and ~1e8.
        let p = Poly::new([1.0, -1e8, 1.0]);
        let r = p.sign_change_roots(0.0, 1.0);
        assert_eq!(r.as_slice().len(), 1);
        let want = 1e-8 + 1e-24; // 1/(1e8) to first order
        assert!((r.as_slice()[0] - want).abs() <= 4.0 * f64::EPSILON * want);
    }

    #[test]
    fn degree_fallbacks() {
        assert_eq!(Poly::new([0.0, 0.0, 0.0]).degree(), None);
        assert_eq!(Poly::new([1.0, 2.0, 0.0, 0.0]).degree(), Some(1));
        // Leading zeros: a "cubic" that is linear.
        let p = Poly::new([-0.25, 1.0, 0.0, 0.0]);
        let r = p.sign_runs(0.0, 1.0);
        assert_eq!(r.signs(), &[-1, 1]);
        assert_eq!(r.breaks(), &[0.0, 0.25, 1.0]);
        // Constants and zero.
        assert_eq!(Poly::new([3.0, 0.0]).sign_runs(0.0, 1.0).signs(), &[1]);
        assert_eq!(Poly::new([0.0, 0.0]).sign_runs(0.0, 1.0).signs(), &[0]);
        assert_eq!(Poly::new([-0.0, 0.0]).sign_runs(0.0, 1.0).signs(), &[0]);
        // Non-finite coefficients: sign 0, never NaN breakpoints.
        let r = Poly::new([f64::NAN, 1.0, 1.0]).sign_runs(0.0, 1.0);
        assert_eq!(r.signs(), &[0]);
    }

    #[test]
    fn double_root_is_not_a_breakpoint() {
        // (x - 0.5)², exactly representable: touch, no sign change.
        let p = Poly::new([0.25, -1.0, 1.0]);
        assert_eq!(p.sign_runs(0.0, 1.0).signs(), &[1]);
        // (x - 1/3)² (x - 0.8), rounded coefficients: one sign change at 0.8 only.
        let q = Poly::new([1.0 / 9.0, -2.0 / 3.0, 1.0]).mul::<2, 4>(&Poly::new([-0.8, 1.0]));
        let r = q.sign_runs(0.0, 1.0);
        assert_eq!(r.signs(), &[-1, 1], "{r:?}");
        assert!((r.breaks()[1] - 0.8).abs() < 1e-14);
        // Quartic (x - 0.3)² (x - 0.7)²: positive throughout.
        let s = Poly::new([0.09, -0.6, 1.0]).mul::<3, 5>(&Poly::new([0.49, -1.4, 1.0]));
        assert_eq!(s.sign_runs(0.0, 1.0).signs(), &[1]);
    }

    #[test]
    fn roots_at_interval_ends() {
        // x (x - 1) on [0, 1]: negative inside, no breakpoints.
        let p = Poly::new([0.0, -1.0, 1.0]);
        assert_eq!(p.sign_runs(0.0, 1.0).signs(), &[-1]);
        // x (x - 0.5)(x - 1) cubic: breakpoint at 0.5 only.
        let q = Poly::new([0.0, 0.5, -1.5, 1.0]);
        let r = q.sign_runs(0.0, 1.0);
        assert_eq!(r.signs(), &[1, -1]);
        assert!((r.breaks()[1] - 0.5).abs() < 1e-15);
    }

    #[test]
    fn algebra_helpers() {
        let p = Poly::new([1.0, -2.0, 0.5, 3.0]);
        let q = Poly::new([0.25, 1.5, -1.0]);
        let pq: Poly<6> = p.mul(&q);
        let dp = p.derivative();
        let comp = p.compose_affine(0.25, 0.5);
        for i in 0..=20 {
            let x = -1.0 + 0.1 * i as f64;
            assert!((pq.eval(x) - p.eval(x) * q.eval(x)).abs() < 1e-12);
            let h = 1e-6;
            let fd = (p.eval(x + h) - p.eval(x - h)) / (2.0 * h);
            assert!((dp.eval(x) - fd).abs() < 1e-6);
            assert!((p.eval_with_derivative(x).1 - dp.eval(x)).abs() < 1e-12);
            assert!((comp.eval(x) - p.eval(0.25 + 0.5 * x)).abs() < 1e-12);
        }
        let w: Poly<6> = q.widen();
        assert_eq!(w.c, [0.25, 1.5, -1.0, 0.0, 0.0, 0.0]);
        assert_eq!(p.add(&p.neg()).degree(), None);
        assert_eq!(p.sub(&p).degree(), None);
        assert_eq!(p.scale(2.0).c[3], 6.0);
    }

    /// A test polynomial `s ∏ (x - r_i)`, optionally times `(1 + t x)` (a far root:
    /// tiny leading coefficient), stored in `Poly<6>` (degree fallback when fewer).
    #[derive(Debug, Clone)]
    struct Case {
        roots: Vec<f64>,
        scale: f64,
        tail: f64,
        lo: f64,
        hi: f64,
    }

    impl Case {
        fn poly(&self) -> Poly<6> {
            let mut c = [0.0; 6];
            c[0] = self.scale;
            let mut factors: Vec<(f64, f64)> = self.roots.iter().map(|&r| (-r, 1.0)).collect();
            if self.tail != 0.0 {
                factors.push((1.0, self.tail));
            }
            for (deg, (f0, f1)) in factors.into_iter().enumerate() {
                let mut n = [0.0; 6];
                for i in 0..=deg {
                    n[i] += c[i] * f0;
                    n[i + 1] += c[i] * f1;
                }
                c = n;
            }
            Poly::new(c)
        }
        /// Exact sign of the defining product at `x`.
        fn sign(&self, x: f64) -> i8 {
            let mut s = sign(self.scale);
            for &r in &self.roots {
                s *= sign(x - r);
            }
            if self.tail != 0.0 {
                s *= sign(1.0 + self.tail * x);
            }
            s
        }
        /// `|P(x)|` and a bound on `Σ |c_i| |x|^i` of its expansion.
        fn value_and_magnitude(&self, x: f64) -> (f64, f64) {
            let (mut v, mut m) = (self.scale.abs(), self.scale.abs());
            for &r in &self.roots {
                v *= (x - r).abs();
                m *= x.abs() + r.abs();
            }
            if self.tail != 0.0 {
                v *= (1.0 + self.tail * x).abs();
                m *= 1.0 + (self.tail * x).abs();
            }
            (v, m)
        }
    }

    fn case_strategy() -> impl Strategy<Value = Case> {
        (
            0usize..=5,
            prop::collection::vec((0.0f64..1.0, 0u8..8, -1e-3f64..1e-3), 5),
            -100.0f64..100.0,
            any::<bool>(),
            prop_oneof![Just((0.0, 1.0)), (-3.0f64..0.5, 0.6f64..4.0)],
            0u8..4,
            -30.0f64..-8.0,
        )
            .prop_map(|(n, raw, exp10, neg, (lo, hi), tail_kind, tail_exp)| {
                let mut roots: Vec<f64> = Vec::new();
                for (k, &(t, kind, dx)) in raw.iter().enumerate().take(n) {
                    let r = match kind {
                        // Root at an interval end.
                        0 => {
                            if t < 0.5 {
                                lo
                            } else {
                                hi
                            }
                        }
                        // Double or near-double root with the previous one.
                        1 | 2 if k > 0 => roots[k - 1] + if kind == 1 { 0.0 } else { dx },
                        // Outside the interval.
                        3 => hi + 0.5 + t,
                        _ => lo + t * (hi - lo),
                    };
                    roots.push(r);
                }
                if roots.len() == 5 {
                    // keep the total degree <= 5 when a tail is added
                }
                let tail = if tail_kind == 0 && roots.len() < 5 {
                    10f64.powf(tail_exp)
                } else {
                    0.0
                };
                let scale = 10f64.powf(exp10) * if neg { -1.0 } else { 1.0 };
                Case {
                    roots,
                    scale,
                    tail,
                    lo,
                    hi,
                }
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(cases()))]

        /// Wherever the sign of the true polynomial is determined beyond the rounding
        /// of its coefficients (`|P(x)| > δ(x)`, δ = 256 ε Σ|c_i||x|^i), `sign_runs`
        /// gives that sign; every breakpoint lies where the sign is undetermined (a
        /// true root, up to rounding); the description is well formed.
        #[test]
        fn sign_runs_match_constructed_roots(case in case_strategy()) {
            let p = case.poly();
            let runs = p.sign_runs(case.lo, case.hi);
            let b = runs.breaks();
            let s = runs.signs();
            prop_assert_eq!(b[0], case.lo);
            prop_assert_eq!(*b.last().unwrap(), case.hi);
            for w in b.windows(2) {
                prop_assert!(w[0] < w[1], "breaks not increasing: {:?}", runs);
            }
            for w in s.windows(2) {
                prop_assert!(w[0] != w[1], "equal consecutive signs: {:?}", runs);
            }
            prop_assert!(s.iter().all(|&x| x != 0));
            let delta = |x: f64| 256.0 * f64::EPSILON * case.value_and_magnitude(x).1;
            for &x in &b[1..b.len() - 1] {
                let (v, _) = case.value_and_magnitude(x);
                prop_assert!(v <= delta(x), "spurious breakpoint {} (|P| = {:e}, δ = {:e}) {:?}", x, v, delta(x), runs);
            }
            // Test points: uniform, and around every root at several distances.
            let mut xs: Vec<f64> = (0..=64).map(|i| case.lo + (case.hi - case.lo) * i as f64 / 64.0).collect();
            for &r in &case.roots {
                for k in 1..=12 {
                    let h = (case.hi - case.lo) * 10f64.powi(-k);
                    xs.push(r - h);
                    xs.push(r + h);
                }
            }
            for w in case.roots.windows(2) {
                xs.push(0.5 * (w[0] + w[1]));
            }
            for x in xs {
                if !(x >= case.lo && x <= case.hi) {
                    continue;
                }
                let (v, _) = case.value_and_magnitude(x);
                if v > delta(x) {
                    prop_assert_eq!(runs.sign_at(x), case.sign(x), "x = {}, |P| = {:e}, {:?}", x, v, runs);
                }
            }
            // Simple, well-separated interior roots are found to near full precision.
            for &r in &case.roots {
                if !(r > case.lo && r < case.hi) { continue; }
                let sep = case.roots.iter().filter(|&&o| o != r).map(|&o| (o - r).abs()).fold(f64::INFINITY, f64::min);
                let mult = case.roots.iter().filter(|&&o| o == r).count();
                if mult == 1 && sep > 1e-2 && (r - case.lo) > 1e-2 && (case.hi - r) > 1e-2 {
                    // First-order condition: |Δr| ≲ (coefficient rounding) / |P'(r)|.
                    let mut dp = case.scale.abs();
                    for &o in case.roots.iter().filter(|&&o| o != r) {
                        dp *= (r - o).abs();
                    }
                    if case.tail != 0.0 {
                        dp *= (1.0 + case.tail * r).abs();
                    }
                    let (_, m) = case.value_and_magnitude(r);
                    let tol = 64.0 * f64::EPSILON * m / dp + 4.0 * f64::EPSILON * r.abs();
                    let near = b.iter().map(|&x| (x - r).abs()).fold(f64::INFINITY, f64::min);
                    prop_assert!(near <= tol, "root {} found at distance {:e} > {:e}: {:?}", r, near, tol, runs);
                }
            }
        }

        /// Bounds contain the values; a fixed sign agrees with `sign_runs`.
        #[test]
        fn bounds_are_conservative(case in case_strategy()) {
            let p = case.poly();
            let (mn, mx) = p.bounds(case.lo, case.hi);
            for i in 0..=32 {
                let x = case.lo + (case.hi - case.lo) * i as f64 / 32.0;
                let v = p.eval(x);
                prop_assert!(v >= mn && v <= mx, "{} not in [{}, {}]", v, mn, mx);
            }
            let s = p.fixed_sign(case.lo, case.hi);
            if s != 0 {
                let r = p.sign_runs(case.lo, case.hi);
                prop_assert_eq!(r.signs(), &[s]);
            }
        }
    }
}
