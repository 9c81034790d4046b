//! Shared helpers of the Embree integration tests (`tests/embree_*.rs`): a seeded
//! RNG (a pure function of its seed, no thread-local state) and random render-space
//! scenes of fast-moving triangle soups with the extreme cases mixed in.

#![allow(dead_code)]

use glam::{DVec3, Vec3};
use staa::geometry::{MotionMesh, Shutter};
use staa::scene::{Albedo, Camera, Material, Object, Outputs, RenderSettings, Scene};

/// Proptest case count: `STAA_PROPTEST_CASES`, else `default`.
pub fn cases(default: u32) -> u32 {
    std::env::var("STAA_PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

/// SplitMix64.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x5851_f42d_4c95_7f2d)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn f32(&mut self) -> f32 {
        self.f64() as f32
    }
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.f64() < p
    }
    pub fn in_box(&mut self, lo: Vec3, hi: Vec3) -> Vec3 {
        Vec3::new(self.range(lo.x, hi.x), self.range(lo.y, hi.y), self.range(lo.z, hi.z))
    }
    /// Uniform on the unit sphere.
    pub fn unit(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f32::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    }
}

pub fn scene_of(objects: Vec<Object>) -> Scene {
    Scene {
        source: "random.toml".into(),
        camera: Camera { fov_y: 1.0 },
        shutter: Shutter { open: 0.0, close: 1.0 },
        objects,
        lights: vec![],
        background: Vec3::ZERO,
        settings: RenderSettings::default(),
        outputs: Outputs::default(),
        inputs: Vec::new(),
    }
}

pub fn object(name: String, keys: Vec<Vec<Vec3>>, triangles: Vec<[u32; 3]>, casts_shadows: bool) -> Object {
    Object {
        name,
        mesh: MotionMesh::new(keys, triangles).expect("a consistent mesh").into(),
        material: Material { albedo: Albedo::Constant(Vec3::ONE), specular: None },
        casts_shadows,
    }
}

/// A random scene: 1–4 triangle soups, each static or with 1–5 motion segments,
/// triangles of size 0.05–1.5 moving 0.5–4 units per segment (fast relative to
/// their size) while deforming, around and behind the eye; plus, at random, a
/// degenerate triangle, a triangle sweeping over the eye and a large far object.
pub fn random_scene(rng: &mut Rng, triangles_per_object: usize) -> Scene {
    let objects = 1 + rng.below(4);
    let mut out = Vec::new();
    for o in 0..objects {
        let segments = if rng.chance(0.3) { 0 } else { 1 + rng.below(5) };
        let tris = 1 + rng.below(triangles_per_object);
        let far = rng.chance(0.15);
        let scale = if far { 30.0 } else { 1.0 };
        let offset = if far { Vec3::new(0.0, 0.0, -1500.0) } else { Vec3::ZERO };
        let mut keys: Vec<Vec<Vec3>> = vec![Vec::new(); segments + 1];
        for t in 0..tris {
            let size = rng.range(0.05, 1.5) * scale;
            let mut centre = offset + rng.in_box(Vec3::new(-6.0, -6.0, -12.0), Vec3::new(6.0, 6.0, 2.0)) * scale;
            if t == 0 && rng.chance(0.3) {
                centre = Vec3::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), rng.range(-0.3, 0.3));
            }
            let mut corners = [rng.unit() * size, rng.unit() * size, rng.unit() * size];
            if rng.chance(0.05) {
                corners[2] = corners[1]; // degenerate: two equal vertices
            }
            for (k, key) in keys.iter_mut().enumerate() {
                if k > 0 {
                    centre += rng.unit() * rng.range(0.5, 4.0) * scale;
                    for c in &mut corners {
                        *c += rng.unit() * size * 0.3;
                    }
                }
                key.extend(corners.iter().map(|&c| centre + c));
            }
        }
        let triangles = (0..tris as u32).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
        out.push(object(format!("soup{o}"), keys, triangles, rng.chance(0.8)));
    }
    scene_of(out)
}

/// Whether the ray `origin + s dir`, `s >= 0`, meets the closed box `[lo, hi]`,
/// computed in `f64` with each slab widened by `slack` (relative) — with `slack >=
/// 1e-12` never `false` when the ray truly meets the box.
pub fn ray_meets_box(origin: DVec3, dir: DVec3, lo: DVec3, hi: DVec3, slack: f64) -> bool {
    let mut near = 0.0f64;
    let mut far = f64::INFINITY;
    for a in 0..3 {
        if dir[a] == 0.0 {
            if origin[a] < lo[a] || origin[a] > hi[a] {
                return false;
            }
            continue;
        }
        let t0 = (lo[a] - origin[a]) / dir[a];
        let t1 = (hi[a] - origin[a]) / dir[a];
        let (t0, t1) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
        near = near.max(t0 - t0.abs() * slack);
        far = far.min(t1 + t1.abs() * slack);
    }
    near <= far
}

/// The exact (unpadded) box of triangle `tri` swept over segment `seg`.
pub fn swept_box(mesh: &MotionMesh, tri: u32, seg: u32) -> (Vec3, Vec3) {
    let v = mesh.segment_vertices(tri, seg);
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for p in v.iter().flatten() {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    (lo, hi)
}
