//! Pure numerics shared by the renderer: polynomials and robust real roots
//! ([`poly`]), exact expansion arithmetic for signs of determinant sums
//! ([`expansion`]), deterministic sampling ([`sampling`]) and reconstruction filters
//! ([`filter`]). Nothing here knows about scenes or accelerators.

pub mod expansion;
pub mod filter;
pub mod poly;
pub mod sampling;

use glam::DVec3;

/// `v / |v|`, or `None` for the zero vector (or a non-finite one). Where `|v|` is a
/// normal finite number this is exactly `v / v.length()`; where the squared length
/// overflows (components beyond ~1e154) or underflows, `v` is first scaled by its
/// largest component, so every finite non-zero vector has a direction.
pub fn unit_vector(v: DVec3) -> Option<DVec3> {
    let l = v.length();
    if l > 0.0 && l.is_finite() && l >= f64::MIN_POSITIVE.sqrt() {
        return Some(v / l);
    }
    let m = v.abs().max_element();
    if !(m > 0.0 && m.is_finite()) {
        return None;
    }
    let s = v / m;
    Some(s / s.length())
}

#[cfg(test)]
mod tests {
    use super::unit_vector;
    use glam::DVec3;

    #[test]
    fn every_finite_nonzero_vector_has_a_direction() {
        for v in [DVec3::new(1e308, 1e308, 0.0), DVec3::new(-1e300, 0.0, 1e300), DVec3::splat(1e-320), DVec3::new(5e-324, 0.0, 0.0)] {
            let u = unit_vector(v).unwrap();
            assert!((u.length() - 1.0).abs() < 1e-15, "{v}: {u}");
            assert!(u.dot(v.signum()) > 0.0, "{v}: {u}");
        }
        assert_eq!(unit_vector(DVec3::new(1e308, 1e308, 0.0)).unwrap(), DVec3::new(1.0, 1.0, 0.0).normalize());
        assert!(unit_vector(DVec3::ZERO).is_none());
        assert!(unit_vector(DVec3::new(f64::INFINITY, 0.0, 0.0)).is_none());
        // Ordinary vectors keep the bits of `v / |v|`.
        for v in [DVec3::new(0.0, 0.1, 1.0), DVec3::new(3.0, -4.0, 12.0), DVec3::splat(1e-100)] {
            assert_eq!(unit_vector(v).unwrap(), v / v.length());
        }
    }
}
