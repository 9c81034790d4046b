//! Embree's candidates are conservative (DESIGN.md §8): for random eye rays into
//! the view window and fast-moving triangle soups, the slabs Embree's broad phase
//! returns for the ray's image-plane point are exactly the linear scan's, none
//! repeated, and every (triangle, segment) that the exact `f64` brute force finds
//! hit at any of 66 sampled times of the segment (64 interior + both ends) is among
//! them.
//!
//! Case count: `STAA_PROPTEST_CASES` (default 48, about two seconds in release).

#![cfg(feature = "embree")]

mod embree_support;

use embree_support::{cases, object, random_scene, ray_meets_box, scene_of, swept_box, Rng};
use glam::{DVec3, Vec3};
use proptest::prelude::*;
use staa::geometry::{ray_triangle_f64, triangle_at_f64};
use staa::accel::embree::EmbreeAccel;
use staa::accel::{Accel, Candidate};
use staa::scene::Scene;
use std::collections::HashSet;

/// Times sampled per motion segment by the brute-force check.
const TIME_SAMPLES: u32 = 64;

#[derive(Default, Debug)]
struct Tally {
    rays: usize,
    /// Rays with at least one brute-force hit.
    rays_hitting: usize,
    /// (triangle, segment) pairs the brute force found hit.
    true_hits: usize,
    /// Primitives whose exact box the ray meets.
    box_hits: usize,
    candidates: usize,
}

/// Rays from the eye: uniform directions; aimed at points of triangles at random
/// times; through corners and edges of exact swept boxes (grazing); through
/// triangle vertices at key times (grazing).
fn eye_rays(rng: &mut Rng, scene: &Scene, count: usize) -> Vec<Vec3> {
    let mut dirs = Vec::with_capacity(count);
    let objects: Vec<_> = scene.objects.iter().filter(|o| !o.mesh.triangles().is_empty()).collect();
    while dirs.len() < count {
        let mesh = &objects[rng.below(objects.len())].mesh;
        let tri = rng.below(mesh.triangles().len()) as u32;
        let segments = mesh.segments().max(1);
        let seg = rng.below(segments as usize) as u32;
        let dir = match rng.below(10) {
            0 | 1 => rng.unit(),
            2..=5 => {
                let t = (seg as f64 + rng.f64()) / segments as f64;
                let [a, b, c] = triangle_at_f64(mesh, tri, t);
                let (u, v) = (rng.f64(), rng.f64());
                let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
                (a + (b - a) * u + (c - a) * v).as_vec3()
            }
            6 | 7 => {
                let (lo, hi) = swept_box(mesh, tri, seg);
                let corner = |i: usize| Vec3::new(if i & 1 == 0 { lo.x } else { hi.x }, if i & 2 == 0 { lo.y } else { hi.y }, if i & 4 == 0 { lo.z } else { hi.z });
                let (i, j) = (rng.below(8), rng.below(8));
                if rng.chance(0.5) {
                    corner(i)
                } else {
                    // A point on the segment between two corners: an edge when they
                    // differ in one coordinate, else a face or body diagonal.
                    corner(i).lerp(corner(j), rng.f32())
                }
            }
            _ => {
                let key = if mesh.is_static() { 0 } else { seg as usize + rng.below(2) };
                mesh.keys()[key][mesh.triangles()[tri as usize][rng.below(3)] as usize]
            }
        };
        if dir != Vec3::ZERO && dir.is_finite() {
            dirs.push(dir);
        }
    }
    dirs
}

/// Whether the brute force finds triangle `tri` hit at some sampled time of `seg`.
fn brute_hits(mesh: &staa::geometry::MotionMesh, tri: u32, seg: u32, dir: DVec3) -> bool {
    if mesh.is_static() {
        return ray_triangle_f64(DVec3::ZERO, dir, triangle_at_f64(mesh, tri, 0.0)).is_some();
    }
    let k = mesh.segments() as f64;
    (0..=TIME_SAMPLES + 1).any(|j| {
        let t = (seg as f64 + j as f64 / (TIME_SAMPLES + 1) as f64) / k;
        ray_triangle_f64(DVec3::ZERO, dir, triangle_at_f64(mesh, tri, t)).is_some()
    })
}

fn check_rays(scene: &Scene, accel: &dyn Accel, dirs: &[Vec3], tally: &mut Tally) -> Result<(), TestCaseError> {
    let front_only = staa::accel::slabs::front_faces_only(scene);
    let w = accel.slabs().window();
    let mut ids = Vec::new();
    let mut linear = Vec::new();
    for &dir in dirs {
        if !(dir.z < 0.0) {
            continue;
        }
        let (x, y) = (dir.x / -dir.z, dir.y / -dir.z);
        if !(x >= w[0] && x <= w[2] && y >= w[1] && y <= w[3]) {
            continue;
        }
        ids.clear();
        accel.slabs_in_rect([x, y, x, y], &mut ids);
        ids.sort_unstable();
        let n = ids.len();
        ids.dedup();
        prop_assert_eq!(ids.len(), n, "duplicate slabs for dir {}", dir);
        linear.clear();
        accel.slabs().in_rect_linear([x, y, x, y], &mut linear);
        prop_assert_eq!(&ids, &linear, "Embree's broad phase differs from the linear scan for dir {}", dir);
        let set: HashSet<Candidate> = ids
            .iter()
            .map(|&i| {
                let k = accel.slabs().key_of(i);
                Candidate { object: k.object, triangle: k.triangle, segment: k.segment as u32 }
            })
            .collect();
        let d = dir.as_dvec3();
        let mut hit_any = false;
        for (oi, o) in scene.objects.iter().enumerate() {
            let mesh = &o.mesh;
            for tri in 0..mesh.triangles().len() as u32 {
                for seg in 0..mesh.segments().max(1) {
                    let c = Candidate { object: oi as u32, triangle: tri, segment: seg };
                    let (lo, hi) = swept_box(mesh, tri, seg);
                    if ray_meets_box(DVec3::ZERO, d, lo.as_dvec3(), hi.as_dvec3(), 1e-12) {
                        tally.box_hits += 1;
                    }
                    if brute_hits(mesh, tri, seg, d) {
                        tally.true_hits += 1;
                        hit_any = true;
                        prop_assert!(front_only[oi] || set.contains(&c), "dir {} hits {:?} but it is no candidate", dir, c);
                    }
                }
            }
        }
        tally.rays += 1;
        tally.rays_hitting += hit_any as usize;
        tally.candidates += set.len();
    }
    Ok(())
}

fn check_seed(seed: u64) -> Result<Tally, TestCaseError> {
    let mut rng = Rng::new(seed);
    let scene = random_scene(&mut rng, 60);
    let accel = EmbreeAccel::new(&scene).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let mut dirs = eye_rays(&mut rng, &scene, 400);
    // Directions through the view window (the only ones the slabs answer; the
    // renderer takes every slab elsewhere), uniform, and aimed ones clipped to it.
    let w = accel.slabs().window();
    for _ in 0..200 {
        dirs.push(Vec3::new(w[0] + (w[2] - w[0]) * rng.f32(), w[1] + (w[3] - w[1]) * rng.f32(), -1.0));
    }
    let mut tally = Tally::default();
    check_rays(&scene, &accel, &dirs, &mut tally)?;
    // At least the 200 window directions are checked (whether any hits depends on
    // the scene; `candidates_seeded_scenes` checks that most do).
    prop_assert!(tally.rays >= 200, "vacuous case: {:?}", tally);
    Ok(tally)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(48), ..ProptestConfig::default() })]

    #[test]
    fn candidates_contain_every_brute_force_hit(seed in any::<u64>()) {
        check_seed(seed)?;
    }
}

/// Fixed seeds, so that a plain `cargo test` also covers known scenes, and the
/// totals are printed (`--nocapture`) for the record.
#[test]
fn candidates_seeded_scenes() {
    let mut total = Tally::default();
    for seed in 0..8u64 {
        let t = check_seed(seed).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        total.rays += t.rays;
        total.rays_hitting += t.rays_hitting;
        total.true_hits += t.true_hits;
        total.box_hits += t.box_hits;
        total.candidates += t.candidates;
    }
    eprintln!("candidates_seeded_scenes: {total:?}");
    assert!(total.rays >= 8 * 200 && total.rays_hitting * 4 >= total.rays, "{total:?}");
}

/// One triangle (static, then moving): Embree's BVH is a single leaf and skips the
/// box test; points on every corner and edge of every slab box (closed boxes) must
/// be returned, and points clearly outside every box must not.
#[test]
fn one_triangle_scenes_are_exact_at_their_box() {
    let mut rng = Rng::new(7);
    let tri = [Vec3::new(-0.5, -0.2, -3.0), Vec3::new(0.7, 0.1, -3.5), Vec3::new(0.1, 0.9, -2.5)];
    let moved = tri.map(|p| p + Vec3::new(1.5, -0.5, 0.25));
    for keys in [vec![tri.to_vec()], vec![tri.to_vec(), moved.to_vec()]] {
        let scene = scene_of(vec![object("one".into(), keys, vec![[0, 1, 2]], true)]);
        let accel = EmbreeAccel::new(&scene).unwrap();
        let slabs = accel.slabs();
        assert!(!slabs.is_empty());
        let mut out = Vec::new();
        for i in 0..slabs.len() as u32 {
            let b = slabs.box_of(i);
            for (x, y) in [(b[0], b[1]), (b[2], b[3]), (b[0], b[3]), (b[2], b[1]), (b[0], (b[1] + b[3]) / 2.0), ((b[0] + b[2]) / 2.0, b[3])] {
                out.clear();
                accel.slabs_in_rect([x, y, x, y], &mut out);
                assert!(out.contains(&i), "({x}, {y}) on the box {b:?} of slab {i}");
            }
        }
        let mut misses = 0;
        for _ in 0..2000 {
            let (x, y) = (rng.f32() * 4.0 - 2.0, rng.f32() * 4.0 - 2.0);
            out.clear();
            accel.slabs_in_rect([x, y, x, y], &mut out);
            let mut want = Vec::new();
            slabs.in_rect_linear([x, y, x, y], &mut want);
            out.sort_unstable();
            assert_eq!(out, want, "({x}, {y})");
            misses += want.is_empty() as usize;
        }
        assert!(misses > 500, "most random points miss a small triangle's slabs: {misses}");
    }
}

/// A denser scene (a few thousand primitives: a deep BVH) and only the box-level
/// property, which is cheap to check exhaustively.
#[test]
fn dense_scene_box_level() {
    let mut rng = Rng::new(99);
    let mut scene = random_scene(&mut rng, 800);
    scene.objects.push(random_scene(&mut rng, 800).objects.remove(0));
    let accel = EmbreeAccel::new(&scene).unwrap();
    let dirs = eye_rays(&mut rng, &scene, 300);
    let mut tally = Tally::default();
    check_rays(&scene, &accel, &dirs, &mut tally).unwrap();
    eprintln!("dense_scene_box_level: {} triangles, {tally:?}", scene.triangle_count());
    assert!(tally.box_hits > 300, "{tally:?}");
}
