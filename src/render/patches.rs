//! Smooth patches of a mesh: the triangles joined across shared edges where the
//! surface does not crease. The visibility contrast (DESIGN.md §5) is taken per
//! object *and patch*, so that a sample whose object stays the same while the
//! visible face changes (a box turning a new side to the camera) still counts
//! as a visibility change: borrowing such a list for an extra shading position
//! would shade the wrong face at the wrong time.

use crate::geometry::MotionMesh;
use glam::Vec3;

/// Two faces sharing an edge belong to one patch when their normals are within
/// this angle (cos 30°).
const SMOOTH_COS: f32 = 0.866_025_4;

/// Per triangle, the index of its patch (patches numbered from 0 in order of
/// their first triangle). Vertices are identified by their first-key position,
/// so split vertices (seams, per-face normals) do not cut a smooth surface.
/// Edges shared by more than two triangles join them all when smooth. A pure
/// function of the mesh.
pub fn smooth_patches(mesh: &MotionMesh) -> Vec<u32> {
    let n = mesh.triangle_count();
    let key0 = &mesh.keys()[0];
    // Canonical vertex id: the first index with the same position bits.
    let mut by_pos: Vec<([u32; 3], u32)> = key0
        .iter()
        .enumerate()
        .map(|(i, p)| (p.to_array().map(f32::to_bits), i as u32))
        .collect();
    by_pos.sort_unstable();
    let mut canon = vec![0u32; key0.len()];
    for (k, &(bits, i)) in by_pos.iter().enumerate() {
        canon[i as usize] = if k > 0 && by_pos[k - 1].0 == bits {
            canon[by_pos[k - 1].1 as usize]
        } else {
            i
        };
    }
    let vertex = |v: u32| key0.get(v as usize).copied().unwrap_or(Vec3::ZERO);
    let normal: Vec<Vec3> = mesh
        .triangles()
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(vertex);
            (b - a).cross(c - a).normalize_or_zero()
        })
        .collect();
    let mut edges: Vec<(u32, u32, u32)> = Vec::with_capacity(3 * n);
    for (i, t) in mesh.triangles().iter().enumerate() {
        let c = t.map(|v| canon.get(v as usize).copied().unwrap_or(v));
        for (a, b) in [(c[0], c[1]), (c[1], c[2]), (c[2], c[0])] {
            if a != b {
                edges.push((a.min(b), a.max(b), i as u32));
            }
        }
    }
    edges.sort_unstable();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let mut start = 0;
    while start < edges.len() {
        let mut end = start + 1;
        while end < edges.len() && edges[end].0 == edges[start].0 && edges[end].1 == edges[start].1
        {
            end += 1;
        }
        for j in start..end {
            for k in j + 1..end {
                let (a, b) = (edges[j].2, edges[k].2);
                let (na, nb) = (normal[a as usize], normal[b as usize]);
                // A zero-area face takes its neighbour's patch.
                if na == Vec3::ZERO || nb == Vec3::ZERO || na.dot(nb) >= SMOOTH_COS {
                    union(&mut parent, a, b);
                }
            }
        }
        start = end;
    }
    let mut id = vec![u32::MAX; n];
    let mut next = 0u32;
    (0..n as u32)
        .map(|i| {
            let r = find(&mut parent, i) as usize;
            if id[r] == u32::MAX {
                id[r] = next;
                next += 1;
            }
            id[r]
        })
        .collect()
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let g = parent[parent[i as usize] as usize];
        parent[i as usize] = g;
        i = g;
    }
    i
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        // The smaller root wins: the numbering does not depend on the order of edges.
        let (lo, hi) = (ra.min(rb), ra.max(rb));
        parent[hi as usize] = lo;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::shapes;

    fn count(p: &[u32]) -> usize {
        let mut v = p.to_vec();
        v.sort_unstable();
        v.dedup();
        v.len()
    }

    fn motion(l: shapes::LocalMesh) -> MotionMesh {
        let p: Vec<Vec3> = l.positions.iter().map(|p| p.as_vec3()).collect();
        MotionMesh::new(vec![p], l.triangles).unwrap()
    }

    #[test]
    fn a_box_has_six_patches_a_sphere_and_a_quad_one() {
        for face_uvs in [false, true] {
            let b = motion(shapes::cuboid(
                glam::DVec3::splat(-1.0),
                glam::DVec3::splat(1.0),
                face_uvs,
            ));
            let p = smooth_patches(&b);
            assert_eq!(count(&p), 6, "face_uvs {face_uvs}");
            // Two triangles a face.
            for patch in 0..6 {
                assert_eq!(p.iter().filter(|&&q| q == patch).count(), 2);
            }
        }
        // The sphere's seam and poles (split vertices) do not cut it.
        assert_eq!(
            count(&smooth_patches(&motion(shapes::sphere(1.0, 24, 48)))),
            1
        );
        assert_eq!(count(&smooth_patches(&motion(shapes::quad(2.0, 2.0)))), 1);
    }

    #[test]
    fn a_fold_sharper_than_thirty_degrees_splits() {
        let mesh = |angle: f32| {
            let (s, c) = angle.sin_cos();
            MotionMesh::new(
                vec![vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(-c, 0.0, s)]],
                vec![[0, 2, 1], [0, 1, 3]],
            )
            .unwrap()
        };
        // Unfolded (the second face continues the first): one patch.
        assert_eq!(count(&smooth_patches(&mesh(0.0))), 1);
        assert_eq!(count(&smooth_patches(&mesh(0.3))), 1);
        assert_eq!(count(&smooth_patches(&mesh(0.7))), 2);
    }
}
