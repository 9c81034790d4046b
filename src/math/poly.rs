//! Polynomials in power basis on `f64` and their real roots on an interval.
//!
//! Roots are isolated on monotone pieces (split at the roots of the derivative,
//! recursively) and refined by bracketed Newton (Yuksel, "High-Performance
//! Polynomial Root Finding for Graphics", HPG 2022); quadratics use the
//! cancellation-free form with an FMA discriminant. Only roots where the sign
//! changes are reported as sign changes; see [`SignRuns`].

/// Up to degree 5 (depth crossings are `D_i N_j - D_j N_i`: cubic × quadratic).
pub const MAX_DEGREE: usize = 5;

/// `c[0] + c[1] x + ... + c[N-1] x^(N-1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poly<const N: usize> {
    pub c: [f64; N],
}

impl<const N: usize> Poly<N> {
    pub fn eval(&self, x: f64) -> f64 {
        let mut acc = 0.0f64;
        for i in (0..N).rev() {
            acc = acc.mul_add(x, self.c[i]);
        }
        acc
    }
}
