//! [`MotionMesh`]: a triangle mesh in render space with uniform motion keys, and its
//! `f32` evaluators (what Embree interpolates; shading uses them).
//!
//! The fields are private and the constructor checks what every query relies on
//! (at least one key, every key and attribute of the same length, triangle indices
//! in range), so accelerators and the renderer index a mesh without re-validating
//! it. Meshes are shared, never copied: the scene holds each in an `Arc` and every
//! backend keeps a clone of that `Arc`.

use super::keys::{segment_at, SegmentIndex};
use glam::{Vec2, Vec3};
use std::fmt;

/// Why a [`MotionMesh`] could not be built: the parts do not fit together.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MeshError(pub String);

impl fmt::Display for MeshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for MeshError {}

impl From<MeshError> for crate::Error {
    /// A mesh the loader built inconsistently is a bug, not bad input.
    fn from(e: MeshError) -> Self {
        crate::Error::Internal(format!("inconsistent mesh: {e}"))
    }
}

/// A triangle mesh in render space with `keys().len()` uniform motion keys.
///
/// * one key: static in render space (no motion at all);
/// * `K + 1 >= 2` keys: key `k` holds the render-space positions at `t = k / K`; on
///   segment `k` (`t ∈ [k/K, (k+1)/K]`) vertex `v` moves linearly from `keys[k][v]`
///   to `keys[k+1][v]`.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionMesh {
    /// Render-space vertex positions per key; every key has the same length.
    keys: Vec<Vec<Vec3>>,
    /// Render-space shading normals per key (same shape as `keys`), when the mesh
    /// has smooth normals. Interpolated like positions, then normalised.
    normals: Option<Vec<Vec<Vec3>>>,
    /// Object-space ("reference pose") position of each vertex: what object-space
    /// textures such as the checker are evaluated on. Moves with the object.
    rest: Vec<Vec3>,
    /// Texture coordinates per vertex, when the mesh has them.
    uvs: Option<Vec<Vec2>>,
    /// Vertex indices, counter-clockwise seen from the front.
    triangles: Vec<[u32; 3]>,
}

impl MotionMesh {
    /// A mesh from its render-space keys and triangles; the rest pose is key 0,
    /// without normals or texture coordinates (add them with the `with_` methods).
    ///
    /// Errors: no key, keys of different lengths, a triangle indexing a vertex that
    /// does not exist.
    pub fn new(keys: Vec<Vec<Vec3>>, triangles: Vec<[u32; 3]>) -> Result<MotionMesh, MeshError> {
        let Some(first) = keys.first() else {
            return Err(MeshError("a mesh needs at least one motion key".into()));
        };
        let n = first.len();
        if let Some(k) = keys.iter().position(|k| k.len() != n) {
            return Err(MeshError(format!("motion key {k} has {} vertices, key 0 has {n}", keys[k].len())));
        }
        if n > u32::MAX as usize {
            return Err(MeshError(format!("{n} vertices: at most {} per mesh", u32::MAX)));
        }
        if let Some((t, idx)) = triangles.iter().enumerate().find(|(_, t)| t.iter().any(|&v| v as usize >= n)) {
            return Err(MeshError(format!("triangle {t} indexes vertex {idx:?}, but there are only {n} vertices")));
        }
        let rest = first.clone();
        Ok(MotionMesh { keys, normals: None, rest, uvs: None, triangles })
    }

    /// This mesh with shading normals per key (the same shape as the keys).
    pub fn with_normals(mut self, normals: Vec<Vec<Vec3>>) -> Result<MotionMesh, MeshError> {
        if normals.len() != self.keys.len() || normals.iter().any(|k| k.len() != self.vertex_count()) {
            return Err(MeshError(format!(
                "normals need {} keys of {} vertices",
                self.keys.len(),
                self.vertex_count()
            )));
        }
        self.normals = Some(normals);
        Ok(self)
    }

    /// This mesh with an object-space rest position per vertex.
    pub fn with_rest(mut self, rest: Vec<Vec3>) -> Result<MotionMesh, MeshError> {
        if rest.len() != self.vertex_count() {
            return Err(MeshError(format!("{} rest positions for {} vertices", rest.len(), self.vertex_count())));
        }
        self.rest = rest;
        Ok(self)
    }

    /// This mesh with texture coordinates per vertex.
    pub fn with_uvs(mut self, uvs: Vec<Vec2>) -> Result<MotionMesh, MeshError> {
        if uvs.len() != self.vertex_count() {
            return Err(MeshError(format!("{} texture coordinates for {} vertices", uvs.len(), self.vertex_count())));
        }
        self.uvs = Some(uvs);
        Ok(self)
    }

    /// Render-space positions per key (at least one key; all of one length).
    #[inline]
    pub fn keys(&self) -> &[Vec<Vec3>] {
        &self.keys
    }

    /// Render-space shading normals per key, when the mesh has them.
    #[inline]
    pub fn normals(&self) -> Option<&[Vec<Vec3>]> {
        self.normals.as_deref()
    }

    /// Object-space rest position per vertex.
    #[inline]
    pub fn rest(&self) -> &[Vec3] {
        &self.rest
    }

    /// Texture coordinates per vertex, when the mesh has them.
    #[inline]
    pub fn uvs(&self) -> Option<&[Vec2]> {
        self.uvs.as_deref()
    }

    /// Vertex indices per triangle (all in range).
    #[inline]
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Number of motion segments `K` (0 for a static mesh).
    #[inline]
    pub fn segments(&self) -> u32 {
        self.keys.len().saturating_sub(1) as u32
    }

    /// Whether the mesh does not move in render space during the shutter.
    #[inline]
    pub fn is_static(&self) -> bool {
        self.keys.len() <= 1
    }

    #[inline]
    pub fn vertex_count(&self) -> usize {
        self.keys[0].len()
    }

    #[inline]
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The segment containing time `t` and the local parameter `u ∈ [0, 1]` on it.
    /// For a static mesh: segment 0, `u = 0`.
    #[inline]
    pub fn segment_at(&self, t: f32) -> (SegmentIndex, f32) {
        segment_at(self.segments(), t)
    }

    /// Render-space position of vertex `v` at time `t` (`f32`, as Embree interpolates).
    #[inline]
    pub fn position_at(&self, v: u32, t: f32) -> Vec3 {
        if self.is_static() {
            return self.keys[0][v as usize];
        }
        let (k, u) = self.segment_at(t);
        let a = self.keys[k as usize][v as usize];
        let b = self.keys[k as usize + 1][v as usize];
        a + (b - a) * u
    }

    /// Vertex positions of triangle `tri` at time `t` (`f32`, as Embree interpolates).
    #[inline]
    pub fn triangle_at(&self, tri: u32, t: f32) -> [Vec3; 3] {
        self.triangles[tri as usize].map(|v| self.position_at(v, t))
    }

    /// The (unnormalised) shading normals of the vertices of triangle `tri` at time
    /// `t`, interpolated like the positions; `None` without normals.
    #[inline]
    pub fn triangle_normals_at(&self, tri: u32, t: f32) -> Option<[Vec3; 3]> {
        let normals = self.normals.as_ref()?;
        let idx = self.triangles[tri as usize];
        Some(if normals.len() <= 1 {
            idx.map(|v| normals[0][v as usize])
        } else {
            let (k, u) = self.segment_at(t);
            idx.map(|v| {
                let a = normals[k as usize][v as usize];
                let c = normals[k as usize + 1][v as usize];
                a + (c - a) * u
            })
        })
    }

    /// The three vertices of triangle `tri` at the start and end of segment `seg`
    /// (`[start, end]` per vertex). For a static mesh both are key 0.
    #[inline]
    pub fn segment_vertices(&self, tri: u32, seg: SegmentIndex) -> [[Vec3; 2]; 3] {
        let idx = self.triangles[tri as usize];
        let (k0, k1) = if self.is_static() { (0, 0) } else { (seg as usize, seg as usize + 1) };
        idx.map(|v| [self.keys[k0][v as usize], self.keys[k1][v as usize]])
    }

    /// Whether the mesh is a closed, consistently oriented 2-manifold at every
    /// key: after welding vertices that coincide at every key (copies made for
    /// texture seams), every directed edge `a → b` is matched by exactly one
    /// `b → a` and no edge is used more than twice. A mesh with a degenerate
    /// (repeated-vertex) triangle does not count. Such a mesh, seen from outside,
    /// shows only front faces.
    pub fn is_closed(&self) -> bool {
        let n = self.vertex_count();
        if self.triangles.is_empty() {
            return false;
        }
        // Weld: vertices with bit-identical positions at every key (each vertex's
        // bits at every key, one row of a flat table).
        let stride = 3 * self.keys.len();
        let mut bits = Vec::with_capacity(n * stride);
        for v in 0..n {
            bits.extend(self.keys.iter().flat_map(|k| k[v].to_array().map(f32::to_bits)));
        }
        let key_of = |v: usize| &bits[v * stride..(v + 1) * stride];
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_unstable_by(|&a, &b| key_of(a).cmp(key_of(b)).then(a.cmp(&b)));
        let mut weld = vec![0u32; n];
        let mut i = 0;
        while i < n {
            let k = key_of(order[i]);
            let mut j = i;
            while j < n && key_of(order[j]) == k {
                weld[order[j]] = order[i] as u32;
                j += 1;
            }
            i = j;
        }
        let mut edges: Vec<(u32, u32)> = Vec::with_capacity(self.triangles.len() * 3);
        for t in &self.triangles {
            let [a, b, c] = t.map(|v| weld[v as usize]);
            if a == b || b == c || c == a {
                return false;
            }
            edges.extend([(a, b), (b, c), (c, a)]);
        }
        let mut forward = edges.clone();
        forward.sort_unstable();
        if forward.windows(2).any(|w| w[0] == w[1]) {
            return false; // a directed edge used twice: inconsistent or non-manifold
        }
        let mut reverse: Vec<(u32, u32)> = edges.into_iter().map(|(a, b)| (b, a)).collect();
        reverse.sort_unstable();
        forward == reverse
    }

    /// The render-space bounding box of every key (the mesh stays inside it
    /// during the whole shutter, since vertices move linearly between keys).
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut it = self.keys.iter().flatten();
        let first = *it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p))))
    }

    /// Bytes held by the mesh's buffers (positions and normals at every key, rest
    /// positions, texture coordinates, triangles).
    pub fn memory_bytes(&self) -> u64 {
        let v3 = std::mem::size_of::<Vec3>();
        let keys: usize = self.keys.iter().map(|k| k.capacity() * v3).sum();
        let normals: usize = self.normals.iter().flatten().map(|k| k.capacity() * v3).sum();
        let uvs = self.uvs.as_ref().map_or(0, |u| u.capacity() * std::mem::size_of::<Vec2>());
        (keys + normals + self.rest.capacity() * v3 + uvs + self.triangles.capacity() * 12) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> Vec<Vec3> {
        vec![Vec3::ZERO, Vec3::X, Vec3::Y]
    }

    #[test]
    fn the_constructor_checks_shapes_and_indices() {
        assert!(MotionMesh::new(vec![], vec![]).is_err(), "no key");
        assert!(MotionMesh::new(vec![tri(), vec![Vec3::ZERO]], vec![[0, 1, 2]]).is_err(), "keys of different lengths");
        let e = MotionMesh::new(vec![tri()], vec![[0, 1, 3]]).unwrap_err();
        assert!(e.to_string().contains("triangle 0"), "{e}");
        let m = MotionMesh::new(vec![tri(), tri()], vec![[0, 1, 2]]).unwrap();
        assert_eq!(m.rest(), &tri()[..]);
        assert!(m.clone().with_normals(vec![tri()]).is_err(), "one normal key for two position keys");
        assert!(m.clone().with_normals(vec![tri(), tri()]).is_ok());
        assert!(m.clone().with_uvs(vec![Vec2::ZERO; 2]).is_err());
        assert!(m.clone().with_rest(vec![Vec3::ZERO; 4]).is_err());
        // An empty mesh (one key without vertices) is fine.
        let empty = MotionMesh::new(vec![vec![]], vec![]).unwrap();
        assert_eq!((empty.vertex_count(), empty.triangle_count(), empty.bounds()), (0, 0, None));
    }

    #[test]
    fn f32_evaluators_interpolate_the_keys() {
        let m = MotionMesh::new(vec![tri(), tri().iter().map(|p| *p + Vec3::Z * 2.0).collect()], vec![[0, 1, 2]])
            .unwrap()
            .with_normals(vec![vec![Vec3::Z; 3], vec![Vec3::X; 3]])
            .unwrap();
        assert_eq!(m.position_at(1, 0.25), Vec3::new(1.0, 0.0, 0.5));
        assert_eq!(m.triangle_at(0, 1.0)[2], Vec3::new(0.0, 1.0, 2.0));
        assert_eq!(m.triangle_normals_at(0, 0.5).unwrap()[0], Vec3::new(0.5, 0.0, 0.5));
        assert_eq!(m.segment_vertices(0, 0)[1], [Vec3::X, Vec3::new(1.0, 0.0, 2.0)]);
    }
}
