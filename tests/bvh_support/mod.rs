//! Shared helpers of the BVH tests: scene construction, random scenes and rays,
//! the `f64` swept-box reference and the per-ray parity check against the brute
//! force.

#![allow(dead_code)]

use glam::{DVec3, Quat, Vec3};
use staa::accel::brute::BruteForce;
use staa::geometry::{ray_triangle_f64, triangle_at_f64};
use staa::accel::bvh::Bvh;
use staa::accel::{Accel, Candidate, Hit, Ray};
use staa::geometry::{MotionMesh, Shutter};
use staa::scene::{Albedo, Camera, Material, Object, Outputs, RenderSettings, Scene};
use std::collections::BTreeSet;
use std::path::PathBuf;

/// Property cases: `STAA_BVH_CASES` or `default`.
pub fn cases(default: u32) -> u32 {
    std::env::var("STAA_BVH_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

/// splitmix64: a tiny deterministic generator (tests only).
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    pub fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.f32()
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
    pub fn chance(&mut self, p: f32) -> bool {
        self.f32() < p
    }
    pub fn vec3(&mut self, a: f32, b: f32) -> Vec3 {
        Vec3::new(self.range(a, b), self.range(a, b), self.range(a, b))
    }
    pub fn unit(&mut self) -> Vec3 {
        loop {
            let v = self.vec3(-1.0, 1.0);
            let l = v.length();
            if l > 0.05 && l <= 1.0 {
                return v / l;
            }
        }
    }
}

pub fn object(name: &str, keys: Vec<Vec<Vec3>>, triangles: Vec<[u32; 3]>, casts_shadows: bool) -> Object {
    Object {
        name: name.into(),
        mesh: MotionMesh::new(keys, triangles).expect("a consistent test mesh").into(),
        material: Material { albedo: Albedo::Constant(Vec3::ONE), specular: None },
        casts_shadows,
    }
}

pub fn scene(objects: Vec<Object>) -> Scene {
    Scene {
        source: PathBuf::from("bvh-test.toml"),
        camera: Camera { fov_y: 1.0 },
        shutter: Shutter { open: 0.0, close: 1.0 },
        objects,
        lights: Vec::new(),
        background: Vec3::ZERO,
        settings: RenderSettings::default(),
        outputs: Outputs::default(),
        inputs: Vec::new(),
    }
}

/// How an object of a random scene moves.
#[derive(Debug, Clone, Copy)]
pub enum Motion {
    /// Random translation per key plus per-vertex jitter (a deforming soup).
    Jitter,
    /// A spin about an axis through the object's centre (up to a full turn).
    Spin,
}

/// A random triangle soup of `triangles` triangles with `segments` motion segments
/// (0: static). A fraction of the triangles are degenerate (repeated or collinear
/// vertices); vertices are shared between triangles.
pub fn random_object(
    rng: &mut Rng,
    name: &str,
    segments: u32,
    triangles: usize,
    motion: Motion,
    shadow: bool,
) -> Object {
    let centre = rng.vec3(-3.0, 3.0);
    let size = rng.range(0.05, 1.5);
    let nv = (triangles * 2).max(3);
    let mut base: Vec<Vec3> = (0..nv).map(|_| centre + rng.vec3(-1.0, 1.0) * size).collect();
    let mut tris = Vec::with_capacity(triangles);
    for _ in 0..triangles {
        let a = rng.below(nv) as u32;
        let mut b = rng.below(nv) as u32;
        let mut c = rng.below(nv) as u32;
        if rng.chance(0.05) {
            c = a; // zero area: repeated vertex
        } else if rng.chance(0.05) {
            // zero area: collinear (c on the segment ab at key 0)
            b = rng.below(nv) as u32;
            let (pa, pb) = (base[a as usize], base[b as usize]);
            base[c as usize] = pa + (pb - pa) * 0.5;
        }
        if a == b && b == c {
            c = (c + 1) % nv as u32;
        }
        tris.push([a, b, c]);
    }
    let keys = if segments == 0 {
        vec![base]
    } else {
        let axis = rng.unit();
        let turn = rng.range(0.0, std::f32::consts::TAU);
        let mut offset = Vec3::ZERO;
        let mut keys = Vec::with_capacity(segments as usize + 1);
        for k in 0..=segments {
            let key: Vec<Vec3> = match motion {
                Motion::Jitter => {
                    if k > 0 {
                        offset += rng.vec3(-0.5, 0.5) * size;
                    }
                    base.iter().map(|&p| p + offset + rng.vec3(-0.05, 0.05) * size).collect()
                }
                Motion::Spin => {
                    let q = Quat::from_axis_angle(axis, turn * k as f32 / segments as f32);
                    base.iter().map(|&p| centre + q * (p - centre)).collect()
                }
            };
            keys.push(key);
        }
        keys
    };
    object(name, keys, tris, shadow)
}

/// Axis-aligned bounds of every key of every object.
pub fn scene_bounds(scene: &Scene) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for o in &scene.objects {
        for k in o.mesh.keys() {
            for &p in k {
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
    }
    if lo.x > hi.x {
        (Vec3::splat(-1.0), Vec3::splat(1.0))
    } else {
        (lo, hi)
    }
}

/// The exact (unpadded) box of triangle `tri` swept over segment `seg`.
pub fn exact_box(mesh: &MotionMesh, tri: u32, seg: u32) -> (Vec3, Vec3) {
    let v = mesh.segment_vertices(tri, seg);
    let mut lo = v[0][0];
    let mut hi = v[0][0];
    for p in v.iter().flatten() {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    (lo, hi)
}

/// Whether the ray `o + s d`, `s > 0`, meets the closed box `[lo, hi]`, in `f64`
/// (the inputs are `f32`, so differences are exact; only the divisions round).
pub fn ray_meets_box(o: Vec3, d: Vec3, lo: Vec3, hi: Vec3) -> bool {
    let (o, d, lo, hi) = (o.as_dvec3(), d.as_dvec3(), lo.as_dvec3(), hi.as_dvec3());
    let mut t_near = 0.0f64;
    let mut t_far = f64::INFINITY;
    for i in 0..3 {
        if d[i] == 0.0 {
            if o[i] < lo[i] || o[i] > hi[i] {
                return false;
            }
            continue;
        }
        let a = (lo[i] - o[i]) / d[i];
        let b = (hi[i] - o[i]) / d[i];
        t_near = t_near.max(a.min(b));
        t_far = t_far.min(a.max(b));
    }
    t_near <= t_far
}

/// Every (object, triangle, segment) whose exact swept box the ray meets.
pub fn reference_box_candidates(scene: &Scene, o: Vec3, d: Vec3) -> BTreeSet<Candidate> {
    let mut out = BTreeSet::new();
    for (oi, obj) in scene.objects.iter().enumerate() {
        let m = &obj.mesh;
        for ti in 0..m.triangles().len() as u32 {
            for seg in 0..m.segments().max(1) {
                let (lo, hi) = exact_box(m, ti, seg);
                if ray_meets_box(o, d, lo, hi) {
                    out.insert(Candidate { object: oi as u32, triangle: ti, segment: seg });
                }
            }
        }
    }
    out
}

/// Every (object, triangle, segment) the exact test finds hit at one of `samples`
/// local parameters `u ∈ [0, 1]` of the segment (ends included).
pub fn reference_hit_candidates(scene: &Scene, o: Vec3, d: Vec3, samples: u32) -> BTreeSet<Candidate> {
    let (o64, d64) = (o.as_dvec3(), d.as_dvec3());
    let mut out = BTreeSet::new();
    for (oi, obj) in scene.objects.iter().enumerate() {
        let m = &obj.mesh;
        for ti in 0..m.triangles().len() as u32 {
            for seg in 0..m.segments().max(1) {
                let v = m.segment_vertices(ti, seg);
                let n = if m.is_static() { 1 } else { samples.max(2) };
                for j in 0..n {
                    let u = if n == 1 { 0.0 } else { j as f64 / (n - 1) as f64 };
                    let tri: [DVec3; 3] = v.map(|[a, b]| {
                        let (a, b) = (a.as_dvec3(), b.as_dvec3());
                        a + (b - a) * u
                    });
                    if ray_triangle_f64(o64, d64, tri).is_some() {
                        out.insert(Candidate { object: oi as u32, triangle: ti, segment: seg });
                        break;
                    }
                }
            }
        }
    }
    out
}

pub fn same_hit(a: &Option<Hit>, b: &Option<Hit>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => {
            a.object == b.object
                && a.triangle == b.triangle
                && a.distance.to_bits() == b.distance.to_bits()
                && a.u.to_bits() == b.u.to_bits()
                && a.v.to_bits() == b.v.to_bits()
        }
        _ => false,
    }
}

/// The analytic method's candidates of the eye ray of direction `d`: the
/// (object, triangle, segment) of every slab containing the ray's image-plane
/// point, sorted, each once (none for `d.z >= 0`).
pub fn candidates_of(accel: &dyn Accel, d: Vec3) -> Vec<Candidate> {
    if !(d.z < 0.0) {
        return Vec::new();
    }
    let (x, y) = (d.x / -d.z, d.y / -d.z);
    let mut ids = Vec::new();
    accel.slabs_in_rect([x, y, x, y], &mut ids);
    let set: BTreeSet<Candidate> = ids
        .iter()
        .map(|&i| {
            let k = accel.slabs().key_of(i);
            Candidate { object: k.object, triangle: k.triangle, segment: k.segment as u32 }
        })
        .collect();
    set.into_iter().collect()
}

/// Checks the analytic method's candidates for the eye ray of direction `d` (the
/// eye is the origin of render space; `_o` is ignored): the slabs the backend's
/// broad phase returns for the ray's image-plane point are exactly those of the
/// linear scan (so every backend gives the same set), none twice, and as
/// (object, triangle, segment) a superset of every triangle the exact test finds
/// hit at 9 times of a segment (objects that show only front faces aside: their
/// back faces are dropped by design). Directions that do not point into the view
/// window (`z ≥ 0`, or outside it: the renderer takes every slab there) check
/// nothing and return 0; otherwise the number of candidates.
pub fn check_candidates(accel: &dyn Accel, scene: &Scene, _o: Vec3, d: Vec3) -> Result<usize, String> {
    if !(d.z < 0.0) || !d.is_finite() {
        return Ok(0);
    }
    let (x, y) = (d.x / -d.z, d.y / -d.z);
    let w = accel.slabs().window();
    if !(x >= w[0] && x <= w[2] && y >= w[1] && y <= w[3]) {
        return Ok(0);
    }
    let mut got = Vec::new();
    accel.slabs_in_rect([x, y, x, y], &mut got);
    let mut sorted = got.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != got.len() {
        return Err(format!("duplicate slabs for direction {d:?}"));
    }
    let mut want = Vec::new();
    accel.slabs().in_rect_linear([x, y, x, y], &mut want);
    want.sort_unstable();
    if want != sorted {
        return Err(format!("broad phase {} slabs, linear scan {} for direction {d:?}", sorted.len(), want.len()));
    }
    let set: BTreeSet<Candidate> = sorted
        .iter()
        .map(|&i| {
            let k = accel.slabs().key_of(i);
            Candidate { object: k.object, triangle: k.triangle, segment: k.segment as u32 }
        })
        .collect();
    let front_only = staa::accel::slabs::front_faces_only(scene);
    for c in reference_hit_candidates(scene, Vec3::ZERO, d, 9) {
        if !front_only[c.object as usize] && !set.contains(&c) {
            return Err(format!("missing hit candidate {c:?} for direction {d:?}"));
        }
    }
    Ok(set.len())
}

/// Checks `intersect` and `occluded` of one ray against the brute force.
/// Returns whether the brute force found a hit.
pub fn check_ray(bvh: &dyn Accel, brute: &BruteForce, ray: &Ray) -> Result<bool, String> {
    let want = brute.intersect(ray);
    let got = bvh.intersect(ray);
    if !same_hit(&want, &got) {
        return Err(format!("intersect {ray:?}: bvh {got:?}, brute {want:?}"));
    }
    let (w, g) = (brute.occluded(ray), bvh.occluded(ray));
    if w != g {
        return Err(format!("occluded {ray:?}: bvh {g}, brute {w}"));
    }
    Ok(want.is_some())
}

/// A point of a random triangle of the scene at time `t` (for rays aimed at it).
pub fn point_on_scene(rng: &mut Rng, scene: &Scene, t: f32) -> Option<Vec3> {
    let objs: Vec<_> = scene.objects.iter().filter(|o| !o.mesh.triangles().is_empty()).collect();
    if objs.is_empty() {
        return None;
    }
    let o = objs[rng.below(objs.len())];
    let ti = rng.below(o.mesh.triangles().len()) as u32;
    let tri = triangle_at_f64(&o.mesh, ti, t as f64);
    let (mut a, mut b) = (rng.f32() as f64, rng.f32() as f64);
    if a + b > 1.0 {
        a = 1.0 - a;
        b = 1.0 - b;
    }
    let p = tri[0] * (1.0 - a - b) + tri[1] * a + tri[2] * b;
    Some(p.as_vec3())
}

/// Interesting shutter times for a scene: uniform ones, segment ends of every
/// object's `K` and their neighbouring floats, the shutter ends, times outside
/// `[0, 1]`, NaN.
pub fn random_time(rng: &mut Rng, scene: &Scene) -> f32 {
    match rng.below(10) {
        0 | 2 => {
            // A segment end, or the float just before or after it.
            let ks: Vec<u32> = scene.objects.iter().map(|o| o.mesh.segments()).filter(|&k| k > 0).collect();
            if ks.is_empty() {
                return rng.f32();
            }
            let k = ks[rng.below(ks.len())];
            let t = rng.below(k as usize + 1) as f32 / k as f32;
            match rng.below(3) {
                0 => t,
                1 => f32::from_bits(t.to_bits().saturating_sub(1)),
                _ => f32::from_bits(t.to_bits() + 1),
            }
        }
        1 => [0.0, 1.0, -0.25, 1.5, f32::NAN][rng.below(5)],
        _ => rng.f32(),
    }
}

/// A random ray for `scene`: from outside or inside, aimed at geometry or not,
/// sometimes axis-parallel (zero and negative-zero components), sometimes starting
/// on a vertex or inside a box.
pub fn random_ray(rng: &mut Rng, scene: &Scene) -> (Vec3, Vec3) {
    let (lo, hi) = scene_bounds(scene);
    let ext = (hi - lo).max(Vec3::splat(1e-3));
    let around = |rng: &mut Rng| lo - ext * 0.5 + Vec3::new(rng.f32(), rng.f32(), rng.f32()) * ext * 2.0;
    let vertex = |rng: &mut Rng| {
        let objs: Vec<_> = scene.objects.iter().filter(|o| !o.mesh.rest().is_empty()).collect();
        if objs.is_empty() {
            return Vec3::ZERO;
        }
        let o = objs[rng.below(objs.len())];
        let k = &o.mesh.keys()[rng.below(o.mesh.keys().len())];
        k[rng.below(k.len())]
    };
    match rng.below(8) {
        0 => (around(rng), rng.unit()),
        1 | 2 => {
            // Aimed at a point of a triangle at a random time.
            let o = around(rng);
            let t = rng.f32();
            match point_on_scene(rng, scene, t) {
                Some(p) if p != o => (o, p - o),
                _ => (o, rng.unit()),
            }
        }
        3 => {
            // From the eye.
            let t = rng.f32();
            match point_on_scene(rng, scene, t) {
                Some(p) if p != Vec3::ZERO => (Vec3::ZERO, p),
                _ => (Vec3::ZERO, rng.unit()),
            }
        }
        4 => {
            // Axis-parallel, origin sharing coordinates with a vertex (the ray runs
            // in the plane of box faces), signed zeros in the direction.
            let v = vertex(rng);
            let mut o = around(rng);
            let axis = rng.below(3);
            for i in 0..3 {
                if i != axis && rng.chance(0.7) {
                    o[i] = v[i];
                }
            }
            let mut d = Vec3::ZERO;
            for i in 0..3 {
                if rng.chance(0.5) {
                    d[i] = -0.0;
                }
            }
            d[axis] = if rng.chance(0.5) { 1.0 } else { -1.0 };
            if rng.chance(0.3) {
                let other = (axis + 1) % 3;
                d[other] = rng.range(-1.0, 1.0);
            }
            (o, d)
        }
        5 => {
            // Starting on a vertex.
            (vertex(rng), rng.unit())
        }
        6 => {
            // Starting inside the box of a triangle at some key.
            let t = rng.f32();
            match point_on_scene(rng, scene, t) {
                Some(p) => (p + rng.vec3(-1e-3, 1e-3), rng.unit()),
                None => (around(rng), rng.unit()),
            }
        }
        _ => {
            // Unnormalised direction of random length.
            (around(rng), rng.unit() * rng.range(0.01, 100.0))
        }
    }
}

/// `tmin`/`tmax` pairs: the open ray, shadow-ray style, a short segment.
pub fn random_extent(rng: &mut Rng) -> (f32, f32) {
    match rng.below(4) {
        0 | 1 => (0.0, f32::INFINITY),
        2 => (1e-4, rng.range(0.1, 5.0)),
        _ => (rng.range(0.0, 1.0), rng.range(1.0, 10.0)),
    }
}

/// Runs `rays` random rays through every check on `scene`.
pub fn check_scene(scene: &Scene, rng: &mut Rng, rays: usize) -> Result<Stats, String> {
    let bvh = Bvh::new(scene).map_err(|e| e.to_string())?;
    let brute = BruteForce::new(scene);
    let mut stats = Stats::default();
    for _ in 0..rays {
        let (o, d) = random_ray(rng, scene);
        stats.candidates += check_candidates(&bvh, scene, o, d)?;
        for _ in 0..4 {
            let (tmin, tmax) = random_extent(rng);
            let ray = Ray { origin: o, dir: d, tmin, tmax, time: random_time(rng, scene) };
            stats.hits += check_ray(&bvh, &brute, &ray)? as usize;
            stats.rays += 1;
        }
    }
    Ok(stats)
}

#[derive(Debug, Default, Clone, Copy)]
pub struct Stats {
    pub rays: usize,
    pub hits: usize,
    pub candidates: usize,
}
