//! Built-in primitives (quad, box, sphere) as object-space triangle meshes.
//!
//! Conventions every mesh here (and every OBJ mesh, see [`super::obj`]) follows:
//!
//! * Triangles are counter-clockwise seen from the front / outside.
//! * Closed shapes are **watertight for the coverage solver**, which orients each edge
//!   by its vertex indices (lower index first): where a vertex has to be duplicated
//!   for texture coordinates (the sphere's seam and poles, the box with per-face uvs),
//!   the copies have bit-identical positions and the index order of any two positions
//!   is the same for all their copies, so both triangles of an edge evaluate the same
//!   edge polynomial.
//! * Quad and box are flat (no shading normals: the renderer uses the geometric
//!   normal); the sphere has smooth normals.
//!
//! Pure geometry in `f64`; no scene types.

use glam::{DVec3, Vec2};

/// A triangle mesh in object space.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LocalMesh {
    pub positions: Vec<DVec3>,
    /// Smooth shading normals per vertex (not necessarily unit length).
    pub normals: Option<Vec<DVec3>>,
    pub uvs: Option<Vec<Vec2>>,
    pub triangles: Vec<[u32; 3]>,
}

/// A rectangle in the `z = 0` plane, `x ∈ [-sx/2, sx/2]`, `y ∈ [-sy/2, sy/2]`, front
/// `+Z`, uvs `[0, 1]²` (`u` along `+X`, `v` along `+Y`). Two triangles sharing the
/// diagonal from the `(-,-)` to the `(+,+)` corner.
pub fn quad(sx: f64, sy: f64) -> LocalMesh {
    let (hx, hy) = (sx / 2.0, sy / 2.0);
    LocalMesh {
        positions: vec![
            DVec3::new(-hx, -hy, 0.0),
            DVec3::new(hx, -hy, 0.0),
            DVec3::new(hx, hy, 0.0),
            DVec3::new(-hx, hy, 0.0),
        ],
        normals: None,
        uvs: Some(vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)]),
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    }
}

/// The corner of the box `[min, max]` with index `c = x | y << 1 | z << 2`.
fn corner(min: DVec3, max: DVec3, c: u32) -> DVec3 {
    DVec3::new(
        if c & 1 != 0 { max.x } else { min.x },
        if c & 2 != 0 { max.y } else { min.y },
        if c & 4 != 0 { max.z } else { min.z },
    )
}

/// The six faces of a box: four corner indices each, counter-clockwise seen from
/// outside, with the face's `(u, v)` of each corner.
fn box_faces() -> [[(u32, Vec2); 4]; 6] {
    let mut faces = [[(0u32, Vec2::ZERO); 4]; 6];
    let mut f = 0;
    for axis in 0..3u32 {
        for positive in [false, true] {
            // (u, v) axes with u × v = ±e_axis pointing outwards.
            let (ua, va) = if positive { ((axis + 1) % 3, (axis + 2) % 3) } else { ((axis + 2) % 3, (axis + 1) % 3) };
            let base = if positive { 1 << axis } else { 0 };
            for (i, (u, v)) in [(0, 0), (1, 0), (1, 1), (0, 1)].into_iter().enumerate() {
                let c = base | (u << ua) | (v << va);
                faces[f][i] = (c, Vec2::new(u as f32, v as f32));
            }
            f += 1;
        }
    }
    faces
}

/// The axis-aligned box `[min, max]`.
///
/// Without `face_uvs`: 8 shared corners, 12 triangles, closed by index, no uvs.
/// With `face_uvs`: 24 vertices (4 per face, a `[0, 1]²` square each), stored in each
/// face in ascending corner order so that the index order of two corners is the same
/// on every face (watertight for the coverage solver).
pub fn cuboid(min: DVec3, max: DVec3, face_uvs: bool) -> LocalMesh {
    let faces = box_faces();
    if !face_uvs {
        let positions = (0..8).map(|c| corner(min, max, c)).collect();
        let triangles = faces.iter().flat_map(|f| [[f[0].0, f[1].0, f[2].0], [f[0].0, f[2].0, f[3].0]]).collect();
        return LocalMesh { positions, normals: None, uvs: None, triangles };
    }
    let mut positions = Vec::with_capacity(24);
    let mut uvs = Vec::with_capacity(24);
    let mut triangles = Vec::with_capacity(12);
    for f in faces {
        let mut sorted = f;
        sorted.sort_by_key(|&(c, _)| c);
        let base = positions.len() as u32;
        for &(c, uv) in &sorted {
            positions.push(corner(min, max, c));
            uvs.push(uv);
        }
        let id = |c: u32| base + sorted.iter().position(|&(s, _)| s == c).unwrap_or(0) as u32;
        let [a, b, c, d] = f.map(|(c, _)| id(c));
        triangles.push([a, b, c]);
        triangles.push([a, c, d]);
    }
    LocalMesh { positions, normals: None, uvs: Some(uvs), triangles }
}

/// A UV sphere of `radius` about the origin, `+Y` the pole axis: `rings >= 2`
/// latitude bands, `sectors >= 3` longitude bands, smooth normals, lat-long uvs
/// (`u = φ / 2π` with `φ = 0` at `+Z` increasing towards `+X`, `v = 1` at the `+Y`
/// pole). The seam column and the pole vertices are copies with bit-identical
/// positions (vertex `(i, j)` has index `i (sectors + 1) + j`).
pub fn sphere(radius: f64, rings: u32, sectors: u32) -> LocalMesh {
    let (rings, sectors) = (rings.max(2), sectors.max(3));
    let row = sectors + 1;
    let mut positions = Vec::with_capacity(((rings + 1) * row) as usize);
    let mut uvs = Vec::with_capacity(positions.capacity());
    for i in 0..=rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        let (st, ct) = theta.sin_cos();
        let first = positions.len();
        for j in 0..=sectors {
            let p = if i == 0 {
                DVec3::new(0.0, radius, 0.0)
            } else if i == rings {
                DVec3::new(0.0, -radius, 0.0)
            } else if j == sectors {
                positions[first]
            } else {
                let phi = 2.0 * std::f64::consts::PI * j as f64 / sectors as f64;
                let (sp, cp) = phi.sin_cos();
                DVec3::new(radius * st * sp, radius * ct, radius * st * cp)
            };
            positions.push(p);
            uvs.push(Vec2::new(j as f32 / sectors as f32, 1.0 - i as f32 / rings as f32));
        }
    }
    let normals = positions.iter().map(|p| *p / radius).collect();
    let id = |i: u32, j: u32| i * row + j;
    let mut triangles = Vec::with_capacity((2 * rings * sectors) as usize);
    for i in 0..rings {
        for j in 0..sectors {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if i + 1 < rings {
                triangles.push([a, b, c]);
            }
            if i > 0 {
                triangles.push([a, c, d]);
            }
        }
    }
    LocalMesh { positions, normals: Some(normals), uvs: Some(uvs), triangles }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::collections::HashMap;

    fn key(p: DVec3) -> [u64; 3] {
        [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
    }

    /// Checks that `m` is a closed, consistently wound surface: every directed edge
    /// (by position) appears once and its reverse once; that the index order of the
    /// two ends of each edge agrees between its two triangles; and returns the signed
    /// volume (positive: counter-clockwise seen from outside).
    pub(crate) fn check_closed(m: &LocalMesh) -> f64 {
        let mut directed: HashMap<([u64; 3], [u64; 3]), (u32, u32)> = HashMap::new();
        let mut volume = 0.0;
        for t in &m.triangles {
            let p = t.map(|i| m.positions[i as usize]);
            volume += p[0].dot(p[1].cross(p[2])) / 6.0;
            for e in 0..3 {
                let (i, j) = (t[e], t[(e + 1) % 3]);
                let k = (key(m.positions[i as usize]), key(m.positions[j as usize]));
                assert!(directed.insert(k, (i, j)).is_none(), "directed edge {i}->{j} used twice");
            }
        }
        for (&(a, b), &(i, j)) in &directed {
            let &(k, l) = directed.get(&(b, a)).unwrap_or_else(|| panic!("edge {i}->{j} has no twin: not closed"));
            // Edge a->b has ids (i, j); its twin b->a has ids (k, l): the canonical
            // direction (lower id first) must be the same geometric direction.
            assert_eq!(i < j, l < k, "edge {i}->{j} and twin {k}->{l} orient differently");
        }
        volume
    }

    fn area_normal(m: &LocalMesh, t: usize) -> DVec3 {
        let p = m.triangles[t].map(|i| m.positions[i as usize]);
        (p[1] - p[0]).cross(p[2] - p[0])
    }

    fn motion_mesh_of(l: &LocalMesh, moving: bool) -> crate::geometry::MotionMesh {
        use glam::Vec3;
        let k0: Vec<Vec3> = l.positions.iter().map(|p| p.as_vec3() + Vec3::new(0.0, 0.0, -5.0)).collect();
        let keys = if moving { vec![k0.clone(), k0.iter().map(|p| *p + Vec3::X).collect()] } else { vec![k0] };
        crate::geometry::MotionMesh::new(keys, l.triangles.clone()).unwrap()
    }

    /// `MotionMesh::is_closed` (what the back-face skip relies on) recognises the
    /// closed shapes, also when uv seams duplicate vertices.
    #[test]
    fn closed_shapes_are_closed_motion_meshes() {
        let bx = cuboid(DVec3::splat(-1.0), DVec3::splat(1.0), false);
        assert!(motion_mesh_of(&bx, false).is_closed());
        assert!(motion_mesh_of(&bx, true).is_closed());
        // Per-face uvs duplicate the corners: welding still sees a closed box.
        assert!(motion_mesh_of(&cuboid(DVec3::splat(-1.0), DVec3::splat(1.0), true), true).is_closed());
        // The sphere duplicates its seam and poles for uvs.
        assert!(motion_mesh_of(&sphere(1.0, 12, 24), true).is_closed());
        assert!(!motion_mesh_of(&quad(2.0, 2.0), false).is_closed(), "a quad has a boundary");
        // A box missing a face, and one with a flipped face, are not closed.
        let mut open = bx.clone();
        open.triangles.truncate(10);
        assert!(!motion_mesh_of(&open, false).is_closed());
        let mut flipped = bx.clone();
        flipped.triangles[0].swap(1, 2);
        assert!(!motion_mesh_of(&flipped, false).is_closed());
    }

    #[test]
    fn quad_faces_plus_z_and_shares_the_diagonal() {
        let q = quad(2.0, 4.0);
        assert_eq!(q.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        for t in 0..2 {
            let n = area_normal(&q, t);
            assert!(n.z > 0.0 && n.x == 0.0 && n.y == 0.0);
        }
        let (lo, hi) = q.positions.iter().fold((DVec3::MAX, DVec3::MIN), |(l, h), p| (l.min(*p), h.max(*p)));
        assert_eq!(lo, DVec3::new(-1.0, -2.0, 0.0));
        assert_eq!(hi, DVec3::new(1.0, 2.0, 0.0));
        // uv follows position.
        for (p, uv) in q.positions.iter().zip(q.uvs.as_ref().unwrap()) {
            assert_eq!(uv.x as f64, (p.x + 1.0) / 2.0);
            assert_eq!(uv.y as f64, (p.y + 2.0) / 4.0);
        }
    }

    #[test]
    fn box_is_closed_and_outward() {
        let (min, max) = (DVec3::new(0.0, -1.25, -0.05), DVec3::new(1.5, 1.25, 0.05));
        for face_uvs in [false, true] {
            let b = cuboid(min, max, face_uvs);
            assert_eq!(b.triangles.len(), 12);
            assert_eq!(b.positions.len(), if face_uvs { 24 } else { 8 });
            let v = check_closed(&b);
            assert!((v - 1.5 * 2.5 * 0.1).abs() < 1e-12, "volume {v}");
            // Each triangle's normal points away from the centre.
            let c = (min + max) / 2.0;
            for t in 0..12 {
                let p = b.triangles[t].map(|i| b.positions[i as usize]);
                let centroid = (p[0] + p[1] + p[2]) / 3.0;
                assert!(area_normal(&b, t).dot(centroid - c) > 0.0);
            }
        }
        // Shared corners: closed by index too (each undirected index edge twice).
        let b = cuboid(min, max, false);
        let mut count: HashMap<(u32, u32), i32> = HashMap::new();
        for t in &b.triangles {
            for e in 0..3 {
                let (i, j) = (t[e], t[(e + 1) % 3]);
                *count.entry((i.min(j), i.max(j))).or_default() += if i < j { 1 } else { -1 };
            }
        }
        assert!(count.values().all(|&c| c == 0));
        // Face uvs cover each face's unit square.
        let bu = cuboid(min, max, true);
        let uvs = bu.uvs.unwrap();
        for f in 0..6 {
            let mut s: Vec<_> = uvs[f * 4..f * 4 + 4].iter().map(|v| (v.x as i32, v.y as i32)).collect();
            s.sort();
            assert_eq!(s, vec![(0, 0), (0, 1), (1, 0), (1, 1)]);
        }
    }

    #[test]
    fn sphere_is_closed_outward_and_smooth() {
        for (rings, sectors) in [(2, 3), (3, 4), (16, 32), (7, 5)] {
            let s = sphere(1.5, rings, sectors);
            assert_eq!(s.triangles.len() as u32, 2 * sectors * (rings - 1));
            let v = check_closed(&s);
            assert!(v > 0.0, "inward winding");
            for (p, n) in s.positions.iter().zip(s.normals.as_ref().unwrap()) {
                assert!((p.length() - 1.5).abs() < 1e-12);
                assert!((*n - *p / 1.5).length() < 1e-15);
            }
            for t in 0..s.triangles.len() {
                let p = s.triangles[t].map(|i| s.positions[i as usize]);
                assert!(area_normal(&s, t).dot(p[0] + p[1] + p[2]) > 0.0, "triangle {t} faces inwards");
            }
        }
        // Volume converges to 4/3 π r³.
        let v = check_closed(&sphere(1.0, 64, 128));
        assert!((v - 4.0 / 3.0 * std::f64::consts::PI).abs() < 0.01);
    }
}
