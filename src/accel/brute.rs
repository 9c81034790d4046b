//! The brute-force reference accelerator: every (triangle, segment) is a candidate
//! and rays test every triangle exactly in `f64`. Quadratic cost; it exists to
//! validate the real backends (the Mitsuba pattern) and for tiny test scenes.

use super::{Accel, BuildStats, Candidate, Hit, Ray};
use crate::scene::{MotionMesh, Scene};
use glam::{DVec3, Vec3};

struct MeshRef {
    mesh: MotionMesh,
    casts_shadows: bool,
}

pub struct BruteForce {
    meshes: Vec<MeshRef>,
}

impl BruteForce {
    pub fn new(scene: &Scene) -> Self {
        BruteForce {
            meshes: scene
                .objects
                .iter()
                .map(|o| MeshRef { mesh: o.mesh.clone(), casts_shadows: o.casts_shadows })
                .collect(),
        }
    }

    fn closest(&self, ray: &Ray, shadow: bool) -> Option<Hit> {
        let origin = ray.origin.as_dvec3();
        let dir = ray.dir.as_dvec3();
        let mut best: Option<Hit> = None;
        let mut tmax = ray.tmax as f64;
        for (oi, m) in self.meshes.iter().enumerate() {
            if shadow && !m.casts_shadows {
                continue;
            }
            for ti in 0..m.mesh.triangles.len() as u32 {
                let tri = triangle_at_f64(&m.mesh, ti, ray.time as f64);
                if let Some((s, u, v)) = ray_triangle_f64(origin, dir, tri) {
                    if s > ray.tmin as f64 && s < tmax {
                        tmax = s;
                        best = Some(Hit { object: oi as u32, triangle: ti, distance: s as f32, u: u as f32, v: v as f32 });
                        if shadow {
                            return best;
                        }
                    }
                }
            }
        }
        best
    }
}

/// The motion segment of `segments` uniform ones that contains shutter time `t`
/// (clamped to `[0, 1]`; `t = 1` is in the last). 0 for a static mesh.
pub fn segment_of_time(segments: u32, t: f64) -> u32 {
    if segments == 0 {
        return 0;
    }
    let x = t.clamp(0.0, 1.0) * segments as f64;
    (x.floor() as u32).min(segments - 1)
}

/// The vertices of triangle `tri` of `mesh` at shutter time `t`, interpolated in
/// `f64` from the `f32` keys (the exact motion model).
pub fn triangle_at_f64(mesh: &MotionMesh, tri: u32, t: f64) -> [DVec3; 3] {
    let idx = mesh.triangles[tri as usize];
    if mesh.is_static() {
        return idx.map(|v| mesh.keys[0][v as usize].as_dvec3());
    }
    let x = t.clamp(0.0, 1.0) * mesh.segments() as f64;
    let k = segment_of_time(mesh.segments(), t) as usize;
    let u = x - k as f64;
    idx.map(|v| {
        let a = mesh.keys[k][v as usize].as_dvec3();
        let b = mesh.keys[k + 1][v as usize].as_dvec3();
        a + (b - a) * u
    })
}

/// The exact hit distance of the ray `origin + s dir` with triangle `tri` of `mesh`
/// at time `t` (`s > 0`), or `None`: the one predicate every backend's exact
/// occlusion uses, so their answers agree bit for bit.
pub fn exact_hit_at(mesh: &MotionMesh, tri: u32, origin: DVec3, dir: DVec3, t: f64) -> Option<f64> {
    ray_triangle_f64(origin, dir, triangle_at_f64(mesh, tri, t)).map(|h| h.0)
}

/// Exact (`f64`) ray–triangle test by signed volumes relative to the ray origin:
/// the ray `o + s d` crosses the triangle iff `d·(b×c)`, `d·(c×a)`, `d·(a×b)` are
/// nonzero with one sign; `s = a·(b×c) / d·n`. Returns `(s, u, v)` with `s > 0` and
/// the barycentrics `u`, `v` of vertices 1 and 2.
pub fn ray_triangle_f64(origin: DVec3, dir: DVec3, tri: [DVec3; 3]) -> Option<(f64, f64, f64)> {
    let [a, b, c] = tri.map(|p| p - origin);
    let e_bc = dir.dot(b.cross(c));
    let e_ca = dir.dot(c.cross(a));
    let e_ab = dir.dot(a.cross(b));
    let same = (e_bc > 0.0 && e_ca > 0.0 && e_ab > 0.0) || (e_bc < 0.0 && e_ca < 0.0 && e_ab < 0.0);
    if !same {
        return None;
    }
    let n = e_bc + e_ca + e_ab;
    let vol = a.dot(b.cross(c));
    let s = vol / n;
    if !(s > 0.0) || !s.is_finite() {
        return None;
    }
    Some((s, e_ca / n, e_ab / n))
}

impl Accel for BruteForce {
    fn candidates(&self, _origin: Vec3, _dir: Vec3, out: &mut Vec<Candidate>) {
        for (oi, m) in self.meshes.iter().enumerate() {
            let segs = m.mesh.segments().max(1);
            for ti in 0..m.mesh.triangles.len() as u32 {
                for s in 0..segs {
                    out.push(Candidate { object: oi as u32, triangle: ti, segment: s });
                }
            }
        }
    }

    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.closest(ray, false)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.closest(ray, true).is_some()
    }

    fn occluded_exact(&self, ray: &Ray) -> bool {
        self.closest(ray, true).is_some()
    }

    fn name(&self) -> &'static str {
        "brute"
    }

    fn build_stats(&self) -> BuildStats {
        BuildStats::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_triangle_hits_inside_and_misses_outside() {
        let tri = [DVec3::new(-1.0, -1.0, -2.0), DVec3::new(1.0, -1.0, -2.0), DVec3::new(0.0, 1.0, -2.0)];
        let hit = ray_triangle_f64(DVec3::ZERO, DVec3::new(0.0, 0.0, -1.0), tri).expect("hit");
        assert!((hit.0 - 2.0).abs() < 1e-12);
        // p = (1-u-v) a + u b + v c must be the hit point (0, 0, -2).
        let p = tri[0] * (1.0 - hit.1 - hit.2) + tri[1] * hit.1 + tri[2] * hit.2;
        assert!((p - DVec3::new(0.0, 0.0, -2.0)).length() < 1e-12);
        assert!(ray_triangle_f64(DVec3::ZERO, DVec3::new(0.0, 0.0, 1.0), tri).is_none(), "behind the eye");
        assert!(ray_triangle_f64(DVec3::ZERO, DVec3::new(2.0, 0.0, -1.0), tri).is_none(), "outside");
    }

    #[test]
    fn triangle_at_interpolates_segments() {
        let mesh = MotionMesh {
            keys: vec![
                vec![Vec3::ZERO, Vec3::X, Vec3::Y],
                vec![Vec3::Z, Vec3::X + Vec3::Z, Vec3::Y + Vec3::Z],
                vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            ],
            normals: None,
            rest: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            uvs: None,
            triangles: vec![[0, 1, 2]],
        };
        assert!((triangle_at_f64(&mesh, 0, 0.25)[0] - DVec3::new(0.0, 0.0, 0.5)).length() < 1e-12);
        assert!((triangle_at_f64(&mesh, 0, 0.5)[0] - DVec3::new(0.0, 0.0, 1.0)).length() < 1e-12);
        assert!((triangle_at_f64(&mesh, 0, 1.0)[0]).length() < 1e-12);
    }
}
