//! Exact temporal coverage of one moving triangle for one eye ray (DESIGN.md §2).
//!
//! Why this module exists: it is the analytic core of staa. For a spatial sample (a
//! ray `x = s d`, `s > 0`, from the eye at the origin of render space) and a triangle
//! whose vertices move linearly over one motion segment (`u ∈ [0, 1]`), it returns the
//! exact set of `u` at which the ray hits the triangle in front of the eye, plus the
//! hit distance and barycentrics there. Pure math on `f64`: it touches no scene types
//! and no accelerator.
//!
//! The math: with `e_ab(u) = d · (a(u) × b(u))` (and `e_bc`, `e_ca`: quadratics) and
//! `D(u) = a · (b × c)` (a cubic, independent of `d`), the ray hits the triangle in
//! front of the eye iff `e_bc, e_ca, e_ab, D` are all nonzero with the same sign;
//! barycentrics of `(a, b, c)` are `(e_bc, e_ca, e_ab) / N` with `N = d · n(u)` the sum
//! of the three, and the hit distance is `s(u) = D / N`.
//!
//! Numerical rules:
//! * **Canonical edges (watertightness).** Each edge polynomial is computed from its
//!   two vertices in canonical order (lower mesh id first; equal ids fall back to the
//!   lexicographic order of the positions) and negated when the triangle's winding runs
//!   the other way. Its sign description ([`SignRuns`]) is computed from the canonical
//!   polynomial only and then negated, so two triangles sharing an edge see the same
//!   breakpoints with opposite signs, and their covered sets tile time with no gap and
//!   no overlap.
//! * **Exact near-zero coefficients.** When every coefficient of an edge polynomial
//!   (or of `D`) is within rounding of zero, the coefficients are recomputed exactly
//!   (sums of 3×3 determinants in expansion arithmetic, [`crate::math::expansion`]), so an
//!   identically-zero edge function is recognised exactly — also for arbitrary,
//!   non-dyadic coordinates, e.g. a ray exactly through a static vertex whose
//!   neighbours move — and a static edge's sign is exact (like an exact `orient3d`).
//! * **Symbolic perturbation.** Where an edge polynomial is identically zero (the ray
//!   lies in the plane of the eye and a static edge: a sample exactly on an edge or a
//!   vertex), the ray direction is taken as `d + ε p + ε² q` for the fixed generic
//!   vectors [`PERTURB_P`], [`PERTURB_Q`]: the edge's sign is that of `p · (a × b)`,
//!   else `q · (a × b)`, else 0 (coincident vertices: the triangle covers nothing). The
//!   same `p`, `q` serve every triangle, so exactly one triangle of a watertight fan
//!   claims a sample through a shared vertex or edge.
//! * `D ≡ 0` (the triangle's plane contains the eye throughout) covers nothing.
//! * Tangential roots, roots at the segment ends, static edges: see the noise rule of
//!   [`crate::math::poly`]; the edge polynomials pass their coefficient uncertainty
//!   (`16 ε |d|₁ Σ |p|₁ |q|₁` per coefficient, from the cancellation in the cross and
//!   dot products; zero for exactly computed coefficients) so that a tangency the
//!   input cannot resolve is a touch: no slivers, no dropped coverage. Intervals are sorted,
//!   disjoint, inside `[0, 1]`, with `u0 < u1`, touching ones merged, never NaN/Inf.
//!   Non-finite input covers nothing.
//! * **Fast rejects.** `D`'s sign description is computed once per triangle
//!   ([`PreparedTriangle`]); each edge's conservative Bernstein bounds on `[0, 1]` give
//!   a fixed sign without root solving when they can; a contradiction between two fixed
//!   signs rejects the candidate before any root solve, and four equal fixed signs
//!   accept the whole segment.
//! * Static triangles take [`static_covers`]: one evaluation per edge, no root solve,
//!   with the same tie-breaking as the general path.
//!
//! Size (about 780 lines): one file on purpose. The rules above (canonical edges,
//! exact coefficients, perturbation, noise, fast rejects) are one argument that the
//! watertightness proof needs in one place; the exact arithmetic itself is
//! [`crate::math::expansion`], the tests are `tests/coverage_props.rs`.

use glam::DVec3;

use crate::math::expansion as exact;
use crate::math::poly::{quadratic_sign_changes, Poly, SignChanges, SignRuns, MAX_DEGREE};

/// A triangle whose vertices move linearly over one motion segment, parametrised
/// by the local segment parameter `u ∈ [0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingTriangle {
    /// Vertex positions at `u = 0`.
    pub start: [DVec3; 3],
    /// Vertex positions at `u = 1`.
    pub end: [DVec3; 3],
    /// Mesh vertex indices: they fix the canonical orientation of each edge, so
    /// triangles sharing an edge evaluate it identically (negated).
    pub ids: [u32; 3],
}

impl MovingTriangle {
    /// A triangle that does not move.
    pub fn fixed(pos: [DVec3; 3], ids: [u32; 3]) -> Self {
        Self {
            start: pos,
            end: pos,
            ids,
        }
    }

    /// Vertex positions at `u` (`a0 + u (a1 - a0)`, the motion model of the solver).
    pub fn at(&self, u: f64) -> [DVec3; 3] {
        [0, 1, 2].map(|i| self.start[i] + u * (self.end[i] - self.start[i]))
    }
}

/// First symbolic perturbation direction of the ray (generic: irrational-looking
/// components, not aligned with any axis or simple plane).
pub const PERTURB_P: DVec3 = DVec3::new(
    0.754_877_666_246_692_7,
    -0.569_840_290_998_053_2,
    0.324_717_957_244_746,
);
/// Second symbolic perturbation direction (used where `p · (a × b) ≡ 0` too).
pub const PERTURB_Q: DVec3 = DVec3::new(
    0.236_067_977_499_789_7,
    0.618_033_988_749_894_8,
    -0.414_213_562_373_095,
);

/// Most intervals one triangle can cover on one segment (9 breakpoints at most).
pub const MAX_INTERVALS: usize = 5;

/// One edge in canonical order: `a(u) × b(u) = k[0] + u k[1] + u² k[2]`. Hot data
/// only (the vertex positions for the rare exact path are read from the triangle).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
struct Edge {
    k: [DVec3; 3],
    /// `exact::ERR Σ |x|₁ |y|₁` over the cross products summed in each `k[i]`: times
    /// `|d|₁`, it bounds the rounding of `d · k[i]`. Zero where `zero[i]`.
    err_mag: [f64; 3],
    /// `k[i]` is exactly the zero vector (in exact arithmetic): `c_i = 0` for every
    /// direction, no per-ray exact evaluation (static edges, pure translation).
    zero: [bool; 3],
    /// `+1` when the triangle's winding runs along the canonical order, else `-1`.
    orient: i8,
    /// Canonical vertex indices (first, second) in the triangle.
    p: u8,
    q: u8,
}

impl Edge {
    /// Edge from vertex `i` to vertex `j` of `tri`.
    fn new(tri: &MovingTriangle, i: usize, j: usize) -> Self {
        let (p, q, orient) = if canonical_first(tri, i, j) {
            (i, j, 1)
        } else {
            (j, i, -1)
        };
        let [p0, q0, dp, dq] = edge_vectors(tri, p, q);
        let n = |v: DVec3| v.x.abs() + v.y.abs() + v.z.abs();
        let mag = [n(p0) * n(q0), n(p0) * n(dq) + n(dp) * n(q0), n(dp) * n(dq)];
        // (Trivial cases first: a static or rigidly translating edge.)
        let zero = [
            exact::cross_sum_is_zero(&[(p0, q0)]),
            (dp == DVec3::ZERO && dq == DVec3::ZERO) || exact::cross_sum_is_zero(&[(p0, dq), (dp, q0)]),
            dp == DVec3::ZERO || dq == DVec3::ZERO || dp == dq || exact::cross_sum_is_zero(&[(dp, dq)]),
        ];
        Self {
            k: [p0.cross(q0), p0.cross(dq) + dp.cross(q0), dp.cross(dq)],
            // An exactly zero coefficient is certain: no noise. (Its bound would
            // otherwise scale with the motion: vertices moving by 1e16 in parallel
            // gave the zero u² coefficient a bound of 5e17, which let the noise rule
            // snap the whole segment to one sign.)
            err_mag: [0, 1, 2].map(|i| if zero[i] { 0.0 } else { exact::ERR * mag[i] }),
            zero,
            orient,
            p: p as u8,
            q: q as u8,
        }
    }

    /// Canonical edge polynomial for direction `d`. When every coefficient is within
    /// rounding of zero (the edge function may be identically zero: a ray in the
    /// plane of the eye and a static edge), they are recomputed exactly, so an
    /// identically-zero edge function is detected exactly and a static edge's sign is
    /// exact. Otherwise the polynomial is clearly nonzero and the plain values are used.
    #[inline]
    fn poly(&self, d: DVec3, tri: &MovingTriangle) -> Poly<3> {
        self.poly_ex(d, tri).0
    }

    /// [`Self::poly`] and whether its coefficients were computed exactly.
    #[inline]
    fn poly_ex(&self, d: DVec3, tri: &MovingTriangle) -> (Poly<3>, bool) {
        let mut c = [d.dot(self.k[0]), d.dot(self.k[1]), d.dot(self.k[2])];
        let nd = d.x.abs() + d.y.abs() + d.z.abs();
        let mut small = true;
        for ((ci, &zero), &err) in c.iter_mut().zip(&self.zero).zip(&self.err_mag) {
            if zero {
                *ci = 0.0;
            } else {
                small &= ci.abs() <= nd * err + f64::MIN_POSITIVE;
            }
        }
        if small {
            let [p0, q0, dp, dq] = edge_vectors(tri, self.p as usize, self.q as usize);
            if !self.zero[0] {
                c[0] = exact::det_sum(&[(d, p0, q0)]);
            }
            if !self.zero[1] {
                c[1] = exact::det_sum(&[(d, p0, dq), (d, dp, q0)]);
            }
            if !self.zero[2] {
                c[2] = exact::det_sum(&[(d, dp, dq)]);
            }
        }
        (Poly::new(c), small)
    }

    /// The constant coefficient of [`Self::poly`] alone, for a static edge
    /// (`zero[1] && zero[2]`: then it equals `poly(d).c[0]`).
    #[inline]
    fn coeff0(&self, d: DVec3, tri: &MovingTriangle) -> f64 {
        if self.zero[0] {
            return 0.0;
        }
        let c = d.dot(self.k[0]);
        let nd = d.x.abs() + d.y.abs() + d.z.abs();
        if c.abs() <= nd * self.err_mag[0] + f64::MIN_POSITIVE {
            let [p0, q0, _, _] = edge_vectors(tri, self.p as usize, self.q as usize);
            exact::det_sum(&[(d, p0, q0)])
        } else {
            c
        }
    }

    /// Sign description of the canonical edge for direction `d` (with `canon` its
    /// polynomial), including the symbolic perturbation.
    fn runs(
        &self,
        dir: DVec3,
        canon: &Poly<3>,
        exact_coeffs: bool,
        tri: &MovingTriangle,
    ) -> SignChanges<2> {
        let mut p = *canon;
        let mut noise = self.coeff_noise(dir, exact_coeffs);
        if p.is_zero() {
            // Symbolic perturbation: d + ε p + ε² q.
            let (pp, ex) = self.poly_ex(PERTURB_P, tri);
            if !pp.is_zero() {
                p = pp;
                noise = self.coeff_noise(PERTURB_P, ex);
            } else {
                let (pq, ex) = self.poly_ex(PERTURB_Q, tri);
                p = pq;
                noise = self.coeff_noise(PERTURB_Q, ex);
            }
        }
        if !p.is_finite() || p.is_zero() {
            return SignChanges::constant(0);
        }
        let r = quadratic_sign_changes(p.c, noise, 0.0, 1.0);
        if self.orient > 0 {
            r
        } else {
            SignChanges { s0: -r.s0, ..r }
        }
    }

    /// Uncertainty of the coefficients computed from the geometry (cancellation in
    /// the cross and dot products), used by the noise rule for tangencies; zero when
    /// they were computed exactly.
    #[inline]
    fn coeff_noise(&self, d: DVec3, exact_coeffs: bool) -> [f64; 3] {
        if exact_coeffs {
            return [0.0; 3];
        }
        let nd = d.x.abs() + d.y.abs() + d.z.abs();
        self.err_mag.map(|m| nd * m)
    }
}

/// `(p0, q0, Δp, Δq)` of the edge from vertex `p` to vertex `q`.
#[inline]
fn edge_vectors(tri: &MovingTriangle, p: usize, q: usize) -> [DVec3; 4] {
    let (p0, q0) = (tri.start[p], tri.start[q]);
    [p0, q0, tri.end[p] - p0, tri.end[q] - q0]
}

/// Whether vertex `i` comes first in the canonical order of edge `(i, j)`.
#[inline]
fn canonical_first(tri: &MovingTriangle, i: usize, j: usize) -> bool {
    let (a, b) = (tri.ids[i], tri.ids[j]);
    if a != b {
        return a < b;
    }
    let key = |v: usize| {
        let (s, e) = (tri.start[v], tri.end[v]);
        [s.x, s.y, s.z, e.x, e.y, e.z]
    };
    let (ka, kb) = (key(i), key(j));
    for t in 0..6 {
        if ka[t] != kb[t] {
            return ka[t] < kb[t];
        }
    }
    true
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

/// `D(u) = a(u) · (b(u) × c(u))` as a cubic. The constant term is computed exactly as
/// [`static_covers`] computes `a · (b × c)`; coefficients within rounding of zero are
/// recomputed exactly (so `D ≡ 0` is detected exactly).
pub(crate) fn orientation_cubic(tri: &MovingTriangle) -> (Poly<4>, [f64; 4]) {
    let [a0, b0, c0] = tri.start;
    let da = tri.end[0] - a0;
    let db = tri.end[1] - b0;
    let dc = tri.end[2] - c0;
    let bc0 = b0.cross(c0);
    let bc1 = b0.cross(dc) + db.cross(c0);
    let bc2 = db.cross(dc);
    let t0 = [(a0, b0, c0)];
    let t1 = [(a0, b0, dc), (a0, db, c0), (da, b0, c0)];
    let t2 = [(a0, db, dc), (da, b0, dc), (da, db, c0)];
    let t3 = [(da, db, dc)];
    let mut c = [
        a0.dot(bc0),
        a0.dot(bc1) + da.dot(bc0),
        a0.dot(bc2) + da.dot(bc1),
        da.dot(bc2),
    ];
    // Exact values only when D may be identically zero (all coefficients within
    // rounding of zero): `D ≡ 0` is then detected exactly, and a static triangle's sign
    // is exact (as in `static_covers`, which applies the same rule to its one term).
    let all_small = c
        .iter()
        .zip([&t0[..], &t1[..], &t2[..], &t3[..]])
        .all(|(&x, t)| exact::is_small(x, t));
    if all_small {
        c = [
            exact::det_sum(&t0),
            exact::det_sum(&t1),
            exact::det_sum(&t2),
            exact::det_sum(&t3),
        ];
    }
    let poly = Poly::new(c);
    let noise = [
        exact::det_mag(&t0),
        exact::det_mag(&t1),
        exact::det_mag(&t2),
        exact::det_mag(&t3),
    ]
    .map(|m| if all_small { 0.0 } else { 2.0 * exact::ERR * m });
    (poly, noise)
}

/// `D(u) = a(u) · (b(u) × c(u))` of a moving triangle, as the solver computes it
/// (coefficients within rounding of zero recomputed exactly). Its sign tells front
/// (`D < 0`) from back faces independently of the ray.
pub fn orientation_poly(tri: &MovingTriangle) -> Poly<4> {
    orientation_cubic(tri).0
}

/// The direction-independent part of the solver for one triangle on one segment:
/// canonical edge cross-product coefficients and the sign description of `D`.
/// Build it once per (triangle, segment) and reuse it for every sample ray.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)] // hot fields first
pub struct PreparedTriangle {
    valid: bool,
    is_static: bool,
    /// `D`'s sign description, compact (hot) and full (`d_runs`).
    d_changes: SignChanges<MAX_DEGREE>,
    /// Edges opposite vertex 0, 1, 2: `bc`, `ca`, `ab`.
    edges: [Edge; 3],
    d_poly: Poly<4>,
    d_runs: SignRuns,
    /// The triangle itself (for the rare exact path).
    tri: MovingTriangle,
}

impl PreparedTriangle {
    /// Prepares `tri` (all of the direction-independent work, including `D`'s roots).
    pub fn new(tri: &MovingTriangle) -> Self {
        let finite = tri
            .start
            .iter()
            .chain(tri.end.iter())
            .all(|v| v.is_finite());
        let edges = [
            Edge::new(tri, 1, 2),
            Edge::new(tri, 2, 0),
            Edge::new(tri, 0, 1),
        ];
        let (d_poly, d_noise) = orientation_cubic(tri);
        let valid =
            finite && d_poly.is_finite() && edges.iter().all(|e| e.k.iter().all(|k| k.is_finite()));
        let d_runs = if valid {
            d_poly.sign_runs_with_noise(0.0, 1.0, &d_noise)
        } else {
            SignRuns::constant(0, 0.0, 1.0)
        };
        let n = d_runs.len() - 1;
        let mut x = [0.0; MAX_DEGREE];
        x[..n].copy_from_slice(&d_runs.breaks()[1..=n]);
        let d_changes = SignChanges {
            s0: d_runs.signs()[0],
            n: n as u8,
            x,
        };
        Self {
            edges,
            d_changes,
            d_runs,
            is_static: tri.start == tri.end,
            valid,
            d_poly,
            tri: *tri,
        }
    }

    /// Whether the triangle does not move on this segment (then coverage is all or
    /// nothing and takes the [`static_covers`] path).
    pub fn is_static(&self) -> bool {
        self.is_static
    }

    /// `D(u) = a · (b × c)`.
    pub fn d_poly(&self) -> Poly<4> {
        self.d_poly
    }

    /// Sign description of `D` on `[0, 1]`.
    pub fn d_runs(&self) -> &SignRuns {
        &self.d_runs
    }

    /// Canonical (unoriented) edge polynomials for direction `dir`.
    #[inline]
    fn canonical(&self, dir: DVec3) -> [Poly<3>; 3] {
        if self.is_static {
            // What `poly` gives with the motion coefficients exactly zero.
            return [0, 1, 2].map(|k| Poly::new([self.edges[k].coeff0(dir, &self.tri), 0.0, 0.0]));
        }
        [
            self.edges[0].poly(dir, &self.tri),
            self.edges[1].poly(dir, &self.tri),
            self.edges[2].poly(dir, &self.tri),
        ]
    }

    /// Oriented edge polynomials `(e_bc, e_ca, e_ab)` for direction `dir`.
    pub fn edge_polys(&self, dir: DVec3) -> [Poly<3>; 3] {
        self.oriented(self.canonical(dir))
    }

    /// The canonical edge polynomials `c` with each edge's orientation applied.
    #[inline]
    fn oriented(&self, c: [Poly<3>; 3]) -> [Poly<3>; 3] {
        [0, 1, 2].map(|k| if self.edges[k].orient > 0 { c[k] } else { c[k].neg() })
    }

    /// The covered intervals for ray direction `dir` (see [`TrianglePolys::covered`]).
    #[inline]
    pub fn covered(&self, dir: DVec3, out: &mut impl Extend<(f64, f64)>) {
        self.covered_with_edges(dir, out);
    }

    /// [`Self::covered`], and the oriented edge polynomials ([`Self::edge_polys`])
    /// where it computed them on the way: always when the general path found
    /// coverage (a caller that keeps the geometry of what it covers then need not
    /// compute them again).
    #[inline]
    pub fn covered_with_edges(&self, dir: DVec3, out: &mut impl Extend<(f64, f64)>) -> Option<[Poly<3>; 3]> {
        if !self.valid || !dir.is_finite() {
            return None;
        }
        if self.is_static {
            if self.static_pred(dir) {
                out.extend(std::iter::once((0.0, 1.0)));
            }
            return None;
        }
        self.covered_general(dir, out).map(|canon| self.oriented(canon))
    }

    /// For a static triangle (one with no motion): whether the ray `s dir`, `s > 0`,
    /// hits it, what [`static_covers`] answers and [`Self::covered`] gives as
    /// `[(0, 1)]`; `false` for a moving one.
    #[inline]
    pub fn covers_static(&self, dir: DVec3) -> bool {
        self.valid && self.is_static && dir.is_finite() && self.static_pred(dir)
    }

    /// [`Self::covers_static`] and, where it covers, [`Self::static_point`]: the
    /// edges evaluated once for both (and no copy of the prepared state, which a
    /// [`TrianglePolys`] makes).
    #[inline]
    pub fn static_hit(&self, dir: DVec3) -> Option<(f64, [f64; 3])> {
        if !(self.valid && self.is_static && dir.is_finite()) {
            return None;
        }
        let sd = sign(self.d_poly.c[0]);
        if sd == 0 {
            return None;
        }
        let mut c = [0.0; 3];
        for (k, e) in self.edges.iter().enumerate() {
            c[k] = e.coeff0(dir, &self.tri);
            if self.static_sign(e, c[k]) * e.orient != sd {
                return None;
            }
        }
        Some(self.static_values(c))
    }

    /// For a static triangle: the hit distance and barycentrics of the ray
    /// `s dir`, what [`TrianglePolys::from_prepared`] gives for them at any `u`
    /// (bit for bit: the same constant polynomials, evaluated the same way).
    pub fn static_point(&self, dir: DVec3) -> (f64, [f64; 3]) {
        self.static_values([0, 1, 2].map(|k| self.edges[k].coeff0(dir, &self.tri)))
    }

    /// Distance and barycentrics from the canonical edge values `c` of a static triangle.
    #[inline]
    fn static_values(&self, c: [f64; 3]) -> (f64, [f64; 3]) {
        let edges = self.oriented(c.map(|x| Poly::new([x, 0.0, 0.0])));
        let e = edges.map(|p| p.eval(0.5));
        (distance_from(self.d_poly.eval(0.5), e), barycentrics_from_edges(e))
    }

    /// The sign of a static edge's value `c`, the symbolic perturbation deciding a zero.
    #[inline]
    fn static_sign(&self, e: &Edge, c: f64) -> i8 {
        let mut s = sign(c);
        if s == 0 {
            s = sign(e.coeff0(PERTURB_P, &self.tri));
        }
        if s == 0 {
            s = sign(e.coeff0(PERTURB_Q, &self.tri));
        }
        s
    }

    /// The static predicate on the `u = 0` geometry.
    fn static_pred(&self, dir: DVec3) -> bool {
        let sd = sign(self.d_poly.c[0]);
        if sd == 0 {
            return false;
        }
        self.edges.iter().all(|e| self.static_sign(e, e.coeff0(dir, &self.tri)) * e.orient == sd)
    }

    /// The general path (root solving), without the static shortcut; the canonical
    /// edge polynomials once all three are computed (always where it covers).
    fn covered_general(&self, dir: DVec3, out: &mut impl Extend<(f64, f64)>) -> Option<[Poly<3>; 3]> {
        // Fixed signs: D's from its precomputed runs, the edges' from their bounds,
        // edge by edge so that a contradiction rejects before the next edge is built.
        let mut fixed = [0i8; 4];
        let (mut pos, mut neg) = (false, false);
        if self.d_changes.n == 0 {
            let s = self.d_changes.s0;
            if s == 0 {
                return None;
            }
            fixed[3] = s;
            pos |= s > 0;
            neg |= s < 0;
        }
        let mut canon = [Poly::zero(); 3];
        let mut exact_coeffs = [false; 3];
        for k in 0..3 {
            let (p, ex) = self.edges[k].poly_ex(dir, &self.tri);
            canon[k] = p;
            exact_coeffs[k] = ex;
            if p.is_zero() {
                continue; // perturbed below
            }
            let s = p.fixed_sign_unit() * self.edges[k].orient;
            fixed[k] = s;
            pos |= s > 0;
            neg |= s < 0;
            if pos && neg {
                return None;
            }
        }
        if fixed.iter().all(|&s| s != 0) {
            // All fixed and (no contradiction) equal.
            out.extend(std::iter::once((0.0, 1.0)));
            return Some(canon);
        }
        // Full sign descriptions of the edges without a fixed sign; the fixed ones
        // only require their sign.
        let mut req: i8 = 0;
        for &s in &fixed {
            if s != 0 {
                req = s;
            }
        }
        // The varying descriptions, compactly: first sign, breakpoints (signs
        // alternate at each).
        let mut s = [0i8; 4];
        let mut xs = [[0.0f64; MAX_DEGREE]; 4];
        let mut ns = [0usize; 4];
        let mut nv = 0usize;
        if fixed[3] == 0 {
            s[0] = self.d_changes.s0;
            ns[0] = self.d_changes.n as usize;
            xs[0] = self.d_changes.x;
            nv = 1;
        }
        for k in 0..3 {
            if fixed[k] != 0 {
                continue;
            }
            let r = self.edges[k].runs(dir, &canon[k], exact_coeffs[k], &self.tri);
            if r.n == 0 {
                if r.s0 == 0 || (req != 0 && r.s0 != req) {
                    return Some(canon);
                }
                req = r.s0;
            } else {
                s[nv] = r.s0;
                ns[nv] = r.n as usize;
                xs[nv][..2].copy_from_slice(&r.x);
                nv += 1;
            }
        }
        if nv == 0 {
            if req != 0 {
                out.extend(std::iter::once((0.0, 1.0)));
            }
            return Some(canon);
        }
        sweep(nv, s, &xs, ns, req, out);
        Some(canon)
    }
}

/// Intervals of `[0, 1]` where the `nv` alternating sign descriptions (first sign
/// `s[k]`, breakpoints `xs[k][..ns[k]]`) all have the same nonzero sign, equal to
/// `req` when `req != 0`; touching pieces merged.
#[inline]
fn sweep(
    nv: usize,
    mut s: [i8; 4],
    xs: &[[f64; MAX_DEGREE]; 4],
    ns: [usize; 4],
    req: i8,
    out: &mut impl Extend<(f64, f64)>,
) {
    let mut idx = [0usize; 4];
    let mut x = 0.0f64;
    let mut buf = [(0.0f64, 0.0f64); MAX_INTERVALS + 3];
    let mut n = 0usize;
    loop {
        let mut s0 = req;
        let mut all = true;
        let mut next = 1.0f64;
        for k in 0..nv {
            let sk = s[k];
            if sk == 0 || (s0 != 0 && sk != s0) {
                all = false;
            } else {
                s0 = sk;
            }
            if idx[k] < ns[k] {
                next = next.min(xs[k][idx[k]]);
            }
        }
        if all && next > x {
            if n > 0 && buf[n - 1].1 == x {
                buf[n - 1].1 = next;
            } else if n < buf.len() {
                buf[n] = (x, next);
                n += 1;
            }
        }
        if next >= 1.0 {
            break;
        }
        for k in 0..nv {
            if idx[k] < ns[k] && xs[k][idx[k]] == next {
                idx[k] += 1;
                s[k] = -s[k];
            }
        }
        x = next;
    }
    out.extend(buf[..n].iter().copied());
}

/// A triangle and a ray direction: the polynomials of §2 and the solver on them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrianglePolys {
    prep: PreparedTriangle,
    dir: DVec3,
    /// Canonical edge polynomials (bc, ca, ab).
    canon: [Poly<3>; 3],
    /// Oriented edge polynomials `(e_bc, e_ca, e_ab)`.
    edges: [Poly<3>; 3],
}

impl TrianglePolys {
    /// The polynomials of `tri` for the ray direction `dir` (need not be unit length).
    pub fn new(dir: DVec3, tri: &MovingTriangle) -> Self {
        Self::from_prepared(dir, &PreparedTriangle::new(tri))
    }

    /// The same from a triangle prepared once for many rays.
    pub fn from_prepared(dir: DVec3, prep: &PreparedTriangle) -> Self {
        let canon = prep.canonical(dir);
        let edges = [0, 1, 2].map(|k| {
            if prep.edges[k].orient > 0 {
                canon[k]
            } else {
                canon[k].neg()
            }
        });
        Self {
            prep: *prep,
            dir,
            canon,
            edges,
        }
    }

    /// Sorted, disjoint, non-empty (`u0 < u1`) intervals of `u ∈ [0, 1]` where the ray
    /// hits the triangle in front of the eye; touching intervals are merged. Appends at
    /// most [`MAX_INTERVALS`] intervals to `out`.
    pub fn covered(&self, out: &mut impl Extend<(f64, f64)>) {
        self.prep.covered(self.dir, out);
    }

    /// The general (root-solving) path even for a static triangle; equal to
    /// [`Self::covered`] by construction for moving ones. For tests and benches.
    #[doc(hidden)]
    pub fn covered_general(&self, out: &mut impl Extend<(f64, f64)>) {
        if !self.prep.valid || !self.dir.is_finite() {
            return;
        }
        let _ = self.prep.covered_general(self.dir, out);
    }

    /// Hit distance `s(u) = D(u) / N(u)` along the ray, in units of `|dir|`. Meaningful
    /// inside the covered set (positive there). Never NaN or infinite: where it is
    /// undefined or overflows (`N(u) = 0`: a triangle degenerate to a segment seen
    /// edge-on) it is `f64::MAX`.
    pub fn distance(&self, u: f64) -> f64 {
        distance_from(self.prep.d_poly.eval(u), self.edges.map(|e| e.eval(u)))
    }

    /// Barycentrics of `(a, b, c)` at `u`: `(e_bc, e_ca, e_ab) / N`, clamped to `>= 0`
    /// and normalised to sum 1 (equal thirds where that is undefined).
    pub fn barycentrics(&self, u: f64) -> [f64; 3] {
        barycentrics_from_edges(self.edges.map(|e| e.eval(u)))
    }

    /// `(D, N)`: the hit distance is `D(u) / N(u)` with `D = a · (b × c)` (cubic) and
    /// `N = d · n(u) = e_bc + e_ca + e_ab` (quadratic). For depth comparisons: two hit
    /// distances cross where `D_i N_j - D_j N_i` (degree ≤ 5) changes sign; inside the
    /// covered set `N` has the sign of `D`.
    pub fn depth_poly(&self) -> (Poly<4>, Poly<3>) {
        let n = self.edges[0].add(&self.edges[1]).add(&self.edges[2]);
        (self.prep.d_poly, n)
    }

    /// Oriented edge polynomials `(e_bc, e_ca, e_ab)`.
    pub fn edge_polys(&self) -> [Poly<3>; 3] {
        self.edges
    }

    /// The direction-independent part.
    pub fn prepared(&self) -> &PreparedTriangle {
        &self.prep
    }

    /// The ray direction.
    pub fn dir(&self) -> DVec3 {
        self.dir
    }
}

/// Barycentrics of `(a, b, c)` from the oriented edge values `(e_bc, e_ca, e_ab)`
/// at one time: `e / N`, clamped to `>= 0` and normalised to sum 1 (equal thirds
/// where that is undefined).
pub fn barycentrics_from_edges(e: [f64; 3]) -> [f64; 3] {
    let n = e[0] + e[1] + e[2];
    let w = e.map(|x| if n != 0.0 { (x / n).max(0.0) } else { 0.0 });
    let s = w[0] + w[1] + w[2];
    if s > 0.0 && s.is_finite() {
        w.map(|x| x / s)
    } else {
        [1.0 / 3.0; 3]
    }
}

/// Hit distance `D / N` from `D` and the oriented edge values at one time;
/// `f64::MAX` where it is not finite.
pub fn distance_from(d: f64, e: [f64; 3]) -> f64 {
    let s = d / (e[0] + e[1] + e[2]);
    if s.is_finite() {
        s
    } else {
        f64::MAX
    }
}

/// Whether the ray `s dir`, `s > 0`, hits the static triangle `tri` (with mesh vertex
/// ids `ids`) in front of the eye: one evaluation per edge, no root solve. Agrees with
/// [`TrianglePolys::covered`] on a zero-motion triangle (`[(0, 1)]` or nothing),
/// including the canonical edge order and the symbolic perturbation.
pub fn static_covers(dir: DVec3, tri: [DVec3; 3], ids: [u32; 3]) -> bool {
    if !tri.iter().all(|v| v.is_finite()) || !dir.is_finite() {
        return false;
    }
    let t = MovingTriangle::fixed(tri, ids);
    // As `orientation_cubic` with zero motion (its other coefficients are exact zeros,
    // always "small").
    let t0 = [(tri[0], tri[1], tri[2])];
    let mut d0 = tri[0].dot(tri[1].cross(tri[2]));
    if exact::is_small(d0, &t0) {
        d0 = exact::det_sum(&t0);
    }
    let sd = sign(d0);
    if sd == 0 || !d0.is_finite() {
        return false;
    }
    [(1usize, 2usize), (2, 0), (0, 1)].iter().all(|&(i, j)| {
        let (p, q, orient) = if canonical_first(&t, i, j) {
            (i, j, 1)
        } else {
            (j, i, -1)
        };
        let (p0, q0) = (tri[p], tri[q]);
        let k0 = p0.cross(q0);
        if !k0.is_finite() {
            return false;
        }
        let n = |v: DVec3| v.x.abs() + v.y.abs() + v.z.abs();
        let m = n(p0) * n(q0);
        // The constant coefficient exactly as `Edge::poly` computes it.
        let zero = exact::cross_sum_is_zero(&[(p0, q0)]);
        let coeff = |d: DVec3| {
            if zero {
                return 0.0;
            }
            let c = d.dot(k0);
            if c.abs() <= n(d) * (exact::ERR * m) + f64::MIN_POSITIVE {
                exact::det_sum(&[(d, p0, q0)])
            } else {
                c
            }
        };
        let mut s = sign(coeff(dir));
        if s == 0 {
            s = sign(coeff(PERTURB_P));
        }
        if s == 0 {
            s = sign(coeff(PERTURB_Q));
        }
        s * orient == sd
    })
}

/// A cheap, conservative test that a ray misses a moving triangle during a
/// sub-interval of its segment, before any preparation or root solve: the edge
/// functions `e_ab(u) = d · (a(u) × b(u))` and `D(u)` are bounded on `[u0, u1]`
/// by their Bernstein coefficients, with margins for every rounding of the plain
/// `f64` evaluation; when two of them have opposite fixed signs there (or `D` is
/// fixed at zero), no `u` of the sub-interval has all four of one sign, so the
/// exact solver finds nothing there either. It never says "misses" for a covered
/// `u`; it may fail to say it for an uncovered one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuickReject {
    /// Per edge (bc, ca, ab, in triangle order): `a(u) × b(u) = k0 + u k1 + u² k2`.
    k: [[DVec3; 3]; 3],
    /// Per edge: a bound on the rounding of `d · k_i`, divided by `|d|₁`.
    err: [f64; 3],
    d_poly: Poly<4>,
    /// A bound on the rounding of `D`'s coefficients.
    d_err: f64,
}

/// The coefficients of `a(u) × b(u) = k0 + u k1 + u² k2` for `a(u) = p0 + u dp`,
/// `b(u) = q0 + u dq`: an edge function along `d` is `d · k_i` per coefficient.
#[inline]
pub(crate) fn moving_cross(p0: DVec3, q0: DVec3, dp: DVec3, dq: DVec3) -> [DVec3; 3] {
    [p0.cross(q0), p0.cross(dq) + dp.cross(q0), dp.cross(dq)]
}

impl QuickReject {
    pub fn new(tri: &MovingTriangle) -> Self {
        let n = |v: DVec3| v.x.abs() + v.y.abs() + v.z.abs();
        let edge = |i: usize, j: usize| {
            let (p0, q0) = (tri.start[i], tri.start[j]);
            let (dp, dq) = (tri.end[i] - p0, tri.end[j] - q0);
            let k = moving_cross(p0, q0, dp, dq);
            // As the solver's `err_mag`, summed over the three coefficients, plus
            // the rounding of `end - start` (one ulp of each).
            let m = n(p0) * n(q0) + n(p0) * n(dq) + n(dp) * n(q0) + n(dp) * n(dq);
            let m = m + 4.0 * f64::EPSILON * (n(tri.end[i]) + n(p0)) * (n(tri.end[j]) + n(q0));
            (k, exact::ERR * m)
        };
        let (k0, e0) = edge(1, 2);
        let (k1, e1) = edge(2, 0);
        let (k2, e2) = edge(0, 1);
        let (d_poly, noise) = orientation_cubic(tri);
        let d_err = noise.iter().sum::<f64>() + 4.0 * exact::ERR * d_poly.c.iter().map(|c| c.abs()).sum::<f64>();
        QuickReject { k: [k0, k1, k2], err: [e0, e1, e2], d_poly, d_err }
    }

    /// Whether the ray `s dir`, `s > 0`, certainly meets the triangle at no `u` of
    /// `[u0, u1] ⊂ [0, 1]`.
    #[inline]
    pub fn misses(&self, dir: DVec3, u0: f64, u1: f64) -> bool {
        self.along(dir).is_some_and(|a| a.misses(u0, u1))
    }

    /// The direction-dependent part of [`Self::misses`], for testing several
    /// sub-intervals against one ray (`None`: a direction it cannot judge).
    #[inline]
    pub fn along(&self, dir: DVec3) -> Option<QuickRejectAlong<'_>> {
        if !dir.is_finite() {
            return None;
        }
        let c = self.k.map(|k| [dir.dot(k[0]), dir.dot(k[1]), dir.dot(k[2])]);
        Some(QuickRejectAlong { q: self, c, nd: dir.x.abs() + dir.y.abs() + dir.z.abs() })
    }
}

/// A [`QuickReject`] along one ray direction: the edge functions' coefficients.
#[derive(Debug, Clone, Copy)]
pub struct QuickRejectAlong<'q> {
    q: &'q QuickReject,
    /// Per edge, `d · k_i`.
    c: [[f64; 3]; 3],
    /// `|d|₁`.
    nd: f64,
}

impl QuickRejectAlong<'_> {
    /// [`QuickReject::misses`] on `[u0, u1]` for this direction.
    #[inline]
    pub fn misses(&self, u0: f64, u1: f64) -> bool {
        let w = u1 - u0;
        let nd = self.nd;
        let (mut pos, mut neg) = (false, false);
        for e in 0..3 {
            let c = self.c[e];
            // On [u0, u1] as v ∈ [0, 1]: p(u0 + w v).
            let a0 = c[0] + u0 * (c[1] + u0 * c[2]);
            let a1 = w * (c[1] + 2.0 * u0 * c[2]);
            let a2 = w * w * c[2];
            // Bernstein coefficients of the quadratic on [0, 1].
            let (b0, b1, b2) = (a0, a0 + 0.5 * a1, a0 + a1 + a2);
            let err = 2.0 * (nd * self.q.err[e] + 8.0 * f64::EPSILON * (c[0].abs() + c[1].abs() + c[2].abs()));
            let lo = b0.min(b1).min(b2);
            let hi = b0.max(b1).max(b2);
            if !(lo.is_finite() && hi.is_finite()) {
                return false;
            }
            pos |= lo > err;
            neg |= hi < -err;
        }
        if pos && neg {
            return true;
        }
        let local = self.q.d_poly.compose_affine(u0, w);
        let (lo, hi) = local.bounds_unit();
        let err = 2.0 * self.q.d_err;
        pos |= lo > err;
        neg |= hi < -err;
        pos && neg
    }
}
