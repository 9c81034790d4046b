//! The closest point of a triangle to a point or a ray: where an extra shading
//! position that borrows a visible list meets the borrowed triangle (§5.3).

use glam::DVec3;

/// Intersects the ray `s · dir` with the plane of `tri` and, when the hit falls
/// outside the triangle, pulls it to the triangle's closest point. Returns the
/// point and its barycentrics (all `>= 0`, summing to 1), so the point always lies
/// on the triangle. A ray parallel to the plane (or a degenerate triangle) gets the
/// point of the triangle closest to the ray's nearest approach of its centroid.
pub fn pull_to_triangle(dir: DVec3, tri: [DVec3; 3]) -> (DVec3, [f64; 3]) {
    let [a, b, c] = tri;
    let n = (b - a).cross(c - a);
    let denom = n.dot(dir);
    let p = if denom.abs() > 1e-300 && n.dot(a) / denom > 0.0 {
        dir * (n.dot(a) / denom)
    } else {
        let centroid = (a + b + c) / 3.0;
        let dn = dir.normalize_or_zero();
        dn * centroid.dot(dn).max(0.0)
    };
    closest_point_on_triangle(p, a, b, c)
}

/// The point of triangle `abc` closest to `p` and its barycentrics (Ericson,
/// Real-Time Collision Detection §5.1.5). A degenerate (zero-area) triangle is
/// the union of its edges: the nearest point of the three segments.
pub fn closest_point_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let ab = b - a;
    let ac = c - a;
    let scale = ab.length_squared().max(ac.length_squared()).max((c - b).length_squared());
    if !(ab.cross(ac).length_squared() > 1e-24 * scale * scale) {
        return closest_on_edges(p, a, b, c);
    }
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [0.0, 1.0 - w, w]);
    }
    let sum = va + vb + vc;
    let v = vb / sum;
    let w = vc / sum;
    let bary = [1.0 - v - w, v, w];
    if bary.iter().all(|x| x.is_finite() && *x >= 0.0) {
        (a + ab * v + ac * w, bary)
    } else {
        closest_on_edges(p, a, b, c)
    }
}

/// The nearest point to `p` on the three edges of `abc`, with barycentrics.
fn closest_on_edges(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, [f64; 3]) {
    let on_segment = |x: DVec3, y: DVec3| {
        let e = y - x;
        let l = e.length_squared();
        let f = if l > 0.0 { ((p - x).dot(e) / l).clamp(0.0, 1.0) } else { 0.0 };
        (x + e * f, f)
    };
    let (pab, fab) = on_segment(a, b);
    let (pbc, fbc) = on_segment(b, c);
    let (pca, fca) = on_segment(c, a);
    let candidates = [
        (pab, [1.0 - fab, fab, 0.0]),
        (pbc, [0.0, 1.0 - fbc, fbc]),
        (pca, [fca, 0.0, 1.0 - fca]),
    ];
    let mut best = candidates[0];
    for cand in &candidates[1..] {
        if (cand.0 - p).length_squared() < (best.0 - p).length_squared() {
            best = *cand;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_point_is_on_the_triangle() {
        let a = DVec3::new(0.0, 0.0, -1.0);
        let b = DVec3::new(1.0, 0.0, -1.0);
        let c = DVec3::new(0.0, 1.0, -1.0);
        // Inside: the point itself.
        let (p, w) = closest_point_on_triangle(DVec3::new(0.25, 0.25, -1.0), a, b, c);
        assert!((p - DVec3::new(0.25, 0.25, -1.0)).length() < 1e-15);
        assert!((w[0] - 0.5).abs() < 1e-15);
        // Beyond edge bc: pulled onto it.
        let (p, w) = closest_point_on_triangle(DVec3::new(1.0, 1.0, -1.0), a, b, c);
        assert!((p - DVec3::new(0.5, 0.5, -1.0)).length() < 1e-15, "{p}");
        assert_eq!(w[0], 0.0);
        // Beyond a vertex.
        let (p, _) = closest_point_on_triangle(DVec3::new(-1.0, -1.0, -1.0), a, b, c);
        assert_eq!(p, a);
    }
}
