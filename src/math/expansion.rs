//! Exact evaluation of sums of 3×3 determinants of `f64` vectors (expansion
//! arithmetic after Shewchuk), for coefficients within rounding of zero. Allocation
//! free; only reached near degeneracies.
//!
//! Used by the coverage solver ([`crate::coverage`]) to decide exactly whether an
//! edge or orientation coefficient is zero. Pure numerics.

use glam::DVec3;

/// Relative error bound of the plain evaluation of a coefficient (a dot product
/// of a sum of at most two cross products), with margin.
pub const ERR: f64 = 16.0 * f64::EPSILON;

/// A nonoverlapping expansion with room for `C` components.
struct Expansion<const C: usize> {
    e: [f64; C],
    n: usize,
}

#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

#[inline]
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    // Exact: `f64::mul_add` is correctly rounded (libm `fma`); this path is rare.
    (p, a.mul_add(b, -p))
}

impl<const C: usize> Expansion<C> {
    fn new() -> Self {
        Self { e: [0.0; C], n: 0 }
    }
    /// Adds `x` exactly (grow-expansion with zero elimination).
    fn add(&mut self, x: f64) {
        if x == 0.0 {
            return;
        }
        let mut q = x;
        let mut m = 0;
        for i in 0..self.n {
            let (s, h) = two_sum(q, self.e[i]);
            q = s;
            if h != 0.0 {
                self.e[m] = h;
                m += 1;
            }
        }
        if q != 0.0 && m < C {
            self.e[m] = q;
            m += 1;
        }
        self.n = m;
    }
    /// `± a b c`, exactly.
    fn add_triple(&mut self, a: f64, b: f64, c: f64, neg: bool) {
        let (p, e) = two_prod(a, b);
        let (p1, e1) = two_prod(p, c);
        let (p2, e2) = two_prod(e, c);
        let s = if neg { -1.0 } else { 1.0 };
        for v in [e2, p2, e1, p1] {
            self.add(s * v);
        }
    }
    fn add_det(&mut self, x: DVec3, y: DVec3, z: DVec3) {
        self.add_triple(x.x, y.y, z.z, false);
        self.add_triple(x.x, y.z, z.y, true);
        self.add_triple(x.y, y.z, z.x, false);
        self.add_triple(x.y, y.x, z.z, true);
        self.add_triple(x.z, y.x, z.y, false);
        self.add_triple(x.z, y.y, z.x, true);
    }
    /// The value rounded (components summed from the smallest): exact sign.
    fn value(&self) -> f64 {
        self.e[..self.n].iter().sum()
    }
}

/// `Σ det(x, y, z) = Σ x · (y × z)`, with the exact sign (0 exactly when the sum
/// is exactly zero).
pub fn det_sum(terms: &[(DVec3, DVec3, DVec3)]) -> f64 {
    // At most 3 determinants × 6 triple products × 4 components.
    let mut e = Expansion::<80>::new();
    for &(x, y, z) in terms {
        e.add_det(x, y, z);
    }
    e.value()
}

/// Whether `Σ x × y` is exactly the zero vector. Only a sum that rounds to the
/// zero vector is checked exactly; a nonzero rounded sum counts as nonzero (then
/// the coefficient is merely tiny and handled by the per-ray rule).
pub fn cross_sum_is_zero(pairs: &[(DVec3, DVec3)]) -> bool {
    let approx: DVec3 = pairs.iter().map(|&(x, y)| x.cross(y)).sum();
    if approx != DVec3::ZERO {
        return false;
    }
    let comp = |i: usize, j: usize| {
        let mut e = Expansion::<16>::new();
        for &(x, y) in pairs {
            let (p, q) = two_prod(x[i], y[j]);
            e.add(p);
            e.add(q);
            let (p, q) = two_prod(x[j], y[i]);
            e.add(-p);
            e.add(-q);
        }
        e.n == 0
    };
    comp(1, 2) && comp(2, 0) && comp(0, 1)
}

/// `|x|₁ |y|₁ |z|₁` summed: bounds the terms of [`det_sum`].
pub fn det_mag(terms: &[(DVec3, DVec3, DVec3)]) -> f64 {
    let n = |v: DVec3| v.x.abs() + v.y.abs() + v.z.abs();
    terms.iter().map(|&(x, y, z)| n(x) * n(y) * n(z)).sum()
}

/// Whether `approx` (a plain evaluation of the sum of determinants `terms`) is
/// within rounding of zero.
pub fn is_small(approx: f64, terms: &[(DVec3, DVec3, DVec3)]) -> bool {
    approx.abs() <= 2.0 * ERR * det_mag(terms) + f64::MIN_POSITIVE
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn determinant_sums_are_exact_where_rounding_loses_them() {
        let diag = |a: f64| (DVec3::X * a, DVec3::Y, DVec3::Z);
        let big = 2f64.powi(60);
        // 1 + 2^60 - 2^60 in this order rounds to 0; the expansion keeps the 1.
        assert_eq!(1.0 + big - big, 0.0);
        assert_eq!(det_sum(&[diag(1.0), diag(big), diag(-big)]), 1.0);
        let (x, y, z) = (DVec3::new(0.1, 0.2, 0.3), DVec3::new(0.3, 0.1, 0.7), DVec3::new(0.5, 0.9, 0.2));
        assert_eq!(det_sum(&[(x, y, z), (y, x, z)]), 0.0, "a determinant and its negation");
        assert!(is_small(1e-300, &[(x, y, z)]));
        assert!(!is_small(1.0, &[diag(1.0)]));
    }

    #[test]
    fn cross_sums_are_zero_only_when_exactly_zero() {
        let (a, b) = (DVec3::new(0.1, 0.2, 0.3), DVec3::new(0.3, 0.1, 0.7));
        assert!(cross_sum_is_zero(&[(a, a)]));
        assert!(cross_sum_is_zero(&[(a, b), (b, a)]));
        assert!(!cross_sum_is_zero(&[(a, b)]));
    }
}
