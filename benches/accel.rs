//! Accelerator benchmarks (DESIGN.md §8): every backend on the same workloads, side
//! by side in one run. Run: `cargo bench --bench accel` (a filter such as
//! `cargo bench --bench accel -- sphere-k4` narrows it).
//!
//! Workloads (built here, deterministic):
//! * `sphere-k1`, `sphere-k4` — a 99,904-triangle UV sphere (radius 1, 4 units in
//!   front of the eye) translating by its radius over the shutter, with 1 and 4
//!   motion segments;
//! * `soup` — 100,000 random small triangles in a box, each moving independently.
//!
//! Per workload and backend: candidate queries per second (eye rays over the
//! shutter), closest-hit rays per second at random times, occlusion rays per second
//! (random segments through the object), and build time. Mean candidates per query,
//! hit rates and build statistics are printed once per backend before timing.
//!
//! Adding a backend (e.g. the pure-Rust BVH): push it in [`backends`]; everything
//! else is generic over `&dyn Accel`. `STAA_BENCH_VARIANTS=1` adds Embree build
//! variants (non-robust, high quality) used to choose `EmbreeOptions`' defaults;
//! `STAA_BENCH_COMPARE=1` replaces criterion by an interleaved best-of-15 table of
//! all backends (fairer than sequential criterion runs on a shared machine):
//! `STAA_BENCH_VARIANTS=1 STAA_BENCH_COMPARE=1 cargo bench --bench accel`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::Vec3;
use staa::accel::{Accel, Ray};
use staa::geometry::{MotionMesh, Shutter};
use staa::scene::{Albedo, Camera, Material, Object, Outputs, RenderSettings, Scene};
use std::hint::black_box;
use std::time::Duration;

/// Rays per timed iteration (throughput is reported per ray).
const BATCH: usize = 4096;

// ---- deterministic inputs -------------------------------------------------------

/// SplitMix64: the bench inputs are a pure function of the seed.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }
    fn unit(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f32::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    }
}

fn scene_of(objects: Vec<Object>) -> Scene {
    Scene {
        source: "bench".into(),
        camera: Camera { fov_y: 0.8 },
        shutter: Shutter { open: 0.0, close: 1.0 },
        objects,
        lights: vec![],
        background: Vec3::ZERO,
        settings: RenderSettings::default(),
        outputs: Outputs::default(),
        inputs: Vec::new(),
    }
}

fn object(name: &str, mesh: MotionMesh) -> Object {
    Object {
        name: name.into(),
        mesh: mesh.into(),
        material: Material { albedo: Albedo::Constant(Vec3::splat(0.5)), specular: None },
        casts_shadows: true,
    }
}

/// A UV sphere of `2 · segs · (rings − 1)` triangles, centre `(0, 0, -4)`, radius
/// 1, translating by one radius along +x over the shutter, described by `segments`
/// uniform motion segments (keys on the line; more segments, smaller boxes).
fn moving_sphere(rings: u32, segs: u32, segments: u32) -> Scene {
    let mut local = vec![Vec3::Y];
    for r in 1..rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..segs {
            let phi = std::f32::consts::TAU * s as f32 / segs as f32;
            local.push(Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin()));
        }
    }
    local.push(-Vec3::Y);
    let ring = |r: u32, s: u32| 1 + (r - 1) * segs + s % segs;
    let bottom = local.len() as u32 - 1;
    let mut triangles = Vec::new();
    for s in 0..segs {
        triangles.push([0, ring(1, s + 1), ring(1, s)]);
        triangles.push([bottom, ring(rings - 1, s), ring(rings - 1, s + 1)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segs {
            let (a, b, c, d) = (ring(r, s), ring(r, s + 1), ring(r + 1, s), ring(r + 1, s + 1));
            triangles.push([a, b, d]);
            triangles.push([a, d, c]);
        }
    }
    let centre = |t: f32| Vec3::new(t - 0.5, 0.0, -4.0);
    let keys = (0..=segments).map(|k| {
        let c = centre(k as f32 / segments as f32);
        local.iter().map(|&p| c + p).collect()
    });
    let mesh = MotionMesh::new(keys.collect(), triangles).and_then(|m| m.with_rest(local.clone())).unwrap();
    scene_of(vec![object("sphere", mesh)])
}

/// `n × n` moving spheres (each `rings × segs × 2` triangles, radius 0.3) on a
/// grid in `[-2, 2]² × [-9, -3]`, each translating 0.1–0.6 units in its own
/// direction over the shutter (one segment): a scene of many moving objects.
fn many_spheres(n: u32, rings: u32, segs: u32) -> Scene {
    let one = moving_sphere(rings, segs, 1);
    let base = &one.objects[0].mesh;
    let mut rng = Rng(99);
    let mut objects = Vec::new();
    for i in 0..n * n {
        let c = Vec3::new(
            -2.0 + 4.0 * ((i % n) as f32 + 0.5) / n as f32,
            -2.0 + 4.0 * ((i / n) as f32 + 0.5) / n as f32,
            rng.range(-9.0, -3.0),
        );
        let motion = rng.unit() * rng.range(0.1, 0.6);
        let keys = (0..2)
            .map(|k| base.rest().iter().map(|&p| c + p * 0.3 + motion * (k as f32 - 0.5)).collect())
            .collect();
        let mesh =
            MotionMesh::new(keys, base.triangles().to_vec()).and_then(|m| m.with_rest(base.rest().to_vec())).unwrap();
        objects.push(object(&format!("sphere{i}"), mesh));
    }
    scene_of(objects)
}

/// `count` random triangles of size ~0.02–0.1 in `[-2, 2]² × [-7, -3]`, each moving
/// 0.1–0.3 units in a random direction over the shutter (one segment).
fn random_soup(count: u32) -> Scene {
    let mut rng = Rng(42);
    let (mut k0, mut k1) = (Vec::new(), Vec::new());
    for _ in 0..count {
        let c = Vec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-7.0, -3.0));
        let size = rng.range(0.02, 0.1);
        let motion = rng.unit() * rng.range(0.1, 0.3);
        for _ in 0..3 {
            let p = c + rng.unit() * size;
            k0.push(p);
            k1.push(p + motion);
        }
    }
    let triangles = (0..count).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
    let mesh = MotionMesh::new(vec![k0, k1], triangles).unwrap();
    scene_of(vec![object("soup", mesh)])
}

/// A scene and its query rays.
struct Workload {
    name: &'static str,
    scene: Scene,
    /// Eye-ray directions (origin: the eye) for candidate queries.
    eye_dirs: Vec<Vec3>,
    /// Eye rays at random shutter times for closest-hit queries.
    rays: Vec<Ray>,
    /// Finite segments through the object's region for occlusion queries.
    shadow_rays: Vec<Ray>,
}

impl Workload {
    /// Eye rays through `[-w, w] × [-h, h]` at depth 1; shadow segments from a
    /// sphere of radius `r_out` around `centre` towards points within `r_in` of it.
    fn new(name: &'static str, scene: Scene, w: f32, h: f32, centre: Vec3, r_out: f32, r_in: f32) -> Workload {
        let mut rng = Rng(7);
        let eye_dirs: Vec<Vec3> = (0..BATCH).map(|_| Vec3::new(rng.range(-w, w), rng.range(-h, h), -1.0)).collect();
        let rays = eye_dirs
            .iter()
            .map(|&dir| Ray { origin: Vec3::ZERO, dir, tmin: 0.0, tmax: f32::INFINITY, time: rng.f32() })
            .collect();
        let shadow_rays = (0..BATCH)
            .map(|_| {
                let origin = centre + rng.unit() * r_out;
                let target = centre + rng.unit() * (r_in * rng.f32());
                Ray { origin, dir: target - origin, tmin: 1e-4, tmax: 1.0, time: rng.f32() }
            })
            .collect();
        Workload { name, scene, eye_dirs, rays, shadow_rays }
    }
}

fn workloads() -> Vec<Workload> {
    let sphere = Vec3::new(0.0, 0.0, -4.0);
    vec![
        Workload::new("sphere-k1", moving_sphere(224, 224, 1), 0.5, 0.35, sphere, 3.0, 1.2),
        Workload::new("sphere-k4", moving_sphere(224, 224, 4), 0.5, 0.35, sphere, 3.0, 1.2),
        Workload::new("soup", random_soup(100_000), 0.6, 0.6, Vec3::new(0.0, 0.0, -5.0), 4.0, 2.0),
    ]
    .into_iter()
    // 100 spheres × 10,176 triangles ≈ 1.02 M triangles; only under `cargo bench`
    // (criterion gets `--bench`), not in the quick test-mode run of `cargo test`.
    .chain(
        std::env::args()
            .any(|a| a == "--bench")
            .then(|| Workload::new("many-1m", many_spheres(10, 49, 106), 0.45, 0.45, Vec3::new(0.0, 0.0, -6.0), 4.0, 2.5)),
    )
    .collect()
}

// ---- backends --------------------------------------------------------------------

type BuildFn = fn(&Scene) -> staa::Result<Box<dyn Accel>>;

/// The backends compared; add new ones here.
fn backends() -> Vec<(&'static str, BuildFn)> {
    #[cfg_attr(not(feature = "embree"), allow(unused_mut))]
    let mut list: Vec<(&'static str, BuildFn)> = vec![("bvh", |s| Ok(Box::new(staa::accel::bvh::Bvh::new(s)?)))];
    #[cfg(feature = "embree")]
    {
        use staa::accel::embree::{BuildQuality, EmbreeAccel, EmbreeOptions};
        list.push(("embree", |s| Ok(Box::new(EmbreeAccel::new(s)?))));
        if std::env::var_os("STAA_BENCH_VARIANTS").is_some() {
            list.push(("embree-nonrobust", |s| {
                Ok(Box::new(EmbreeAccel::with_options(s, EmbreeOptions { robust: false, ..EmbreeOptions::default() })?))
            }));
            list.push(("embree-high", |s| {
                let o = EmbreeOptions { ray_quality: BuildQuality::High, candidate_quality: BuildQuality::High, ..EmbreeOptions::default() };
                Ok(Box::new(EmbreeAccel::with_options(s, o)?))
            }));
        }
    }
    list
}

// ---- the generic benchmark -----------------------------------------------------

/// Prints what the timings cannot show: mean candidates per query, hit rates, and
/// the accelerator's build statistics.
fn report(workload: &Workload, backend: &str, accel: &dyn Accel) {
    let mut out: Vec<u32> = Vec::new();
    let mut candidates = 0usize;
    for &d in &workload.eye_dirs {
        out.clear();
        if let Some(rect) = staa::accel::slabs::eye_point(d) { accel.slabs_in_rect(rect, &mut out); }
        candidates += out.len();
    }
    let hits = workload.rays.iter().filter(|r| accel.intersect(r).is_some()).count();
    let occluded = workload.shadow_rays.iter().filter(|r| accel.occluded(r)).count();
    let stats = accel.build_stats();
    let n = BATCH as f64;
    eprintln!(
        "[{}/{backend}] {} triangles: {:.2} candidates/query, {:.1} % hit, {:.1} % occluded, build {:.1} ms, {:.1} MiB",
        workload.name,
        workload.scene.triangle_count(),
        candidates as f64 / n,
        100.0 * hits as f64 / n,
        100.0 * occluded as f64 / n,
        stats.build_seconds * 1e3,
        stats.memory_bytes as f64 / (1u64 << 20) as f64,
    );
}

/// Times the three query kinds of `accel` on `workload`.
fn bench_queries(c: &mut Criterion, workload: &Workload, backend: &str, accel: &dyn Accel) {
    let mut group = c.benchmark_group(format!("{}/candidates", workload.name));
    group.throughput(Throughput::Elements(BATCH as u64));
    group.bench_function(BenchmarkId::from_parameter(backend), |b| {
        let mut out: Vec<u32> = Vec::with_capacity(256);
        b.iter(|| {
            let mut total = 0usize;
            for &d in &workload.eye_dirs {
                out.clear();
                if let Some(rect) = staa::accel::slabs::eye_point(black_box(d)) { accel.slabs_in_rect(rect, &mut out); }
                total += out.len();
            }
            total
        })
    });
    group.finish();

    let mut group = c.benchmark_group(format!("{}/intersect", workload.name));
    group.throughput(Throughput::Elements(BATCH as u64));
    group.bench_function(BenchmarkId::from_parameter(backend), |b| {
        b.iter(|| workload.rays.iter().filter(|r| accel.intersect(black_box(r)).is_some()).count())
    });
    group.finish();

    let mut group = c.benchmark_group(format!("{}/occluded", workload.name));
    group.throughput(Throughput::Elements(BATCH as u64));
    group.bench_function(BenchmarkId::from_parameter(backend), |b| {
        b.iter(|| workload.shadow_rays.iter().filter(|r| accel.occluded(black_box(r))).count())
    });
    group.finish();
}

fn bench_build(c: &mut Criterion, workload: &Workload, backend: &str, build: BuildFn) {
    let mut group = c.benchmark_group(format!("{}/build", workload.name));
    group.sample_size(10);
    group.bench_function(BenchmarkId::from_parameter(backend), |b| {
        b.iter(|| build(black_box(&workload.scene)).expect("build"))
    });
    group.finish();
}

/// Seconds for one pass of `f` over a batch: the best of `rounds` passes.
fn best_of(rounds: usize, mut f: impl FnMut() -> usize) -> f64 {
    (0..rounds)
        .map(|_| {
            let start = std::time::Instant::now();
            black_box(f());
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// `STAA_BENCH_COMPARE=1`: instead of criterion, an interleaved A/B comparison of
/// every backend (variants included): each round times one batch of each query
/// kind on each backend in turn, and the best of the rounds is printed in million
/// rays per second. Interleaving keeps a shared, noisy machine fair to all.
fn compare(workloads: &[Workload], backends: &[(&'static str, BuildFn)]) {
    const ROUNDS: usize = 15;
    eprintln!("{:<10} {:<18} {:>10} {:>10} {:>10} {:>10}", "workload", "backend", "cand M/s", "hit M/s", "occl M/s", "build ms");
    for workload in workloads {
        let accels: Vec<_> = backends.iter().map(|(name, build)| (*name, *build, build(&workload.scene).expect("build"))).collect();
        let mut best = vec![[f64::INFINITY; 4]; accels.len()];
        for _ in 0..ROUNDS {
            for (i, (_, build, accel)) in accels.iter().enumerate() {
                let mut out: Vec<u32> = Vec::with_capacity(256);
                let times = [
                    best_of(1, || {
                        workload.eye_dirs.iter().map(|&d| {
                            out.clear();
                            if let Some(rect) = staa::accel::slabs::eye_point(d) { accel.slabs_in_rect(rect, &mut out); }
                            out.len()
                        }).sum()
                    }),
                    best_of(1, || workload.rays.iter().filter(|r| accel.intersect(r).is_some()).count()),
                    best_of(1, || workload.shadow_rays.iter().filter(|r| accel.occluded(r)).count()),
                    best_of(1, || {
                        drop(build(&workload.scene).expect("build"));
                        0
                    }),
                ];
                for (b, t) in best[i].iter_mut().zip(times) {
                    *b = b.min(t);
                }
            }
        }
        for ((name, _, _), t) in accels.iter().zip(&best) {
            let rate = |secs: f64| BATCH as f64 / secs / 1e6;
            eprintln!(
                "{:<10} {:<18} {:>10.3} {:>10.3} {:>10.3} {:>10.1}",
                workload.name,
                name,
                rate(t[0]),
                rate(t[1]),
                rate(t[2]),
                t[3] * 1e3
            );
        }
    }
}

fn accel_benches(c: &mut Criterion) {
    let backends = backends();
    if std::env::var_os("STAA_BENCH_COMPARE").is_some() {
        compare(&workloads(), &backends);
        return;
    }
    if backends.is_empty() {
        eprintln!("no accelerator backend is enabled (build with the `embree` feature)");
        return;
    }
    for workload in workloads() {
        for &(name, build) in &backends {
            let accel = build(&workload.scene).expect("build");
            report(&workload, name, accel.as_ref());
            bench_queries(c, &workload, name, accel.as_ref());
            bench_build(c, &workload, name, build);
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(20);
    targets = accel_benches
}
criterion_main!(benches);
