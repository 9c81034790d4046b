//! Property and closed-form tests of the exact coverage solver (`staa::coverage`).
//!
//! Size (about 1200 lines): one test binary for the solver on purpose: every test
//! shares the independent reference below and its tolerances.
//!
//! The reference ("brute force") is independent of the solver: it evaluates the
//! geometric predicate directly (`d · (b(u) × c(u))` from linearly interpolated
//! vertices, `a · (b × c)`), with analytic derivatives, samples each function densely
//! in `u`, inserts its extrema (found by bisection on the sampled derivative, and for
//! the cubic on its sampled second derivative), so that it is monotone between
//! consecutive points, and bisects every sign change to ~1e-13. Nothing is missed by
//! the sampling step: short intervals come from extrema, which are always inserted.
//!
//! Tolerances (relative to the problem): near each reference breakpoint, and near each
//! extremum or end where the function is within its rounding noise, the answer is
//! undetermined by `f64` input. The noise is `δ = 64 ε M` with `M` the magnitude of the
//! products summed (`|d| (|a0|+|Δa|) (|b0|+|Δb|)` for an edge, the triple product of
//! such sums for `D`), and the undetermined window has half-width
//! `2 min(δ/|f'|, √(2δ/|f''|), ∛(6δ/|f'''|)) + 1e-12`. The symmetric difference between
//! the solver's and the reference's covered sets must lie inside those windows: that
//! bounds both endpoint errors and the total length error, and catches missing,
//! spurious or sliver intervals anywhere else.

use glam::DVec3;
use proptest::prelude::*;
use staa::coverage::{
    static_covers, MovingTriangle, PreparedTriangle, TrianglePolys, PERTURB_P, PERTURB_Q,
};

fn cases() -> u32 {
    std::env::var("STAA_PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000)
}

// ---------------------------------------------------------------------------------
// Small deterministic RNG for building configurations from a proptest seed.

mod rng_support;
use rng_support::Rng;

// ---------------------------------------------------------------------------------
// Brute-force reference.

#[derive(Clone, Copy)]
struct Lin {
    p0: DVec3,
    dp: DVec3,
}

impl Lin {
    fn at(&self, u: f64) -> DVec3 {
        self.p0 + u * self.dp
    }
}

/// One of the four functions: value, first, second, third derivative at `u`.
#[derive(Clone, Copy)]
enum Func {
    /// `dir · (p(u) × q(u))`.
    Edge { dir: DVec3, p: Lin, q: Lin },
    /// `a · (b × c)`.
    Orient { a: Lin, b: Lin, c: Lin },
}

impl Func {
    fn eval(&self, u: f64) -> f64 {
        match *self {
            Func::Edge { dir, p, q } => dir.dot(p.at(u).cross(q.at(u))),
            Func::Orient { a, b, c } => a.at(u).dot(b.at(u).cross(c.at(u))),
        }
    }
    fn d1(&self, u: f64) -> f64 {
        match *self {
            Func::Edge { dir, p, q } => dir.dot(p.dp.cross(q.at(u)) + p.at(u).cross(q.dp)),
            Func::Orient { a, b, c } => {
                let (a_, b_, c_) = (a.at(u), b.at(u), c.at(u));
                a.dp.dot(b_.cross(c_)) + a_.dot(b.dp.cross(c_)) + a_.dot(b_.cross(c.dp))
            }
        }
    }
    fn d2(&self, u: f64) -> f64 {
        match *self {
            Func::Edge { dir, p, q } => 2.0 * dir.dot(p.dp.cross(q.dp)),
            Func::Orient { a, b, c } => {
                let (a_, b_, c_) = (a.at(u), b.at(u), c.at(u));
                2.0 * (a.dp.dot(b.dp.cross(c_))
                    + a.dp.dot(b_.cross(c.dp))
                    + a_.dot(b.dp.cross(c.dp)))
            }
        }
    }
    fn d3(&self) -> f64 {
        match *self {
            Func::Edge { .. } => 0.0,
            Func::Orient { a, b, c } => 6.0 * a.dp.dot(b.dp.cross(c.dp)),
        }
    }
    fn magnitude(&self) -> f64 {
        let m = |l: Lin| l.p0.length() + l.dp.length();
        match *self {
            Func::Edge { dir, p, q } => dir.length() * m(p) * m(q),
            Func::Orient { a, b, c } => m(a) * m(b) * m(c),
        }
    }
}

/// Bisection for a sign change of `g` on `[a, b]` (`g(a)`, `g(b)` opposite signs).
fn bisect(g: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let ga = g(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b || b - a < 1e-14 {
            break;
        }
        let gm = g(m);
        if gm == 0.0 {
            return m;
        }
        if (gm < 0.0) == (ga < 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

const SAMPLES: usize = 192;

/// Roots (sign changes) of `f` on `[0, 1]` plus undetermined windows.
fn brute_roots(f: &Func, windows: &mut Vec<(f64, f64)>) -> Vec<f64> {
    let n = SAMPLES;
    let mut pts: Vec<f64> = (0..=n).map(|i| i as f64 / n as f64).collect();
    // Inflection (cubic only): make f' monotone between points.
    if let Func::Orient { .. } = f {
        let g2 = |u: f64| f.d2(u);
        let mut extra = Vec::new();
        for w in pts.windows(2) {
            if (g2(w[0]) < 0.0) != (g2(w[1]) < 0.0) {
                extra.push(bisect(&g2, w[0], w[1]));
            }
        }
        pts.extend(extra);
        pts.sort_by(f64::total_cmp);
    }
    // Extrema: sign changes of f'.
    let g1 = |u: f64| f.d1(u);
    let mut extrema = Vec::new();
    for w in pts.windows(2) {
        let (x, y) = (g1(w[0]), g1(w[1]));
        if x != 0.0 && y != 0.0 && (x < 0.0) != (y < 0.0) {
            extrema.push(bisect(&g1, w[0], w[1]));
        } else if x == 0.0 {
            extrema.push(w[0]);
        }
    }
    pts.extend(extrema.iter().copied());
    pts.sort_by(f64::total_cmp);
    pts.dedup();
    let delta = 64.0 * f64::EPSILON * f.magnitude();
    let window = |u: f64| {
        let a = f.d1(u).abs();
        let b = f.d2(u).abs();
        let c = f.d3().abs();
        let mut w = f64::INFINITY;
        if a > 0.0 {
            w = w.min(delta / a);
        }
        if b > 0.0 {
            w = w.min((2.0 * delta / b).sqrt());
        }
        if c > 0.0 {
            w = w.min((6.0 * delta / c).cbrt());
        }
        if !w.is_finite() {
            w = 1.0;
        }
        2.0 * w + 1e-12
    };
    // Near-zero extrema and ends are undetermined too.
    for &u in extrema.iter().chain([0.0, 1.0].iter()) {
        if f.eval(u).abs() <= delta {
            let w = window(u);
            windows.push((u - w, u + w));
        }
    }
    let g = |u: f64| f.eval(u);
    let mut roots = Vec::new();
    for w in pts.windows(2) {
        let (x, y) = (g(w[0]), g(w[1]));
        if x != 0.0 && y != 0.0 && (x < 0.0) != (y < 0.0) {
            let r = bisect(&g, w[0], w[1]);
            let h = window(r);
            windows.push((r - h, r + h));
            roots.push(r);
        } else if x == 0.0 && w[0] > 0.0 {
            let h = window(w[0]);
            windows.push((w[0] - h, w[0] + h));
            roots.push(w[0]);
        }
    }
    roots
}

struct Reference {
    covered: Vec<(f64, f64)>,
    windows: Vec<(f64, f64)>,
}

/// The reference covered set. `zero_edges[k]`: the test constructed edge `k`
/// (opposite vertex `k`) so that its edge function is identically zero: its sign is
/// then defined by the perturbation `p`, then `q`.
fn brute(tri: &MovingTriangle, d: DVec3, zero_edges: [bool; 3]) -> Reference {
    let funcs = brute_funcs(tri, d, zero_edges);
    brute_with(&funcs)
}

/// The four functions (edges opposite a, b, c, then `D`) of the reference.
fn brute_funcs(tri: &MovingTriangle, d: DVec3, zero_edges: [bool; 3]) -> Vec<Func> {
    let lin = |i: usize| Lin {
        p0: tri.start[i],
        dp: tri.end[i] - tri.start[i],
    };
    let mut funcs: Vec<Func> = Vec::new();
    for (k, &zero) in zero_edges.iter().enumerate() {
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        let dir = if zero {
            let fp = Func::Edge {
                dir: PERTURB_P,
                p: lin(i),
                q: lin(j),
            };
            let all_zero = (0..=8).all(|s| fp.eval(s as f64 / 8.0) == 0.0);
            if all_zero {
                PERTURB_Q
            } else {
                PERTURB_P
            }
        } else {
            d
        };
        funcs.push(Func::Edge {
            dir,
            p: lin(i),
            q: lin(j),
        });
    }
    funcs.push(Func::Orient {
        a: lin(0),
        b: lin(1),
        c: lin(2),
    });
    funcs
}

fn brute_with(funcs: &[Func]) -> Reference {
    let mut windows = Vec::new();
    let mut cuts = vec![0.0, 1.0];
    for f in funcs {
        cuts.extend(brute_roots(f, &mut windows));
    }
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let mut covered: Vec<(f64, f64)> = Vec::new();
    for w in cuts.windows(2) {
        if w[1] <= w[0] {
            continue;
        }
        let m = 0.5 * (w[0] + w[1]);
        let s: Vec<f64> = funcs.iter().map(|f| f.eval(m)).collect();
        let _ = &s;
        let inside = s.iter().all(|&x| x > 0.0) || s.iter().all(|&x| x < 0.0);
        if inside {
            match covered.last_mut() {
                Some(last) if last.1 == w[0] => last.1 = w[1],
                _ => covered.push((w[0], w[1])),
            }
        }
    }
    Reference { covered, windows }
}

/// The solver's output, checked for well-formedness.
fn solve(tri: &MovingTriangle, d: DVec3) -> Result<Vec<(f64, f64)>, TestCaseError> {
    let tp = TrianglePolys::new(d, tri);
    let mut out = Vec::new();
    tp.covered(&mut out);
    let mut general = Vec::new();
    tp.covered_general(&mut general);
    prop_assert_eq!(&out, &general, "static shortcut and general path differ");
    // The visibility stage's call: the same intervals, and where it returns the edge
    // polynomials it computed on the way, bit for bit those `edge_polys` gives.
    let prep = PreparedTriangle::new(tri);
    let mut with = Vec::new();
    let edges = prep.covered_with_edges(d, &mut with);
    prop_assert_eq!(&with, &out);
    prop_assert!(out.is_empty() || tri.start == tri.end || edges.is_some(), "covered without its edges");
    if let Some(e) = edges {
        let want = prep.edge_polys(d);
        for k in 0..3 {
            prop_assert!(e[k].c.iter().zip(&want[k].c).all(|(a, b)| a.to_bits() == b.to_bits()), "edge {k}: {:?} vs {:?}", e[k], want[k]);
        }
    }
    let mut prev = f64::NEG_INFINITY;
    for &(a, b) in &out {
        prop_assert!(
            a.is_finite() && b.is_finite(),
            "non-finite interval {:?}",
            out
        );
        prop_assert!(
            (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b),
            "outside [0,1]: {:?}",
            out
        );
        prop_assert!(a < b, "empty interval: {:?}", out);
        prop_assert!(a > prev, "unsorted or touching: {:?}", out);
        prev = b;
        for u in [a, 0.5 * (a + b), b] {
            prop_assert!(tp.distance(u).is_finite());
            let w = tp.barycentrics(u);
            prop_assert!(w.iter().all(|x| x.is_finite() && *x >= 0.0));
            prop_assert!((w[0] + w[1] + w[2] - 1.0).abs() < 1e-12);
        }
    }
    Ok(out)
}

/// `A △ B` as intervals.
fn sym_diff(a: &[(f64, f64)], b: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut ev: Vec<f64> = a
        .iter()
        .chain(b.iter())
        .flat_map(|&(x, y)| [x, y])
        .collect();
    ev.push(0.0);
    ev.push(1.0);
    ev.sort_by(f64::total_cmp);
    ev.dedup();
    let inside = |s: &[(f64, f64)], u: f64| s.iter().any(|&(x, y)| u > x && u < y);
    let mut out: Vec<(f64, f64)> = Vec::new();
    for w in ev.windows(2) {
        let m = 0.5 * (w[0] + w[1]);
        if inside(a, m) != inside(b, m) {
            match out.last_mut() {
                Some(l) if l.1 == w[0] => l.1 = w[1],
                _ => out.push((w[0], w[1])),
            }
        }
    }
    out
}

fn measure(s: &[(f64, f64)]) -> f64 {
    s.iter().map(|&(a, b)| b - a).sum()
}

/// Compares the solver with the reference (see the file docs).
fn check(tri: &MovingTriangle, d: DVec3, zero_edges: [bool; 3]) -> Result<(), TestCaseError> {
    let got = solve(tri, d)?;
    let r = brute(tri, d, zero_edges);
    let diff = sym_diff(&got, &r.covered);
    let mut win = r.windows.clone();
    win.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut merged: Vec<(f64, f64)> = Vec::new();
    for w in win {
        match merged.last_mut() {
            Some(l) if w.0 <= l.1 => l.1 = l.1.max(w.1),
            _ => merged.push(w),
        }
    }
    for &(a, b) in &diff {
        let ok = merged.iter().any(|&(x, y)| x <= a && b <= y);
        prop_assert!(
            ok,
            "solver {:?} vs reference {:?}: difference ({:e}, {:e}) of length {:e} outside the undetermined windows {:?}\n{:?} d = {:?}",
            got, r.covered, a, b, b - a, merged, tri, d
        );
    }
    let _ = measure(&diff);
    // Where the reference is clearly covered (every function well clear of its
    // noise at an interval's midpoint), the hit is in front and the barycentrics
    // reproduce the hit point.
    let tp = TrianglePolys::new(d, tri);
    let funcs = brute_funcs(tri, d, zero_edges);
    for &(a, b) in &got {
        let m = 0.5 * (a + b);
        if funcs.iter().all(|f| f.eval(m).abs() > 1e-6 * f.magnitude()) {
            let s = tp.distance(m);
            prop_assert!(s > 0.0, "covered at {} but not in front: s = {}", m, s);
            if !zero_edges.iter().any(|&z| z) {
                let w = tp.barycentrics(m);
                let p = tri.at(m);
                let hit = w[0] * p[0] + w[1] * p[1] + w[2] * p[2];
                let scale = p.iter().map(|v| v.length()).fold(0.0, f64::max);
                prop_assert!(
                    (hit - s * d).length() <= 1e-4 * scale,
                    "hit point {:?} vs {:?}",
                    hit,
                    s * d
                );
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------
// Families.

/// A random direction towards the triangle at a random instant (hits are likely),
/// jittered outwards sometimes.
fn aim(rng: &mut Rng, tri: &MovingTriangle) -> DVec3 {
    let u = rng.f();
    let p = tri.at(u);
    let (mut w0, mut w1) = (rng.range(-0.3, 1.3), rng.range(-0.3, 1.3));
    if w0 + w1 > 1.3 {
        w0 = 1.3 - w0;
        w1 = 1.3 - w1;
    }
    let x = p[0] + w0 * (p[1] - p[0]) + w1 * (p[2] - p[0]);
    if x.length() == 0.0 {
        DVec3::Z
    } else {
        x
    }
}

fn random_triangle(rng: &mut Rng) -> MovingTriangle {
    let scale = 10f64.powf(rng.range(-6.0, 6.0));
    let size = rng.range(0.05, 1.0);
    let motion = size * 10f64.powf(rng.range(-9.0, 3.0));
    let centre = DVec3::new(
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
        rng.range(-0.5, 3.0),
    );
    let shift = rng.v(motion);
    let mut start = [DVec3::ZERO; 3];
    let mut end = [DVec3::ZERO; 3];
    for i in 0..3 {
        start[i] = (centre + rng.v(size)) * scale;
        // Mostly rigid translation plus some deformation.
        end[i] = start[i] + (shift + 0.3 * rng.v(motion)) * scale;
    }
    MovingTriangle {
        start,
        end,
        ids: ids(rng),
    }
}

fn ids(rng: &mut Rng) -> [u32; 3] {
    let base = rng.pick(1000) as u32;
    match rng.pick(6) {
        0 => [base, base + 1, base + 2],
        1 => [base, base + 2, base + 1],
        2 => [base + 1, base, base + 2],
        3 => [base + 1, base + 2, base],
        4 => [base + 2, base, base + 1],
        _ => [base + 2, base + 1, base],
    }
}

fn random_scale(rng: &mut Rng) -> f64 {
    10f64.powf(rng.range(-6.0, 6.0))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn random_moving_triangles(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let tri = random_triangle(&mut rng);
        let d = aim(&mut rng, &tri);
        check(&tri, d, [false; 3])?;
    }

    /// Keys as the renderer stores them: f32 positions, the end key computed per
    /// vertex in f32 (a pure translation then leaves tiny, rounding-sized quadratic
    /// and cubic coefficients: the far-away vertex of such a parabola once made the
    /// tangency test drop real coverage — issue 3, a moving sphere's front face).
    #[test]
    fn f32_keys_under_translation(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let size = rng.range(0.005, 0.5);
        let centre = DVec3::new(rng.range(-1.5, 1.5), rng.range(-1.5, 1.5), -rng.range(1.0, 8.0));
        let amount = rng.range(0.01, 2.0);
        let shift = rng.v(amount).as_vec3();
        let mut start = [DVec3::ZERO; 3];
        let mut end = [DVec3::ZERO; 3];
        for i in 0..3 {
            let p = (centre + rng.v(size)).as_vec3();
            start[i] = p.as_dvec3();
            end[i] = (p + shift).as_dvec3();
        }
        let tri = MovingTriangle { start, end, ids: ids(&mut rng) };
        let d = aim(&mut rng, &tri);
        check(&tri, d, [false; 3])?;
    }

    #[test]
    fn zero_motion(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let mut tri = random_triangle(&mut rng);
        tri.end = tri.start;
        let d = aim(&mut rng, &tri);
        check(&tri, d, [false; 3])?;
    }

    /// Collinear (zero area throughout) or coincident vertices.
    #[test]
    fn collinear_or_coincident(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let mut tri = random_triangle(&mut rng);
        let t0 = rng.range(-1.0, 2.0);
        let t1 = if rng.pick(2) == 0 { t0 } else { rng.range(-1.0, 2.0) };
        match rng.pick(3) {
            0 => {
                tri.start[2] = tri.start[0] + t0 * (tri.start[1] - tri.start[0]);
                tri.end[2] = tri.end[0] + t1 * (tri.end[1] - tri.end[0]);
            }
            1 => {
                tri.start[2] = tri.start[0];
                tri.end[2] = tri.end[0];
            }
            _ => {
                tri.start[1] = tri.start[0];
            }
        }
        let d = aim(&mut rng, &tri);
        let got = solve(&tri, d)?;
        if tri.start[2] == tri.start[0] && tri.end[2] == tri.end[0] {
            prop_assert!(got.is_empty(), "coincident vertices cover {:?}", got);
        }
        check(&tri, d, [false; 3])?;
    }

    /// Vertex c crosses the line ab at some instant: zero area there, orientation
    /// flips (at an end of the segment sometimes).
    #[test]
    fn zero_area_instant_and_flip(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let mut tri = random_triangle(&mut rng);
        let us = match rng.pick(4) { 0 => 0.0, 1 => 1.0, _ => rng.f() };
        let p = tri.at(us);
        let t = rng.range(-0.5, 1.5);
        let target = p[0] + t * (p[1] - p[0]);
        // Move c so that c(us) = target, keeping its velocity.
        let vel = tri.end[2] - tri.start[2];
        let vel = if vel.length() == 0.0 { rng.v(1.0) * (p[1] - p[0]).length() } else { vel };
        tri.start[2] = target - us * vel;
        tri.end[2] = tri.start[2] + vel;
        let d = aim(&mut rng, &tri);
        check(&tri, d, [false; 3])?;
    }

    /// A vertex passes through the eye (sometimes at a segment end).
    #[test]
    fn vertex_through_eye(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let s = random_scale(&mut rng);
        let us = match rng.pick(4) { 0 => 0.0, 1 => 1.0, _ => rng.f() };
        let va = rng.v(1.0) * s;
        let start = [-us * va, (rng.v(1.0) + DVec3::Z) * s, (rng.v(1.0) + DVec3::Z) * s];
        let mut end = [(1.0 - us) * va, DVec3::ZERO, DVec3::ZERO];
        for i in 1..3 {
            end[i] = start[i] + rng.v(1.0) * s * 10f64.powf(rng.range(-3.0, 0.5));
        }
        let tri = MovingTriangle { start, end, ids: ids(&mut rng) };
        let d = aim(&mut rng, &tri);
        check(&tri, d, [false; 3])?;
    }

    /// Triangles passing behind the eye (through the plane z = 0).
    #[test]
    fn passing_behind_the_eye(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let s = random_scale(&mut rng);
        let mut start = [DVec3::ZERO; 3];
        let mut end = [DVec3::ZERO; 3];
        let dz = rng.range(-4.0, -1.0);
        for i in 0..3 {
            start[i] = (rng.v(1.0) + DVec3::new(0.0, 0.0, rng.range(0.5, 2.0))) * s;
            end[i] = start[i] + (DVec3::new(0.0, 0.0, dz) + 0.3 * rng.v(1.0)) * s;
        }
        let tri = MovingTriangle { start, end, ids: ids(&mut rng) };
        let d = if rng.pick(2) == 0 { aim(&mut rng, &tri) } else { -aim(&mut rng, &tri) };
        check(&tri, d, [false; 3])?;
    }

    /// The ray exactly through a static edge or a static vertex (exact dyadic
    /// arithmetic, so the edge functions are identically zero and the symbolic
    /// perturbation decides); the rest of the triangle moves or not.
    #[test]
    fn sample_exactly_on_edge_or_vertex(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let off = DVec3::new(0.0, 0.0, 6.0);
        let a = rng.dyadic_v() + off;
        let b = rng.dyadic_v() + off;
        let c0 = rng.dyadic_v() + off;
        let c1 = if rng.pick(3) == 0 { c0 } else { rng.dyadic_v() + off };
        let through_vertex = rng.pick(2) == 0;
        let d = if through_vertex {
            a
        } else {
            // Dyadic point of the edge: a + (k/8)(b - a).
            a + (rng.pick(9) as f64 / 8.0) * (b - a)
        };
        // Edge ab is opposite vertex c (index 2); edge ca (index 1) contains a.
        let zero_edges = if through_vertex || d == a {
            [false, true, true]
        } else if d == b {
            [true, false, true]
        } else {
            [false, false, true]
        };
        let tri = MovingTriangle { start: [a, b, c0], end: [a, b, c1], ids: ids(&mut rng) };
        let tp = TrianglePolys::new(d, &tri);
        let e = tp.edge_polys();
        for k in 0..3 {
            if zero_edges[k] {
                prop_assert!(e[k].is_zero(), "edge {} not identically zero: {:?}", k, e[k]);
            }
        }
        check(&tri, d, zero_edges)?;
    }

    /// An edge touches the ray tangentially (double root of its edge function) at
    /// `u*`, sometimes at a segment end, sometimes nearly (two close roots).
    #[test]
    fn tangent_coverage(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let tri = tangent_triangle(&mut rng);
        let d = tri.1;
        check(&tri.0, d, [false; 3])?;
    }

    /// Roots at the segment ends: an edge passes through the ray exactly at u = 0
    /// or u = 1.
    #[test]
    fn roots_at_segment_ends(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let s = random_scale(&mut rng);
        let x = (rng.v(0.5) + DVec3::Z * 2.0) * s;
        let h = rng.v(1.0) * s;
        let us = (rng.pick(2)) as f64;
        let va = rng.v(1.0) * s * 10f64.powf(rng.range(-4.0, 0.5));
        let vb = rng.v(1.0) * s * 10f64.powf(rng.range(-4.0, 0.5));
        let a0 = x + h - us * va;
        let b0 = x - h - us * vb;
        let c0 = x + rng.v(1.0) * s;
        let c1 = c0 + rng.v(1.0) * s * 0.1;
        let tri = MovingTriangle { start: [a0, b0, c0], end: [a0 + va, b0 + vb, c1], ids: ids(&mut rng) };
        check(&tri, x, [false; 3])?;
    }

    /// `static_covers` and `PreparedTriangle::covers_static` agree with the general
    /// path on zero-motion triangles, including rays exactly through edges and
    /// vertices (tie-breaking).
    #[test]
    fn static_covers_agrees(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let (tri, d) = if rng.pick(2) == 0 {
            let t = random_triangle(&mut rng);
            let d = aim(&mut rng, &t);
            (t.start, d)
        } else {
            let off = DVec3::new(0.0, 0.0, 6.0);
            let t = [rng.dyadic_v() + off, rng.dyadic_v() + off, rng.dyadic_v() + off];
            let i = rng.pick(3) as usize;
            let j = (i + 1 + rng.pick(2) as usize) % 3;
            let d = t[i] + (rng.pick(9) as f64 / 8.0) * (t[j] - t[i]);
            (t, d)
        };
        let ids = ids(&mut rng);
        let mt = MovingTriangle::fixed(tri, ids);
        let tp = TrianglePolys::new(d, &mt);
        let mut general = Vec::new();
        tp.covered_general(&mut general);
        prop_assert!(general.is_empty() || general == vec![(0.0, 1.0)], "{:?}", general);
        prop_assert_eq!(static_covers(d, tri, ids), !general.is_empty());
        // The visibility stage's form of the same predicate, on a prepared triangle.
        let prep = PreparedTriangle::new(&mt);
        prop_assert_eq!(prep.covers_static(d), !general.is_empty());
        // And its hit: the distance and barycentrics of the general polynomials, bit
        // for bit, where it covers (and `static_point` gives them whether or not).
        let bits = |(s, b): (f64, [f64; 3])| (s.to_bits(), b.map(f64::to_bits));
        let want = bits((tp.distance(0.5), tp.barycentrics(0.5)));
        prop_assert_eq!(prep.static_hit(d).map(bits), (!general.is_empty()).then_some(want));
        prop_assert_eq!(bits(prep.static_point(d)), want);
    }
}

/// A triangle whose edge ab touches the ray `x` at `u*` (double root), returned with
/// the ray direction.
fn tangent_triangle(rng: &mut Rng) -> (MovingTriangle, DVec3) {
    let s = random_scale(rng);
    let x = (rng.v(0.5) + DVec3::Z * 2.0) * s;
    let h = rng.v(1.0) * s;
    let us = match rng.pick(4) {
        0 => 0.0,
        1 => 1.0,
        _ => rng.f(),
    };
    // e(u*) = 0 by construction (a(u*) = x + h, b(u*) = x - h); e'(u*) = 0 needs
    // (Δa + Δb) · (x × h) = 0.
    let da = rng.v(1.0) * s;
    let mut db = -da + rng.range(-1.0, 1.0) * x + rng.range(-1.0, 1.0) * h;
    if rng.pick(3) == 0 {
        // Nearly tangent: two close roots or none.
        db += rng.v(1.0) * s * 10f64.powf(rng.range(-10.0, -3.0));
    }
    let a0 = x + h - us * da;
    let b0 = x - h - us * db;
    let c0 = x + rng.v(1.0) * s;
    let c1 = c0 + rng.v(1.0) * s * 0.2;
    (
        MovingTriangle {
            start: [a0, b0, c0],
            end: [a0 + da, b0 + db, c1],
            ids: ids(rng),
        },
        x,
    )
}

// ---------------------------------------------------------------------------------
// Closed forms.

fn covered(tri: &MovingTriangle, d: DVec3) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    TrianglePolys::new(d, tri).covered(&mut out);
    out
}

fn union(mut v: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, f64)> = Vec::new();
    for w in v {
        match out.last_mut() {
            Some(l) if w.0 <= l.1 => l.1 = l.1.max(w.1),
            _ => out.push(w),
        }
    }
    out
}

/// A unit square (two triangles sharing the diagonal) at depth z moving along x at
/// constant speed across the ray through (x_r, y_r, z): covered from t_a to t_b.
#[test]
fn translating_square_closed_form() {
    let mut rng = Rng(7);
    for _ in 0..2000 {
        let z = rng.range(0.5, 10.0);
        let w = rng.range(0.1, 2.0);
        let y_r = rng.range(0.05, 0.95) * w;
        let x0 = rng.range(-3.0, 0.0);
        let speed = rng.range(0.5, 6.0);
        // Square [x0 + speed u, x0 + speed u + w] × [0, w] at depth z.
        let corners = |u: f64| {
            let x = x0 + speed * u;
            [
                DVec3::new(x, 0.0, z),
                DVec3::new(x + w, 0.0, z),
                DVec3::new(x + w, w, z),
                DVec3::new(x, w, z),
            ]
        };
        let (s, e) = (corners(0.0), corners(1.0));
        let ids = [10u32, 11, 12, 13];
        let t1 = MovingTriangle {
            start: [s[0], s[1], s[2]],
            end: [e[0], e[1], e[2]],
            ids: [ids[0], ids[1], ids[2]],
        };
        let t2 = MovingTriangle {
            start: [s[0], s[2], s[3]],
            end: [e[0], e[2], e[3]],
            ids: [ids[0], ids[2], ids[3]],
        };
        let x_r = rng.range(-1.0, 3.0);
        let d = DVec3::new(x_r, y_r, z);
        // Covered while x0 + speed u <= x_r <= x0 + speed u + w.
        let ta = ((x_r - w - x0) / speed).clamp(0.0, 1.0);
        let tb = ((x_r - x0) / speed).clamp(0.0, 1.0);
        let mut all = covered(&t1, d);
        all.extend(covered(&t2, d));
        let u = union(all.clone());
        let len: f64 = all.iter().map(|&(a, b)| b - a).sum();
        if tb > ta {
            assert_eq!(u.len(), 1, "{u:?} vs [{ta}, {tb}]");
            assert!(
                (u[0].0 - ta).abs() < 1e-9 && (u[0].1 - tb).abs() < 1e-9,
                "{u:?} vs [{ta}, {tb}]"
            );
            assert!((len - (tb - ta)).abs() < 1e-9, "overlap: {all:?}");
        } else {
            assert!(u.is_empty(), "{u:?}");
        }
    }
}

/// A triangle receding from in front of the eye through the eye plane: covered
/// while the hit point is in front, `s(u) = z(u) / d_z > 0`.
#[test]
fn receding_through_eye_plane() {
    // Triangle in the plane z = 1 - 2u (passes z = 0 at u = 1/2), big enough to
    // contain the ray direction's projection throughout.
    let tri = |z0: f64, z1: f64| MovingTriangle {
        start: [
            DVec3::new(-5.0, -5.0, z0),
            DVec3::new(5.0, -5.0, z0),
            DVec3::new(0.0, 5.0, z0),
        ],
        end: [
            DVec3::new(-5.0, -5.0, z1),
            DVec3::new(5.0, -5.0, z1),
            DVec3::new(0.0, 5.0, z1),
        ],
        ids: [0, 1, 2],
    };
    let d = DVec3::new(0.1, 0.2, 1.0);
    let c = covered(&tri(1.0, -1.0), d);
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].0, 0.0);
    assert!((c[0].1 - 0.5).abs() < 1e-12, "{c:?}");
    let tp = TrianglePolys::new(d, &tri(1.0, -1.0));
    assert!((tp.distance(0.25) - 0.5).abs() < 1e-12);
    // Reversed: approaching from behind, covered from 1/2.
    let c = covered(&tri(-1.0, 1.0), d);
    assert_eq!(c.len(), 1);
    assert!((c[0].0 - 0.5).abs() < 1e-12 && c[0].1 == 1.0, "{c:?}");
    // The ray pointing away from the triangle: never covered.
    assert!(covered(&tri(1.0, 3.0), -d).is_empty());
    // Static triangle in front / behind.
    assert_eq!(covered(&tri(2.0, 2.0), d), vec![(0.0, 1.0)]);
    assert!(covered(&tri(-2.0, -2.0), d).is_empty());
}

/// Rotation-free deformation with a known answer: vertex c slides along x so edge bc
/// sweeps across the ray at a known time; distance and barycentrics inside.
#[test]
fn sliding_vertex_known_answer() {
    // a = (-1, -1), b = (1, -1), c(u) = (-3 + 4u, 1), all at z = 2; the ray hits the
    // plane at (0, 0). At y = 0 the triangle spans x in [-2 + 2u, -1 + 2u] (midpoints
    // of ca and bc), which contains 0 iff u in [1/2, 1].
    let tri = MovingTriangle {
        start: [
            DVec3::new(-1.0, -1.0, 2.0),
            DVec3::new(1.0, -1.0, 2.0),
            DVec3::new(-3.0, 1.0, 2.0),
        ],
        end: [
            DVec3::new(-1.0, -1.0, 2.0),
            DVec3::new(1.0, -1.0, 2.0),
            DVec3::new(1.0, 1.0, 2.0),
        ],
        ids: [3, 1, 2],
    };
    let d = DVec3::new(0.0, 0.0, 1.0);
    let c = covered(&tri, d);
    assert_eq!(c.len(), 1, "{c:?}");
    assert!((c[0].0 - 0.5).abs() < 1e-14 && c[0].1 == 1.0, "{c:?}");
    let tp = TrianglePolys::new(d, &tri);
    assert!((tp.distance(0.75) - 2.0).abs() < 1e-14);
    // u = 3/4: c = (0, 1); (0, 0) = α a + β b + γ c: γ = 1/2 (from y), then
    // -α + β = 0 and α + β = 1/2: α = β = 1/4.
    let w = tp.barycentrics(0.75);
    for (x, want) in w.iter().zip([0.25, 0.25, 0.5]) {
        assert!((x - want).abs() < 1e-15, "{w:?}");
    }
    let (dp, np) = tp.depth_poly();
    assert!((dp.eval(0.6) / np.eval(0.6) - 2.0).abs() < 1e-14);
}

// ---------------------------------------------------------------------------------
// Watertightness.

/// Coverage count over [0, 1] from many triangles' intervals, optionally signed by
/// orientation; returns the measure where `bad(count)` holds.
fn bad_measure(items: &[(Vec<(f64, f64)>, i32)], bad: impl Fn(i32) -> bool) -> f64 {
    let mut ev: Vec<(f64, i32)> = Vec::new();
    for (iv, w) in items {
        for &(a, b) in iv {
            ev.push((a, *w));
            ev.push((b, -*w));
        }
    }
    ev.push((0.0, 0));
    ev.push((1.0, 0));
    ev.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut count = 0;
    let mut total = 0.0;
    for i in 0..ev.len() {
        count += ev[i].1;
        if i + 1 < ev.len() {
            let len = ev[i + 1].0 - ev[i].0;
            if len > 0.0 && bad(count) {
                total += len;
            }
        }
    }
    total
}

/// A grid of `n × n` quads (shared vertices) at depth ~4 with random per-vertex
/// motion; some vertices static; dyadic start positions. Returns triangles.
fn moving_grid(rng: &mut Rng, n: usize, amp: f64) -> Vec<MovingTriangle> {
    let h = 4.0 / n as f64; // grid spans [-2, 2]²
    let idx = |i: usize, j: usize| (i * (n + 1) + j) as u32;
    let mut start = Vec::new();
    let mut end = Vec::new();
    for i in 0..=n {
        for j in 0..=n {
            let p = DVec3::new(-2.0 + h * j as f64, -2.0 + h * i as f64, 4.0);
            start.push(p);
            if rng.pick(4) == 0 {
                end.push(p);
            } else {
                end.push(p + rng.v(amp * h));
            }
        }
    }
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let q = [idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)];
            let tri = |a: u32, b: u32, c: u32| MovingTriangle {
                start: [start[a as usize], start[b as usize], start[c as usize]],
                end: [end[a as usize], end[b as usize], end[c as usize]],
                ids: [a, b, c],
            };
            // Alternate the diagonal.
            if (i + j) % 2 == 0 {
                tris.push(tri(q[0], q[1], q[2]));
                tris.push(tri(q[0], q[2], q[3]));
            } else {
                tris.push(tri(q[0], q[1], q[3]));
                tris.push(tri(q[1], q[2], q[3]));
            }
        }
    }
    tris
}

fn grid_rays(rng: &mut Rng, n: usize) -> Vec<DVec3> {
    let h = 4.0 / n as f64;
    let mut rays = Vec::new();
    for _ in 0..24 {
        rays.push(DVec3::new(rng.range(-1.5, 1.5), rng.range(-1.5, 1.5), 4.0));
    }
    for _ in 0..20 {
        // Exactly through grid vertices and along grid edges (dyadic: exact).
        let i = rng.pick(n as u64 / 2) as f64 + n as f64 / 4.0;
        let j = rng.pick(n as u64 / 2) as f64 + n as f64 / 4.0;
        let p = DVec3::new(-2.0 + h * j, -2.0 + h * i, 4.0);
        rays.push(p);
        rays.push(p + DVec3::new(h * rng.pick(8) as f64 / 8.0, 0.0, 0.0));
        rays.push(p + DVec3::new(0.0, h * rng.pick(8) as f64 / 8.0, 0.0));
        let t = rng.pick(8) as f64 / 8.0;
        rays.push(p + DVec3::new(h * t, h * t, 0.0));
    }
    rays
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases((cases() / 500).max(4)))]

    /// Valid moving surface (motion below half a cell): every interior ray is covered
    /// exactly once at every u (no gap, no double coverage beyond 1e-9).
    #[test]
    fn watertight_moving_plane(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let n = 32;
        let tris = moving_grid(&mut rng, n, 0.2);
        let preps: Vec<PreparedTriangle> = tris.iter().map(PreparedTriangle::new).collect();
        for d in grid_rays(&mut rng, n) {
            let items: Vec<(Vec<(f64, f64)>, i32)> = preps.iter().map(|p| {
                let mut v = Vec::new();
                p.covered(d, &mut v);
                (v, 1)
            }).collect();
            let bad = bad_measure(&items, |c| c != 1);
            prop_assert!(bad <= 1e-9, "ray {:?}: gap or double coverage of measure {:e}", d, bad);
        }
    }

    /// Folding surface (large motion): the orientation-signed coverage count is the
    /// winding number of the (far) boundary, exactly 1 at every u.
    #[test]
    fn watertight_folding_plane(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let n = 32;
        let tris = moving_grid(&mut rng, n, 3.0);
        let preps: Vec<PreparedTriangle> = tris.iter().map(PreparedTriangle::new).collect();
        for d in grid_rays(&mut rng, n) {
            let items: Vec<(Vec<(f64, f64)>, i32)> = preps.iter().map(|p| {
                let mut v = Vec::new();
                p.covered(d, &mut v);
                // Orientation seen from the eye: sign of D (constant on each piece).
                let w = v.iter().map(|&(a, b)| {
                    let m = 0.5 * (a + b);
                    p.d_poly().eval(m).signum() as i32
                }).collect::<Vec<_>>();
                (v, w)
            }).flat_map(|(v, w)| v.into_iter().zip(w).map(|(iv, s)| (vec![iv], s)).collect::<Vec<_>>()).collect();
            let bad = bad_measure(&items, |c| c.abs() != 1);
            prop_assert!(bad <= 1e-9, "ray {:?}: signed count != ±1 on measure {:e}", d, bad);
        }
    }

    /// A closed octahedron translating and scaling (or static, with rays exactly
    /// through its vertices and edges): every ray is covered 0 or 2 times at every u,
    /// with signed count 0.
    #[test]
    fn watertight_closed_mesh(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let static_mesh = rng.pick(3) == 0;
        let c0 = DVec3::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), rng.range(3.0, 5.0));
        let c1 = if static_mesh { c0 } else { c0 + rng.v(1.0) };
        let (r0, r1) = if static_mesh { (1.0, 1.0) } else { (rng.range(0.5, 1.5), rng.range(0.5, 1.5)) };
        let c0 = if static_mesh { DVec3::new(0.0, 0.0, 4.0) } else { c0 };
        let c1 = if static_mesh { c0 } else { c1 };
        let dirs = [DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z, -DVec3::Z];
        let faces: [[usize; 3]; 8] = [
            [0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
            [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5],
        ];
        let tris: Vec<MovingTriangle> = faces.iter().map(|f| MovingTriangle {
            start: f.map(|i| c0 + r0 * dirs[i]),
            end: f.map(|i| c1 + r1 * dirs[i]),
            ids: f.map(|i| i as u32),
        }).collect();
        let preps: Vec<PreparedTriangle> = tris.iter().map(PreparedTriangle::new).collect();
        let mut rays: Vec<DVec3> = (0..64).map(|_| c0 + rng.v(1.2)).collect();
        for i in 0..6 {
            rays.push(c0 + dirs[i]);
            for j in 0..6 {
                let t = rng.pick(9) as f64 / 8.0;
                rays.push(c0 + dirs[i] + t * (dirs[j] - dirs[i]));
            }
        }
        for d in rays {
            let mut items = Vec::new();
            for p in &preps {
                let mut v = Vec::new();
                p.covered(d, &mut v);
                for iv in v {
                    let s = p.d_poly().eval(0.5 * (iv.0 + iv.1)).signum() as i32;
                    items.push((vec![iv], s));
                }
            }
            let unsigned: Vec<(Vec<(f64, f64)>, i32)> = items.iter().map(|(v, _)| (v.clone(), 1)).collect();
            let bad = bad_measure(&unsigned, |c| c != 0 && c != 2);
            prop_assert!(bad <= 1e-9, "ray {:?}: count not in {{0, 2}} on measure {:e}", d, bad);
            let bad_signed = bad_measure(&items, |c| c != 0);
            prop_assert!(bad_signed <= 1e-9, "ray {:?}: signed count != 0 on measure {:e}", d, bad_signed);
        }
    }
}

/// A fan of triangles around a static vertex, ray exactly through the vertex: the
/// symbolic perturbation makes exactly one triangle claim it.
#[test]
fn fan_through_shared_vertex_claimed_once() {
    let v = DVec3::new(0.25, -0.5, 3.0);
    let ring: Vec<DVec3> = (0..7)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 7.0;
            // Dyadic-rounded ring points (exact products).
            let r = DVec3::new(
                (a.cos() * 64.0).round() / 64.0,
                (a.sin() * 64.0).round() / 64.0,
                0.0,
            );
            v + r
        })
        .collect();
    for shift in 0..7u32 {
        let mut claims = 0;
        for k in 0..7 {
            let k1 = (k + 1) % 7;
            let ids = [100, ((k as u32 + shift) % 7), ((k1 as u32 + shift) % 7)];
            let tri = MovingTriangle::fixed([v, ring[k], ring[k1]], ids);
            let c = covered(&tri, v);
            assert!(c.is_empty() || c == vec![(0.0, 1.0)]);
            claims += c.len();
            assert_eq!(static_covers(v, [v, ring[k], ring[k1]], ids), !c.is_empty());
        }
        assert_eq!(claims, 1, "shift {shift}");
    }
}

#[test]
fn non_finite_input_covers_nothing() {
    let mut tri = MovingTriangle::fixed(
        [
            DVec3::new(-1.0, -1.0, 2.0),
            DVec3::new(1.0, -1.0, 2.0),
            DVec3::new(0.0, 1.0, 2.0),
        ],
        [0, 1, 2],
    );
    tri.end[1].x = f64::NAN;
    assert!(covered(&tri, DVec3::Z).is_empty());
    let ok = MovingTriangle::fixed(tri.start, [0, 1, 2]);
    assert!(covered(&ok, DVec3::new(f64::INFINITY, 0.0, 1.0)).is_empty());
    assert_eq!(covered(&ok, DVec3::Z), vec![(0.0, 1.0)]);
}

/// Fans around a static vertex with arbitrary (non-dyadic) coordinates, ray exactly
/// through the vertex: the edge functions of the spokes are zero only in exact
/// arithmetic, which the solver detects; exactly one triangle claims the sample,
/// moving rim or not.
#[test]
fn fan_through_vertex_non_dyadic() {
    let mut rng = Rng(99);
    for _ in 0..3000 {
        let v = DVec3::new(
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
            rng.range(1.0, 8.0),
        );
        let n = 4 + rng.pick(6) as usize;
        // Fan in a plane through v whose normal faces the eye roughly.
        let nrm = (-v.normalize() + 0.2 * rng.v(1.0)).normalize();
        let t1 = nrm.any_orthonormal_vector();
        let t2 = nrm.cross(t1);
        let r = rng.range(0.1, 1.0);
        let mut ang: Vec<f64> = (0..n)
            .map(|k| (k as f64 + rng.range(-0.25, 0.25)) * std::f64::consts::TAU / n as f64)
            .collect();
        ang.sort_by(f64::total_cmp);
        let rim: Vec<DVec3> = ang
            .iter()
            .map(|&a| v + r * (a.cos() * t1 + a.sin() * t2))
            .collect();
        let moving = rng.pick(2) == 0;
        let rim1: Vec<DVec3> = rim
            .iter()
            .map(|&p| if moving { p + 0.05 * r * rng.v(1.0) } else { p })
            .collect();
        let mut items = Vec::new();
        for k in 0..n {
            let k1 = (k + 1) % n;
            let ids = [1000, k as u32, k1 as u32];
            let tri = MovingTriangle {
                start: [v, rim[k], rim[k1]],
                end: [v, rim1[k], rim1[k1]],
                ids,
            };
            let c = covered(&tri, v);
            if !moving {
                assert_eq!(static_covers(v, tri.start, ids), !c.is_empty());
            }
            items.push((c, 1));
        }
        let bad = bad_measure(&items, |c| c != 1);
        assert!(
            bad <= 1e-9,
            "fan of {n} around {v:?} (moving {moving}): bad measure {bad:e}: {items:?}"
        );
    }
}

/// Exact tangency with rounded coefficients: an edge touches the ray at u* (double
/// root). On the covering side the triangle covers all of [0, 1] (no gap around u*);
/// on the other side it covers nothing (no sliver). Without the noise rule the
/// rounding splits the double root into two roots ~1e-8 apart.
#[test]
fn tangency_creates_no_sliver_or_gap() {
    let mut rng = Rng(5);
    let mut checked = 0;
    for _ in 0..4000 {
        let s = 10f64.powf(rng.range(-3.0, 3.0));
        let x = DVec3::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), 2.0) * s;
        let h = DVec3::new(
            rng.range(0.5, 1.0),
            rng.range(-0.2, 0.2),
            rng.range(-0.2, 0.2),
        ) * s;
        let us = rng.range(0.1, 0.9);
        let da = rng.v(0.3) * s;
        let db = -da + rng.range(-0.3, 0.3) * x + rng.range(-0.3, 0.3) * h;
        let a0 = x + h - us * da;
        let b0 = x - h - us * db;
        // c: well to one side of the edge line in the plane-ish of the triangle at u*,
        // far enough that the other edges stay clear of the ray.
        let side = if rng.pick(2) == 0 { 1.0 } else { -1.0 };
        let up = (x.cross(h)).normalize() * s;
        let c = x + side * 3.0 * up;
        let tri = MovingTriangle {
            start: [a0, b0, c],
            end: [a0 + da, b0 + db, c],
            ids: [0, 1, 2],
        };
        // Only configurations where the other two edges and D keep a fixed sign.
        let tp = TrianglePolys::new(x, &tri);
        let e = tp.edge_polys();
        let (dpoly, _) = tp.depth_poly();
        let fixed = [
            e[0].fixed_sign(0.0, 1.0),
            e[1].fixed_sign(0.0, 1.0),
            dpoly.fixed_sign(0.0, 1.0),
        ];
        if fixed.contains(&0) || fixed[0] != fixed[1] || fixed[1] != fixed[2] {
            continue;
        }
        // Sign of the tangent edge away from u*.
        let away = e[2].eval(if us < 0.5 { 1.0 } else { 0.0 }).signum() as i8;
        let got = covered(&tri, x);
        let len: f64 = got.iter().map(|&(a, b)| b - a).sum();
        if away == fixed[0] {
            assert!(
                got == vec![(0.0, 1.0)],
                "gap at the tangency: {got:?} (u* = {us})"
            );
        } else {
            assert!(len == 0.0, "sliver at the tangency: {got:?} (u* = {us})");
        }
        checked += 1;
    }
    assert!(checked > 500, "only {checked} usable configurations");
}
