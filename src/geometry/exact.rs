//! The exact (`f64`) motion model and the one exact ray–triangle predicate every
//! backend's exact occlusion uses, so that their answers agree bit for bit.
//!
//! Vertices are interpolated in `f64` from the `f32` keys; the predicate decides by
//! signed volumes relative to the ray origin (the same sign rule as the coverage
//! solver of DESIGN.md §2, at one time).

use super::keys::segment_of_time;
use super::mesh::MotionMesh;
use glam::DVec3;

/// The vertices of triangle `tri` of `mesh` at shutter time `t`, interpolated in
/// `f64` from the `f32` keys (the exact motion model).
#[inline]
pub fn triangle_at_f64(mesh: &MotionMesh, tri: u32, t: f64) -> [DVec3; 3] {
    let idx = mesh.triangles()[tri as usize];
    let keys = mesh.keys();
    if mesh.is_static() {
        return idx.map(|v| keys[0][v as usize].as_dvec3());
    }
    let x = t.clamp(0.0, 1.0) * mesh.segments() as f64;
    let k = segment_of_time(mesh.segments(), t) as usize;
    let u = x - k as f64;
    idx.map(|v| {
        let a = keys[k][v as usize].as_dvec3();
        let b = keys[k + 1][v as usize].as_dvec3();
        a + (b - a) * u
    })
}

/// The exact hit distance of the ray `origin + s dir` with triangle `tri` of `mesh`
/// at time `t` (`s > 0`), or `None`: the one predicate every backend's exact
/// occlusion uses, so their answers agree bit for bit.
#[inline]
pub fn exact_hit_at(mesh: &MotionMesh, tri: u32, origin: DVec3, dir: DVec3, t: f64) -> Option<f64> {
    ray_triangle_f64(origin, dir, triangle_at_f64(mesh, tri, t)).map(|h| h.0)
}

/// Exact (`f64`) ray–triangle test by signed volumes relative to the ray origin:
/// the ray `o + s d` crosses the triangle iff `d·(b×c)`, `d·(c×a)`, `d·(a×b)` are
/// nonzero with one sign; `s = a·(b×c) / d·n`. Returns `(s, u, v)` with `s > 0` and
/// the barycentrics `u`, `v` of vertices 1 and 2.
#[inline]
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

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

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
        let k = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
        let up: Vec<Vec3> = k.iter().map(|p| *p + Vec3::Z).collect();
        let mesh = MotionMesh::new(vec![k.clone(), up, k], vec![[0, 1, 2]]).unwrap();
        assert!((triangle_at_f64(&mesh, 0, 0.25)[0] - DVec3::new(0.0, 0.0, 0.5)).length() < 1e-12);
        assert!((triangle_at_f64(&mesh, 0, 0.5)[0] - DVec3::new(0.0, 0.0, 1.0)).length() < 1e-12);
        assert!((triangle_at_f64(&mesh, 0, 1.0)[0]).length() < 1e-12);
        let hit = exact_hit_at(&mesh, 0, DVec3::new(0.2, 0.2, 5.0), -DVec3::Z, 0.5).expect("hit at t = 0.5");
        assert!((hit - 4.0).abs() < 1e-12);
    }
}
