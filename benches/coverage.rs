//! Triangle–sample coverage solves per second (`cargo bench --bench coverage`).
//!
//! * `mix`: a realistic candidate mix. A 64×64-quad plane (8192 triangles) at depth
//!   ~4 translating by ~3 triangle sizes with per-vertex jitter (motion blur); for
//!   random sample rays the candidates are the triangles whose box swept over the
//!   segment the ray crosses (what a swept-box query returns), rays visited in 8×8
//!   tiles as the renderer does. Most are rejected,
//!   some cover the ray, a few have roots inside the segment.
//! * `all_covering`: big moving triangles that cover the ray over the whole segment
//!   (each tested by 16 neighbouring rays).
//! * `sphere_mix`: a closed UV sphere (16k triangles) translating by ~0.4 radius;
//!   candidates from the same swept-box test: mostly rejected.
//! * `static_mix`: the plane not moving (static fast path).
//!
//! Both the prepared path (`PreparedTriangle::covered`, preparation done once per
//! triangle as the renderer does) and the unprepared one (`TrianglePolys::new` +
//! `covered` per pair) are measured. One element = one (triangle, ray) solve.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::DVec3;
use staa::coverage::{MovingTriangle, PreparedTriangle, TrianglePolys};
use std::hint::black_box;

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn r(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f()
    }
}

fn plane(rng: &mut Rng, n: usize, motion: DVec3, jitter: f64) -> Vec<MovingTriangle> {
    let h = 4.0 / n as f64;
    let mut s = Vec::new();
    let mut e = Vec::new();
    for i in 0..=n {
        for j in 0..=n {
            let p = DVec3::new(
                -2.0 + h * j as f64,
                -2.0 + h * i as f64,
                4.0 + 0.3 * (i as f64 * 0.1).sin(),
            );
            s.push(p);
            let jit = DVec3::new(rng.r(-1.0, 1.0), rng.r(-1.0, 1.0), rng.r(-1.0, 1.0)) * jitter * h;
            e.push(p + motion * h + jit);
        }
    }
    let idx = |i: usize, j: usize| i * (n + 1) + j;
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let q = [idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)];
            for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                out.push(MovingTriangle {
                    start: t.map(|k| s[k]),
                    end: t.map(|k| e[k]),
                    ids: t.map(|k| k as u32),
                });
            }
        }
    }
    out
}

/// A UV sphere (`rings × 2 rings` quads) of radius 1 at depth 4, translating by
/// `motion` over the segment: a closed mesh whose candidates are mostly rejected
/// (back faces, neighbours of the silhouette).
fn sphere(rings: usize, motion: DVec3) -> Vec<MovingTriangle> {
    let (nt, np) = (rings, 2 * rings);
    let centre = DVec3::new(0.0, 0.0, 4.0);
    let vert = |i: usize, j: usize| {
        let th = std::f64::consts::PI * i as f64 / nt as f64;
        let ph = std::f64::consts::TAU * (j % np) as f64 / np as f64;
        centre + DVec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos())
    };
    let id = |i: usize, j: usize| (i * np + j % np) as u32;
    let mut out = Vec::new();
    for i in 0..nt {
        for j in 0..np {
            let q = [(i, j), (i, j + 1), (i + 1, j + 1), (i + 1, j)];
            for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
                let start = t.map(|(a, b)| vert(a, b));
                out.push(MovingTriangle {
                    start,
                    end: start.map(|v| v + motion),
                    ids: t.map(|(a, b)| id(a, b)),
                });
            }
        }
    }
    out
}

/// Does the ray `s d` cross the box swept by `tri` over the segment (slab test)?
fn swept_box_hit(tri: &MovingTriangle, d: DVec3) -> bool {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for v in tri.start.iter().chain(tri.end.iter()) {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        let inv = 1.0 / d[k];
        let (a, b) = ((lo[k] * inv), (hi[k] * inv));
        let (a, b) = if a < b { (a, b) } else { (b, a) };
        t0 = t0.max(a);
        t1 = t1.min(b);
    }
    t0 <= t1
}

/// (prepared triangles, pairs (ray, triangle index)). Rays are jittered pixel
/// centres of a `res × res` image over `[-1.5, 1.5]²` at depth 4, visited tile by
/// tile (8 × 8), as the renderer visits samples.
fn candidates(
    tris: &[MovingTriangle],
    res: usize,
    rng: &mut Rng,
) -> (Vec<PreparedTriangle>, Vec<(DVec3, usize)>) {
    let preps: Vec<PreparedTriangle> = tris.iter().map(PreparedTriangle::new).collect();
    let mut pairs = Vec::new();
    let px = 3.0 / res as f64;
    for ty in (0..res).step_by(8) {
        for tx in (0..res).step_by(8) {
            for y in ty..(ty + 8).min(res) {
                for x in tx..(tx + 8).min(res) {
                    let d = DVec3::new(
                        -1.5 + (x as f64 + rng.f()) * px,
                        -1.5 + (y as f64 + rng.f()) * px,
                        4.0,
                    );
                    for (i, t) in tris.iter().enumerate() {
                        if swept_box_hit(t, d) {
                            pairs.push((d, i));
                        }
                    }
                }
            }
        }
    }
    (preps, pairs)
}

fn describe(name: &str, preps: &[PreparedTriangle], pairs: &[(DVec3, usize)]) {
    let (mut covered, mut partial) = (0usize, 0usize);
    let mut buf = Vec::new();
    for &(d, i) in pairs {
        buf.clear();
        preps[i].covered(d, &mut buf);
        if !buf.is_empty() {
            covered += 1;
            if buf != [(0.0, 1.0)] {
                partial += 1;
            }
        }
    }
    let n = pairs.len() as f64;
    eprintln!(
        "{name}: {} pairs; rejected {:.1} %, covering {:.1} % (of which with roots inside: {:.1} % of all)",
        pairs.len(),
        100.0 * (pairs.len() - covered) as f64 / n,
        100.0 * covered as f64 / n,
        100.0 * partial as f64 / n
    );
}

fn bench_set(
    c: &mut Criterion,
    name: &str,
    tris: &[MovingTriangle],
    preps: &[PreparedTriangle],
    pairs: &[(DVec3, usize)],
) {
    describe(name, preps, pairs);
    let mut g = c.benchmark_group(name);
    g.throughput(Throughput::Elements(pairs.len() as u64));
    g.bench_function("prepared", |b| {
        let mut buf: Vec<(f64, f64)> = Vec::with_capacity(8);
        b.iter(|| {
            let mut count = 0usize;
            for &(d, i) in pairs {
                buf.clear();
                preps[i].covered(black_box(d), &mut buf);
                count += buf.len();
            }
            count
        })
    });
    g.bench_function("unprepared", |b| {
        let mut buf: Vec<(f64, f64)> = Vec::with_capacity(8);
        b.iter(|| {
            let mut count = 0usize;
            for &(d, i) in pairs {
                buf.clear();
                TrianglePolys::new(black_box(d), &tris[i]).covered(&mut buf);
                count += buf.len();
            }
            count
        })
    });
    g.finish();
}

fn coverage(c: &mut Criterion) {
    let mut rng = Rng(1);
    let tris = plane(&mut rng, 64, DVec3::new(3.0, 1.0, 0.0), 0.3);
    let (preps, pairs) = candidates(&tris, 48, &mut rng);
    bench_set(c, "mix", &tris, &preps, &pairs);

    let sph = sphere(64, DVec3::new(0.3, 0.1, -0.2));
    let (sphp, sphpairs) = candidates(&sph, 48, &mut rng);
    bench_set(c, "sphere_mix", &sph, &sphp, &sphpairs);

    let stat = plane(&mut rng, 64, DVec3::ZERO, 0.0);
    let (sp, spairs) = candidates(&stat, 48, &mut rng);
    bench_set(c, "static_mix", &stat, &sp, &spairs);

    // All covering: big triangles translating a little, each covering the 16
    // neighbouring sample rays that test it (as adjacent samples of a tile do).
    let mut big = Vec::new();
    let mut bpairs = Vec::new();
    for i in 0..256 {
        let d0 = DVec3::new(rng.r(-0.5, 0.5), rng.r(-0.5, 0.5), 1.0);
        let z = rng.r(2.0, 8.0);
        let c0 = d0 * z;
        let m = DVec3::new(rng.r(-0.2, 0.2), rng.r(-0.2, 0.2), rng.r(-0.2, 0.2));
        let start = [
            c0 + DVec3::new(-3.0, -3.0, 0.1),
            c0 + DVec3::new(3.0, -3.0, -0.1),
            c0 + DVec3::new(0.0, 3.0, 0.0),
        ];
        big.push(MovingTriangle {
            start,
            end: start.map(|v| v + m),
            ids: [0, 1, 2],
        });
        for _ in 0..16 {
            let d = d0 + DVec3::new(rng.r(-0.01, 0.01), rng.r(-0.01, 0.01), 0.0);
            bpairs.push((d, i));
        }
    }
    let bp: Vec<PreparedTriangle> = big.iter().map(PreparedTriangle::new).collect();
    bench_set(c, "all_covering", &big, &bp, &bpairs);
}

criterion_group!(benches, coverage);
criterion_main!(benches);
