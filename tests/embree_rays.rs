//! Embree rays at one time against the exact brute force, and the bindings' version
//! against the library's.
//!
//! `intersect` and `occluded` must agree with [`BruteForce`] (exact `f64`) on random
//! fast-moving scenes at random times, except on grazing rays: at least 99.9 % of
//! the rays agree (same hit/miss, same object and triangle, distance within 1e-4
//! relative), and every disagreement is a graze (the brute-force barycentrics or
//! Embree's are within 1e-4 of an edge, or two triangles tie in distance).

#![cfg(feature = "embree")]

mod embree_support;

use embree_support::{random_scene, Rng};
use glam::{DVec3, Vec3};
use staa::accel::brute::BruteForce;
use staa::geometry::triangle_at_f64;
use staa::accel::embree::{library_version, EmbreeAccel, EmbreeOptions, BINDINGS_VERSION};
use staa::accel::{Accel, Hit, Ray};
use staa::scene::Scene;

#[test]
fn vendored_bindings_match_the_library_at_run_time() {
    let runtime = library_version().expect("an Embree device");
    assert_eq!(runtime, BINDINGS_VERSION, "regenerate vendor-bindings/ (generate.sh) for Embree {runtime}");
}

/// How far (in render-space units, relative to the coordinates' magnitude) the ray
/// passes from the boundary of triangle `triangle` of `object` at the ray's time:
/// the distance from the ray's crossing of the triangle's plane to the nearest edge,
/// inside or outside. Degenerate triangles and rays in the plane count as 0.
fn relative_edge_distance(scene: &Scene, ray: &Ray, object: u32, triangle: u32) -> f64 {
    let mesh = &scene.objects[object as usize].mesh;
    let [a, b, c] = triangle_at_f64(mesh, triangle, ray.time as f64);
    let (o, d) = (ray.origin.as_dvec3(), ray.dir.as_dvec3());
    let scale = a.abs().max(b.abs()).max(c.abs()).max(o.abs()).max_element().max(1e-30);
    let n = (b - a).cross(c - a);
    let denom = n.dot(d);
    if n.length() <= 1e-12 * scale * scale || denom.abs() <= 1e-9 * n.length() * d.length() {
        return 0.0;
    }
    let q = o + d * (n.dot(a - o) / denom);
    let to_segment = |p: DVec3, q0: DVec3, q1: DVec3| {
        let e = q1 - q0;
        let f = ((p - q0).dot(e) / e.length_squared()).clamp(0.0, 1.0);
        (p - (q0 + e * f)).length()
    };
    to_segment(q, a, b).min(to_segment(q, b, c)).min(to_segment(q, c, a)) / scale
}

fn agree(a: &Option<Hit>, b: &Option<Hit>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => {
            a.object == b.object
                && a.triangle == b.triangle
                && (a.distance - b.distance).abs() <= 1e-4 * a.distance.abs().max(b.distance.abs())
        }
        _ => false,
    }
}

/// A disagreement is excused when it is a graze: the ray passes within 1e-5
/// (relative to the coordinates, ~80 f32 ulps) of an edge of a triangle either side
/// reports, or the two hits are at (nearly) the same distance.
fn grazing(scene: &Scene, ray: &Ray, embree: &Option<Hit>, brute: &Option<Hit>) -> bool {
    let near_edge = |h: &Hit| relative_edge_distance(scene, ray, h.object, h.triangle) <= 1e-5;
    match (embree, brute) {
        (Some(e), Some(b)) => {
            near_edge(e) || near_edge(b) || (e.distance - b.distance).abs() <= 1e-4 * e.distance.abs().max(b.distance.abs())
        }
        (Some(h), None) | (None, Some(h)) => near_edge(h),
        (None, None) => true,
    }
}

#[derive(Default, Debug)]
struct Tally {
    rays: usize,
    hits: usize,
    disagree: usize,
    worst_relative_distance: f64,
    occlusion_rays: usize,
    occluded: usize,
    occlusion_disagree: usize,
}

/// Random rays at random times: from the eye towards points of triangles (so most
/// hit), uniform directions from the eye, and from random points in the scene.
fn random_ray(rng: &mut Rng, scene: &Scene) -> Ray {
    let time = if rng.chance(0.1) { [0.0, 1.0, 0.5][rng.below(3)] } else { rng.f32() };
    let origin = if rng.chance(0.7) { Vec3::ZERO } else { rng.in_box(Vec3::splat(-6.0), Vec3::new(6.0, 6.0, 2.0)) };
    let object = &scene.objects[rng.below(scene.objects.len())];
    let dir = if rng.chance(0.75) && !object.mesh.triangles().is_empty() {
        let tri = rng.below(object.mesh.triangles().len()) as u32;
        let [a, b, c] = triangle_at_f64(&object.mesh, tri, time as f64);
        let (u, v) = (rng.f64(), rng.f64());
        let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
        (a + (b - a) * u + (c - a) * v - origin.as_dvec3()).as_vec3()
    } else {
        rng.unit()
    };
    Ray { origin, dir, tmin: 0.0, tmax: f32::INFINITY, time }
}

fn check_scene(seed: u64, options: EmbreeOptions, tally: &mut Tally) {
    let mut rng = Rng::new(seed);
    let scene = random_scene(&mut rng, 60);
    let embree = EmbreeAccel::with_options(&scene, options).expect("build");
    let brute = BruteForce::new(&scene);
    for _ in 0..500 {
        let ray = random_ray(&mut rng, &scene);
        if ray.dir == Vec3::ZERO {
            continue;
        }
        let (e, b) = (embree.intersect(&ray), brute.intersect(&ray));
        tally.rays += 1;
        tally.hits += b.is_some() as usize;
        if let (Some(e), Some(b)) = (&e, &b) {
            if e.object == b.object && e.triangle == b.triangle {
                let rel = ((e.distance - b.distance).abs() / b.distance.abs().max(1e-30)) as f64;
                tally.worst_relative_distance = tally.worst_relative_distance.max(rel);
            }
        }
        if !agree(&e, &b) {
            tally.disagree += 1;
            assert!(grazing(&scene, &ray, &e, &b), "seed {seed}: not a graze: {ray:?}\n embree {e:?}\n brute {b:?}");
        }
        // A shadow segment of random length along the same ray.
        let shadow = Ray { tmin: 1e-3, tmax: rng.range(0.5, 20.0), ..ray };
        let (eo, bo) = (embree.occluded(&shadow), brute.occluded(&shadow));
        tally.occlusion_rays += 1;
        tally.occluded += bo as usize;
        if eo != bo {
            tally.occlusion_disagree += 1;
        }
        // The exact occlusion must agree with brute force always, not just mostly:
        // it is the same f64 predicate behind a conservative cull.
        assert_eq!(embree.occluded_exact(&shadow), bo, "seed {seed}: exact occlusion differs: {shadow:?}");
        let unbounded = Ray { tmax: f32::INFINITY, ..shadow };
        assert_eq!(embree.occluded_exact(&unbounded), brute.occluded(&unbounded), "seed {seed}: {unbounded:?}");
    }
}

fn run(options: EmbreeOptions) -> Tally {
    let mut tally = Tally::default();
    for seed in 0..24u64 {
        check_scene(1000 + seed, options, &mut tally);
    }
    tally
}

#[test]
fn intersect_and_occluded_agree_with_brute_force() {
    let tally = run(EmbreeOptions::default());
    eprintln!("intersect_and_occluded_agree_with_brute_force: {tally:?}");
    assert!(tally.hits * 2 > tally.rays, "most rays should hit: {tally:?}");
    assert!(tally.occluded * 5 > tally.occlusion_rays, "{tally:?}");
    assert!(tally.disagree * 1000 <= tally.rays, "more than 0.1 % disagree: {tally:?}");
    assert!(tally.occlusion_disagree * 1000 <= tally.occlusion_rays, "{tally:?}");
    assert!(tally.worst_relative_distance <= 1e-4, "{tally:?}");
}

#[test]
fn non_robust_scenes_agree_too() {
    let tally = run(EmbreeOptions { robust: false, ..EmbreeOptions::default() });
    eprintln!("non_robust_scenes_agree_too: {tally:?}");
    assert!(tally.disagree * 1000 <= tally.rays, "{tally:?}");
    assert!(tally.occlusion_disagree * 1000 <= tally.occlusion_rays, "{tally:?}");
}

#[test]
fn hits_interpolate_like_the_motion_model() {
    // The hit point from Embree's barycentrics lies on the triangle at the ray's
    // time (linear motion between keys), for the nearest hits found above.
    let mut rng = Rng::new(5);
    let scene = random_scene(&mut rng, 40);
    let embree = EmbreeAccel::new(&scene).unwrap();
    let mut checked = 0;
    for _ in 0..2000 {
        let ray = random_ray(&mut rng, &scene);
        let Some(hit) = embree.intersect(&ray) else { continue };
        let mesh = &scene.objects[hit.object as usize].mesh;
        let [a, b, c] = triangle_at_f64(mesh, hit.triangle, ray.time as f64);
        let (u, v) = (hit.u as f64, hit.v as f64);
        let on_triangle = a * (1.0 - u - v) + b * u + c * v;
        let on_ray = ray.origin.as_dvec3() + ray.dir.as_dvec3() * hit.distance as f64;
        let scale = a.abs().max(b.abs()).max(c.abs()).max_element().max(on_ray.abs().max_element()).max(1.0);
        assert!((on_triangle - on_ray).length() <= 1e-4 * scale, "{ray:?} {hit:?}: {on_triangle} vs {on_ray}");
        checked += 1;
    }
    assert!(checked > 1000);
}

/// Rays aimed exactly at triangle edges and vertices at the ray's time: here the
/// f32 and f64 answers may differ; every difference must be a graze, and the
/// count is printed (`--nocapture`) to quantify how often it happens.
#[test]
fn grazing_rays_disagree_only_as_grazes() {
    let mut tally = Tally::default();
    for seed in 0..12u64 {
        let mut rng = Rng::new(5000 + seed);
        let scene = random_scene(&mut rng, 60);
        let embree = EmbreeAccel::new(&scene).unwrap();
        let brute = BruteForce::new(&scene);
        for _ in 0..500 {
            let object = &scene.objects[rng.below(scene.objects.len())];
            let time = rng.f32();
            let tri = rng.below(object.mesh.triangles().len()) as u32;
            let v = triangle_at_f64(&object.mesh, tri, time as f64);
            let (i, j) = (rng.below(3), rng.below(3));
            let target: DVec3 = v[i].lerp(v[j], if i == j { 0.0 } else { rng.f64() });
            let ray = Ray { origin: Vec3::ZERO, dir: target.as_vec3(), tmin: 0.0, tmax: f32::INFINITY, time };
            if ray.dir == Vec3::ZERO {
                continue;
            }
            let (e, b) = (embree.intersect(&ray), brute.intersect(&ray));
            tally.rays += 1;
            tally.hits += b.is_some() as usize;
            if !agree(&e, &b) {
                tally.disagree += 1;
                assert!(grazing(&scene, &ray, &e, &b), "not a graze: {ray:?}\n embree {e:?}\n brute {b:?}");
            }
            // Exact occlusion has no grazes: it is brute force's own predicate.
            assert_eq!(embree.occluded_exact(&ray), brute.occluded(&ray), "exact occlusion on a graze: {ray:?}");
        }
    }
    eprintln!("grazing_rays_disagree_only_as_grazes: {tally:?}");
    assert!(tally.disagree > 0, "aiming at edges should produce some grazes: {tally:?}");
}

/// Rays aimed exactly at the shared edges and vertices of a moving grid of
/// triangles (two motion segments): with `RTC_SCENE_FLAG_ROBUST` (the default) no
/// ray aimed at a shared edge slips through, at key times or between them. Rays
/// exactly through a shared vertex may (Embree's robust test is watertight on
/// edges, not always at vertices): at most 1 % of them. The non-robust leak counts
/// are printed for the record; they are why robust is the default.
#[test]
fn shared_edges_are_watertight() {
    use embree_support::{object, scene_of};
    let n = 24u32;
    let grid = |k: f32| -> Vec<Vec3> {
        (0..=n)
            .flat_map(|j| (0..=n).map(move |i| (i, j)))
            .map(|(i, j)| {
                let (x, y) = (i as f32 / n as f32 * 2.0 - 1.0, j as f32 / n as f32 * 2.0 - 1.0);
                Vec3::new(x + 0.3 * k, y, -3.0 - 0.4 * x + 0.2 * y * k)
            })
            .collect()
    };
    let idx = |i: u32, j: u32| j * (n + 1) + i;
    let triangles: Vec<[u32; 3]> = (0..n)
        .flat_map(|j| (0..n).map(move |i| (i, j)))
        .flat_map(|(i, j)| [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)], [idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]])
        .collect();
    let scene = scene_of(vec![object("grid".into(), vec![grid(0.0), grid(1.0), grid(0.5)], triangles, true)]);
    let mesh = &scene.objects[0].mesh;
    // [robust, non-robust] × [vertex rays, edge rays]: (rays, leaks).
    let mut tally = [[(0usize, 0usize); 2]; 2];
    for (v, robust) in [true, false].into_iter().enumerate() {
        let accel = EmbreeAccel::with_options(&scene, EmbreeOptions { robust, ..EmbreeOptions::default() }).unwrap();
        let mut rng = Rng::new(11);
        for _ in 0..20_000 {
            let time = [0.0, 0.5, 1.0, rng.f32()][rng.below(4)];
            let (i, j) = (1 + rng.below(n as usize - 2) as u32, 1 + rng.below(n as usize - 2) as u32);
            let p = |a: u32| mesh.position_at(a, time);
            let kind = rng.below(4);
            let target = match kind {
                0 => p(idx(i, j)),
                1 => p(idx(i, j)).lerp(p(idx(i + 1, j)), rng.f32()),
                2 => p(idx(i, j)).lerp(p(idx(i, j + 1)), rng.f32()),
                _ => p(idx(i, j)).lerp(p(idx(i + 1, j + 1)), rng.f32()),
            };
            let ray = Ray { origin: Vec3::ZERO, dir: target, tmin: 0.0, tmax: f32::INFINITY, time };
            let leak = accel.intersect(&ray).is_none() || !accel.occluded(&ray);
            let cell = &mut tally[v][(kind != 0) as usize];
            cell.0 += 1;
            cell.1 += leak as usize;
        }
    }
    eprintln!(
        "shared_edges_are_watertight: (rays, leaks) robust vertices {:?} edges {:?}; non-robust vertices {:?} edges {:?}",
        tally[0][0], tally[0][1], tally[1][0], tally[1][1]
    );
    assert_eq!(tally[0][1].1, 0, "robust scenes must not leak through shared edges");
    assert!(tally[0][0].1 * 100 <= tally[0][0].0, "robust vertex leaks over 1 %: {:?}", tally[0][0]);
}
