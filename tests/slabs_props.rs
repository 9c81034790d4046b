//! Property tests of the analytic method's candidate culling against the exact
//! solver (`staa::accel::slabs`, `staa::coverage::QuickReject`).
//!
//! * **Slabs are conservative.** For a random moving triangle and an eye ray
//!   `(x, y, −1)`, every time at which the exact solver says the ray is covered lies
//!   in the time range of a slab of that (triangle, segment) whose box and diagonal
//!   box (`x + y`, `x − y`) contain `(x, y)` (split at the slabs' dyadic boundaries, each piece checked at its
//!   middle). Families: in front of the eye, crossing the eye plane, behind it,
//!   spinning (chords of a rotation), fast and tiny, degenerate (collinear,
//!   coincident vertices), static, scales from 1e-4 to 1e4; rays aimed at points the
//!   triangle covers at some time (so most cases have coverage), just inside a
//!   corner at the segment's start or end (the extreme points of the swept hull,
//!   where a box is tight), or at random.
//! * **Back faces.** With `front_only`, coverage clipped to `D < 0` (what the
//!   solver keeps for a closed mesh seen from outside) lies in the slabs too.
//! * **The quick reject never rejects coverage.** Where `QuickReject::misses` says
//!   a sub-interval is missed, the exact covered set meets it in nothing longer
//!   than 1e-9 (rounding at an interval end).
//!
//! Case count: `STAA_PROPTEST_CASES` (default 10,000 per property, about a second
//! in release).

use glam::{DVec3, Vec3};
use proptest::prelude::*;
use staa::accel::slabs::{diag_point, overlaps, segment_slabs, SegmentSlab, SlabStats};
use staa::coverage::{MovingTriangle, PreparedTriangle, QuickReject};

fn cases() -> u32 {
    std::env::var("STAA_PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(10_000)
}

mod rng_support;
use rng_support::Rng;

/// Rounds through `f32`, as the render-space keys are stored.
fn f32v(v: DVec3) -> DVec3 {
    v.as_vec3().as_dvec3()
}

/// The view window of a 90° square camera, and a little more.
const WINDOW: [f32; 4] = [-1.5, -1.5, 1.5, 1.5];

/// A random moving triangle of one of the families of the module docs.
fn triangle(rng: &mut Rng) -> (MovingTriangle, bool) {
    let scale = 10f64.powf(rng.range(-4.0, 4.0));
    let fam = rng.pick(8);
    let centre = |rng: &mut Rng, zlo: f64, zhi: f64| DVec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(zlo, zhi));
    let (start, end): ([DVec3; 3], [DVec3; 3]) = match fam {
        // In front of the eye, moving a little or a lot.
        0 | 1 => {
            let c = centre(rng, -8.0, -1.0);
            let size = rng.range(0.01, 1.5);
            let s = [0, 1, 2].map(|_| c + rng.v(size));
            let m = rng.v(if fam == 0 { 0.2 } else { 3.0 });
            (s, s.map(|p| p + m + rng.v(0.05)))
        }
        // Crossing the eye plane (z = 0) during the segment.
        2 => {
            let c = centre(rng, -1.5, 0.5);
            let s = [0, 1, 2].map(|_| c + rng.v(1.0));
            let m = DVec3::new(0.0, 0.0, rng.range(-2.0, 2.0)) + rng.v(0.5);
            (s, s.map(|p| p + m))
        }
        // Behind the eye throughout, or partly.
        3 => {
            let c = centre(rng, 0.0, 3.0);
            let s = [0, 1, 2].map(|_| c + rng.v(1.0));
            let m = rng.v(1.0);
            (s, s.map(|p| p + m))
        }
        // A chord of a rotation about an axis through a point in front.
        4 => {
            let c = centre(rng, -6.0, -2.0);
            let axis = rng.v(1.0).normalize_or(DVec3::Y);
            let angle = rng.range(-1.5, 1.5);
            let rot = glam::DQuat::from_axis_angle(axis, angle);
            let s = [0, 1, 2].map(|_| c + rng.v(1.0));
            (s, s.map(|p| c + rot * (p - c)))
        }
        // Degenerate: collinear or coincident vertices.
        5 => {
            let c = centre(rng, -6.0, -1.0);
            let a = c + rng.v(1.0);
            let b = c + rng.v(1.0);
            let third = if rng.pick(2) == 0 { a + (b - a) * rng.range(-1.0, 2.0) } else { a };
            let s = [a, b, third];
            let m = rng.v(1.0);
            (s, s.map(|p| p + m))
        }
        // Static.
        6 => {
            let c = centre(rng, -6.0, -0.5);
            let s = [0, 1, 2].map(|_| c + rng.v(1.0));
            (s, s)
        }
        // Tiny and fast.
        _ => {
            let c = centre(rng, -6.0, -1.0);
            let s = [0, 1, 2].map(|_| c + rng.v(0.01));
            let m = rng.v(2.0);
            (s, s.map(|p| p + m))
        }
    };
    let tri = MovingTriangle { start: start.map(|p| f32v(p * scale)), end: end.map(|p| f32v(p * scale)), ids: [0, 1, 2] };
    (tri, fam == 6)
}

/// An eye ray `(x, y, −1)` (`f32` components): at a point the triangle covers at a
/// random time when that point is in front of the eye, else at random.
fn ray(rng: &mut Rng, tri: &MovingTriangle) -> DVec3 {
    if rng.pick(4) != 0 {
        // Anywhere on the triangle at a random time, or just inside a corner at an
        // end of the segment.
        let corner = rng.pick(3) == 0;
        let u = if corner { rng.pick(2) as f64 } else { rng.f() };
        let p = tri.at(u);
        let (a, b) = if corner {
            let tiny = 10f64.powf(rng.range(-7.0, -3.0));
            let (a, b) = (tiny * rng.f(), tiny * rng.f());
            match rng.pick(3) {
                0 => (a, b),
                1 => (1.0 - a - b, a),
                _ => (b, 1.0 - a - b),
            }
        } else {
            let (a, b) = (rng.f(), rng.f());
            if a + b > 1.0 { (1.0 - a, 1.0 - b) } else { (a, b) }
        };
        let q = p[0] * (1.0 - a - b) + p[1] * a + p[2] * b;
        if q.z < 0.0 {
            let (x, y) = (q.x / -q.z, q.y / -q.z);
            if x.abs() < 1.4 && y.abs() < 1.4 {
                return Vec3::new(x as f32, y as f32, -1.0).as_dvec3();
            }
        }
    }
    Vec3::new(rng.range(-1.4, 1.4) as f32, rng.range(-1.4, 1.4) as f32, -1.0).as_dvec3()
}

/// The exact covered set, clipped to `D < 0` when `front_only`, as the renderer
/// keeps it.
fn exact(tri: &MovingTriangle, d: DVec3, front_only: bool) -> Vec<(f64, f64)> {
    let prep = PreparedTriangle::new(tri);
    let mut iv = Vec::new();
    prep.covered(d, &mut iv);
    if front_only {
        let runs = prep.d_runs();
        let mut out = Vec::new();
        for &(u0, u1) in &iv {
            for (lo, hi, sg) in runs.pieces() {
                if sg < 0 && u1.min(hi) > u0.max(lo) {
                    out.push((u0.max(lo), u1.min(hi)));
                }
            }
        }
        iv = out;
    }
    iv
}

fn interval(part: u16) -> (f64, f64) {
    let level = (part >> 12) as i32;
    let index = (part & 0xfff) as f64;
    let w = 0.5f64.powi(level);
    (index * w, (index + 1.0) * w)
}

/// `shrink`, `shrink_diag`: the fraction of its size each box, each diagonal box,
/// loses around its centre before the check (0 for the real slabs; the negative
/// test shrinks them).
fn check_conservative(seed: u64, front_only: bool, shrink: f32, shrink_diag: f32) -> Result<(), TestCaseError> {
    let mut rng = Rng(seed);
    let (tri, is_static) = triangle(&mut rng);
    let d = ray(&mut rng, &tri);
    let mut slabs: Vec<SegmentSlab> = Vec::new();
    let mut stats = SlabStats::default();
    segment_slabs(tri.start, tri.end, tri.ids, is_static, WINDOW, front_only, &mut stats, &mut slabs);
    for s in &mut slabs {
        let (cx, cy) = (0.5 * (s.rect[0] + s.rect[2]), 0.5 * (s.rect[1] + s.rect[3]));
        let (hx, hy) = (0.5 * (1.0 - shrink) * (s.rect[2] - s.rect[0]), 0.5 * (1.0 - shrink) * (s.rect[3] - s.rect[1]));
        if shrink > 0.0 {
            s.rect = [cx - hx, cy - hy, cx + hx, cy + hy];
        }
        let g = s.diag;
        if shrink_diag > 0.0 && g.iter().all(|v| v.is_finite()) {
            let (cu, cv) = (0.5 * (g[0] + g[2]), 0.5 * (g[1] + g[3]));
            let (hu, hv) = (0.5 * (1.0 - shrink_diag) * (g[2] - g[0]), 0.5 * (1.0 - shrink_diag) * (g[3] - g[1]));
            s.diag = [cu - hu, cv - hv, cu + hu, cv + hv];
        }
    }
    let (x, y) = (d.x as f32, d.y as f32);
    // As the renderer tests it: the point's diagonal interval (d.z = -1).
    let q = diag_point(d.x, d.y);
    let holding: Vec<(f64, f64)> = slabs
        .iter()
        .filter(|s| s.rect[0] <= x && x <= s.rect[2] && s.rect[1] <= y && y <= s.rect[3] && overlaps(&s.diag, &q))
        .map(|s| if is_static { (0.0, 1.0) } else { interval(s.part) })
        .collect();
    for s in &slabs {
        prop_assert!(s.rect[0] <= s.rect[2] && s.rect[1] <= s.rect[3] && s.depth[0] <= s.depth[1], "bad slab {s:?}");
        prop_assert!(s.diag[0] <= s.diag[2] && s.diag[1] <= s.diag[3], "bad diagonal box {s:?}");
    }
    for (a, b) in exact(&tri, d, front_only) {
        // Split at the dyadic slab boundaries; each piece's middle must be in a
        // slab that holds the point.
        let mut cuts = vec![a, b];
        for k in 1..16 {
            let u = k as f64 / 16.0;
            if u > a && u < b {
                cuts.push(u);
            }
        }
        cuts.sort_by(f64::total_cmp);
        for w in cuts.windows(2) {
            if w[1] - w[0] < 1e-12 {
                continue;
            }
            let m = 0.5 * (w[0] + w[1]);
            prop_assert!(
                holding.iter().any(|&(u0, u1)| u0 <= m && m <= u1),
                "covered at u = {m} (piece {a}..{b}) but no slab holding ({x}, {y}) spans it: tri {tri:?}, slabs {slabs:?}"
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn slabs_hold_every_covered_time(seed in any::<u64>()) {
        check_conservative(seed, false, 0.0, 0.0)?;
    }

    #[test]
    fn slabs_hold_every_front_facing_covered_time(seed in any::<u64>()) {
        check_conservative(seed, true, 0.0, 0.0)?;
    }

    #[test]
    fn quick_reject_never_rejects_coverage(seed in any::<u64>()) {
        check_quick(seed, false)?;
    }
}

/// `reject_all`: a broken test that rejects every sub-interval (the negative test).
fn check_quick(seed: u64, reject_all: bool) -> Result<(), TestCaseError> {
    let mut rng = Rng(seed);
    let (tri, _) = triangle(&mut rng);
    let d = ray(&mut rng, &tri);
    let q = QuickReject::new(&tri);
    let (u0, u1) = if rng.pick(2) == 0 {
        let level = rng.pick(5) as i32;
        let n = 1u64 << level;
        let i = rng.pick(n) as f64;
        (i / n as f64, (i + 1.0) / n as f64)
    } else {
        let (a, b) = (rng.f(), rng.f());
        (a.min(b), a.max(b))
    };
    if reject_all || q.misses(d, u0, u1) {
        let overlap: f64 = exact(&tri, d, false).iter().map(|&(a, b)| (b.min(u1) - a.max(u0)).max(0.0)).sum();
        prop_assert!(overlap <= 1e-9, "rejected [{u0}, {u1}] but covered for {overlap}: {tri:?} {d:?}");
    }
    Ok(())
}

/// The checks can fail: slab boxes or diagonal boxes shrunk by 10 % around their
/// centres (or by 1e-6 of their size), or a quick reject that rejects everything,
/// are caught within a few thousand cases.
#[test]
fn the_checks_catch_a_broken_cull() {
    assert!((0..5000u64).any(|seed| check_conservative(seed, false, 0.1, 0.0).is_err()), "shrunk slabs not caught");
    assert!((0..5000u64).any(|seed| check_conservative(seed, false, 0.0, 0.1).is_err()), "shrunk diagonal boxes not caught");
    assert!((0..5000u64).any(|seed| check_conservative(seed, false, 0.0, 1e-6).is_err()), "diagonal boxes shrunk by 1e-6 not caught");
    assert!((0..5000u64).any(|seed| check_quick(seed, true).is_err()), "a reject-all quick test not caught");
}
