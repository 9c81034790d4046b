//! Accelerator benchmarks: build time, candidate queries, closest-hit and
//! occlusion rays on a 100k-triangle moving UV sphere (1 and 4 motion segments), a
//! 100k-triangle static random soup and a door spinning with 32 segments.
//!
//! Every measurement is a generic function over `&dyn Accel`, so backends run side
//! by side on the same rays. `STAA_BENCH_BACKENDS` (comma-separated, default
//! `bvh,bvh-no-time-splits`) picks them: `bvh` (the default options),
//! `bvh-no-time-splits`, `bvh-swept-boxes` (no linear motion bounds),
//! `bvh-swept-no-time-splits` (neither), and
//! `embree` with the `embree` feature once that backend is implemented.
//!
//! Run: `cargo bench --bench bvh` (add `-- <filter>` to pick benchmarks). Summary
//! lines (mean candidates per query, hit rates, bytes per primitive) go to stderr.
//! Under `cargo test` every function runs once on scenes 25 times smaller.
//!
//! Queries are timed by the CPU time of the benchmarking thread (Linux
//! `/proc/thread-self/schedstat`), which a machine shared with other jobs
//! disturbs far less than the wall clock; `STAA_BENCH_CLOCK=wall` restores the
//! wall clock. Builds are timed by the wall clock (they use the rayon pool); the
//! summary line adds the single-threaded CPU time.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::{Quat, Vec3};
use staa::accel::bvh::{Bvh, BvhInfo, BvhOptions};
use staa::accel::{Accel, Ray};
use staa::geometry::{MotionMesh, Shutter};
use staa::scene::{Albedo, Camera, Material, Object, Outputs, RenderSettings, Scene};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

struct Rng(u64);

impl Rng {
    fn f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.f32()
    }
}

fn scene(objects: Vec<Object>) -> Scene {
    Scene {
        source: PathBuf::from("bench"),
        camera: Camera { fov_y: 0.8 },
        shutter: Shutter { open: 0.0, close: 1.0 },
        objects,
        lights: Vec::new(),
        background: Vec3::ZERO,
        settings: RenderSettings::default(),
        outputs: Outputs::default(),
        inputs: Vec::new(),
    }
}

fn object(name: &str, keys: Vec<Vec<Vec3>>, triangles: Vec<[u32; 3]>) -> Object {
    Object {
        name: name.into(),
        mesh: MotionMesh::new(keys, triangles).expect("a consistent mesh").into(),
        material: Material { albedo: Albedo::Constant(Vec3::ONE), specular: None },
        casts_shadows: true,
    }
}

/// A UV sphere of radius 1 at `(0, 0, -4)`, `2 · slices · (stacks - 1)` triangles
/// (250 × 200: 99,500), translating by its radius along x over the shutter.
fn moving_sphere(segments: u32, small: bool) -> Scene {
    let (slices, stacks) = if small { (50u32, 40u32) } else { (250u32, 200u32) };
    let centre = Vec3::new(0.0, 0.0, -4.0);
    let mut rest = Vec::new();
    for i in 0..=stacks {
        let theta = std::f32::consts::PI * i as f32 / stacks as f32;
        for j in 0..slices {
            let phi = std::f32::consts::TAU * j as f32 / slices as f32;
            rest.push(Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin()));
        }
    }
    let mut tris = Vec::new();
    let at = |i: u32, j: u32| i * slices + j % slices;
    for i in 0..stacks {
        for j in 0..slices {
            if i != 0 {
                tris.push([at(i, j), at(i + 1, j), at(i, j + 1)]);
            }
            if i != stacks - 1 {
                tris.push([at(i, j + 1), at(i + 1, j), at(i + 1, j + 1)]);
            }
        }
    }
    let keys = (0..=segments)
        .map(|k| {
            let t = k as f32 / segments as f32;
            let offset = Vec3::new(t, 0.0, 0.0);
            rest.iter().map(|&p| centre + p + offset).collect()
        })
        .collect();
    scene(vec![object("sphere", keys, tris)])
}

/// 100k static random triangles of edge ≈ 0.03 in a 3 × 3 × 3 box at z = -4.
fn random_soup(small: bool) -> Scene {
    let mut rng = Rng(1);
    let mut verts = Vec::new();
    let mut tris = Vec::new();
    for i in 0..if small { 4_000 } else { 100_000u32 } {
        let c = Vec3::new(rng.range(-1.5, 1.5), rng.range(-1.5, 1.5), rng.range(-5.5, -2.5));
        for _ in 0..3 {
            verts.push(c + Vec3::new(rng.range(-0.03, 0.03), rng.range(-0.03, 0.03), rng.range(-0.03, 0.03)));
        }
        tris.push([3 * i, 3 * i + 1, 3 * i + 2]);
    }
    scene(vec![object("soup", vec![verts], tris)])
}

/// A 2 × 2 door of 20,000 triangles spinning half a turn about its hinge (the y
/// axis at x = 0, z = -5) with 32 segments.
fn spinning_door(small: bool) -> Scene {
    let (nx, ny) = if small { (10u32, 40u32) } else { (50u32, 200u32) };
    let mut rest = Vec::new();
    for i in 0..=ny {
        for j in 0..=nx {
            rest.push(Vec3::new(2.0 * j as f32 / nx as f32, 2.0 * i as f32 / ny as f32 - 1.0, 0.0));
        }
    }
    let at = |i: u32, j: u32| i * (nx + 1) + j;
    let mut tris = Vec::new();
    for i in 0..ny {
        for j in 0..nx {
            tris.push([at(i, j), at(i, j + 1), at(i + 1, j)]);
            tris.push([at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)]);
        }
    }
    let hinge = Vec3::new(0.0, 0.0, -5.0);
    let k = 32;
    let keys = (0..=k)
        .map(|s| {
            let q = Quat::from_rotation_y(std::f32::consts::PI * s as f32 / k as f32);
            rest.iter().map(|&p| hinge + q * p).collect()
        })
        .collect();
    scene(vec![object("door", keys, tris)])
}

/// Rays of one scene: primary rays from the eye through a window around the
/// geometry at random times, and shadow rays from their hits towards a light.
struct RaySet {
    primary: Vec<Ray>,
    shadow: Vec<Ray>,
}

fn rays(reference: &dyn Accel, window: (Vec3, Vec3), count: usize) -> RaySet {
    let mut rng = Rng(7);
    let (lo, hi) = window;
    let primary: Vec<Ray> = (0..count)
        .map(|_| {
            let target = Vec3::new(rng.range(lo.x, hi.x), rng.range(lo.y, hi.y), lo.z);
            Ray { origin: Vec3::ZERO, dir: target, tmin: 0.0, tmax: f32::INFINITY, time: rng.f32() }
        })
        .collect();
    let light = Vec3::new(6.0, 6.0, 2.0);
    let shadow = primary
        .iter()
        .map(|r| {
            let p = match reference.intersect(r) {
                Some(h) => r.origin + r.dir * h.distance,
                None => Vec3::new(rng.range(lo.x, hi.x), rng.range(lo.y, hi.y), lo.z - rng.range(0.0, 2.0)),
            };
            Ray { origin: p, dir: light - p, tmin: 1e-4, tmax: 1.0, time: r.time }
        })
        .collect();
    RaySet { primary, shadow }
}

/// A built backend: the accelerator, and the BVH's shape where it is one.
struct Built {
    accel: Box<dyn Accel>,
    info: Option<BvhInfo>,
}

type Builder = fn(&Scene) -> Built;

fn bvh_with(scene: &Scene, options: &BvhOptions) -> Built {
    let bvh = Bvh::with_options(scene, options).expect("bvh build");
    let info = Some(bvh.info());
    Built { accel: Box::new(bvh), info }
}

fn backends() -> Vec<(&'static str, Builder)> {
    let wanted = std::env::var("STAA_BENCH_BACKENDS").unwrap_or_else(|_| "bvh,bvh-no-time-splits".into());
    let mut all: Vec<(&'static str, Builder)> = vec![
        ("bvh", |s| bvh_with(s, &BvhOptions::default())),
        ("bvh-no-time-splits", |s| bvh_with(s, &BvhOptions { time_splits: false, ..BvhOptions::default() })),
        ("bvh-swept-boxes", |s| bvh_with(s, &BvhOptions { motion_bounds: false, ..BvhOptions::default() })),
        ("bvh-swept-no-time-splits", |s| {
            bvh_with(s, &BvhOptions { motion_bounds: false, time_splits: false, ..BvhOptions::default() })
        }),
    ];
    #[cfg(feature = "embree")]
    all.push(("embree", |s| Built {
        accel: Box::new(staa::accel::embree::EmbreeAccel::new(s).expect("embree build")),
        info: None,
    }));
    all.retain(|(name, _)| wanted.split(',').any(|w| w.trim() == *name));
    all
}

/// Whether criterion runs as a benchmark (`cargo bench`) rather than once per
/// function as a test (`cargo test --all-targets`): tests get small scenes.
fn benchmarking() -> bool {
    std::env::args().any(|a| a == "--bench")
}

/// CPU time of the calling thread (Linux), so that queries are timed by the work
/// they do even on a machine shared with other jobs; `None` elsewhere or when
/// `STAA_BENCH_CLOCK=wall`.
fn thread_cpu() -> Option<Duration> {
    if std::env::var("STAA_BENCH_CLOCK").is_ok_and(|c| c == "wall") {
        return None;
    }
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok().map(Duration::from_nanos)
}

/// Runs `f` `iters` times, timed by [`thread_cpu`] where available, else by the
/// wall clock.
fn timed(iters: u64, mut f: impl FnMut()) -> Duration {
    let wall = Instant::now();
    let cpu = thread_cpu();
    for _ in 0..iters {
        f();
    }
    match (cpu, thread_cpu()) {
        (Some(a), Some(b)) => b.saturating_sub(a),
        _ => wall.elapsed(),
    }
}

/// Candidate queries, closest-hit and occlusion rays for one backend.
fn bench_queries(c: &mut Criterion, scene_name: &str, backend: &str, accel: &dyn Accel, rays: &RaySet) {
    let n = rays.primary.len();
    // Summary outside the timing.
    let mut out: Vec<u32> = Vec::new();
    let mut total = 0usize;
    for r in &rays.primary {
        out.clear();
        if let Some(rect) = staa::accel::slabs::eye_point(r.dir) { accel.slabs_in_rect(rect, &mut out); }
        total += out.len();
    }
    let hits = rays.primary.iter().filter(|r| accel.intersect(r).is_some()).count();
    let occluded = rays.shadow.iter().filter(|r| accel.occluded(r)).count();
    eprintln!(
        "{scene_name}/{backend}: {:.1} candidates per query, {:.1} % primary hits, {:.1} % shadow rays occluded",
        total as f64 / n as f64,
        100.0 * hits as f64 / n as f64,
        100.0 * occluded as f64 / n as f64
    );

    let mut g = c.benchmark_group(format!("{scene_name}/{backend}"));
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("candidates", |b| {
        b.iter_custom(|iters| {
            timed(iters, || {
                for r in &rays.primary {
                    out.clear();
                    if let Some(rect) = staa::accel::slabs::eye_point(black_box(r.dir)) { accel.slabs_in_rect(rect, &mut out); }
                    black_box(out.len());
                }
            })
        })
    });
    g.bench_function("intersect", |b| {
        b.iter_custom(|iters| {
            timed(iters, || {
                black_box(rays.primary.iter().filter(|r| accel.intersect(black_box(r)).is_some()).count());
            })
        })
    });
    g.bench_function("occluded", |b| {
        b.iter_custom(|iters| {
            timed(iters, || {
                black_box(rays.shadow.iter().filter(|r| accel.occluded(black_box(r))).count());
            })
        })
    });
    g.finish();
}

fn bench_build(c: &mut Criterion, scene_name: &str, scene: &Scene) {
    let mut g = c.benchmark_group(format!("{scene_name}/build"));
    g.sample_size(10);
    for (name, build) in backends() {
        g.bench_with_input(BenchmarkId::from_parameter(name), scene, |b, s| b.iter(|| build(black_box(s))));
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    let small = !benchmarking();
    let cases: Vec<(&str, Scene, (Vec3, Vec3))> = vec![
        ("sphere-k1", moving_sphere(1, small), (Vec3::new(-1.4, -1.4, -4.0), Vec3::new(2.4, 1.4, -4.0))),
        ("sphere-k4", moving_sphere(4, small), (Vec3::new(-1.4, -1.4, -4.0), Vec3::new(2.4, 1.4, -4.0))),
        ("soup", random_soup(small), (Vec3::new(-1.2, -1.2, -4.0), Vec3::new(1.2, 1.2, -4.0))),
        ("door-k32", spinning_door(small), (Vec3::new(-2.4, -1.2, -5.0), Vec3::new(2.4, 1.2, -5.0))),
    ];
    for (name, scene, window) in &cases {
        bench_build(c, name, scene);
        // The same rays for every backend, from a reference BVH.
        let reference = Bvh::new(scene).expect("bvh");
        let set = rays(&reference, *window, if small { 500 } else { 10_000 });
        drop(reference);
        for (backend, build) in backends() {
            let built = build(scene);
            let stats = built.accel.build_stats();
            let prims: usize =
                scene.objects.iter().map(|o| o.mesh.triangles().len() * o.mesh.segments().max(1) as usize).sum();
            eprint!(
                "{name}/{backend}: {} triangles, {prims} primitives, built in {:.1} ms, {:.1} MB held",
                scene.triangle_count(),
                stats.build_seconds * 1e3,
                stats.memory_bytes as f64 / 1e6,
            );
            if backend.starts_with("bvh") {
                let options = BvhOptions {
                    parallel: false,
                    time_splits: !backend.ends_with("no-time-splits"),
                    motion_bounds: !backend.starts_with("bvh-swept"),
                    ..BvhOptions::default()
                };
                let cpu = timed(1, || drop(black_box(Bvh::with_options(scene, &options))));
                eprint!(" ({:.1} ms on one thread)", cpu.as_secs_f64() * 1e3);
            }
            if let Some(i) = built.info {
                eprint!(
                    ", {:.1} bytes/primitive (nodes + references), {} nodes ({} moving), {} leaves, depth {}",
                    i.bytes_per_primitive(),
                    i.nodes,
                    i.moving_nodes,
                    i.leaves,
                    i.max_depth
                );
            }
            eprintln!();
            bench_queries(c, name, backend, built.accel.as_ref(), &set);
        }
    }
}

criterion_group! {
    name = group;
    config = Criterion::default().sample_size(10).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    targets = benches
}
criterion_main!(group);
