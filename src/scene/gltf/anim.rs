//! glTF animation samplers (glTF 2.0 §3.11 and Appendix C): keyframe times in
//! seconds, values of `width` components, and their interpolation at any time `τ`.
//!
//! * `STEP`: the value of the last key at or before `τ`.
//! * `LINEAR`: component-wise linear; rotations (unit quaternions) by spherical
//!   linear interpolation along the **shortest arc**: when the two keys' dot
//!   product is negative, the second key is negated first (`q` and `−q` are the
//!   same rotation, and exporters store either).
//! * `CUBICSPLINE`: the cubic Hermite spline of Appendix C, with the in-tangent,
//!   value and out-tangent stored per key and the tangents scaled by the key
//!   interval. Rotations take the same sign rule (negating a key negates its
//!   tangents too) and are normalised after interpolation.
//!
//! Before the first key the first value holds, after the last key the last value.
//! Pure math on `f64`: no document, no errors.

/// How values between keys are obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    Step,
    Linear,
    CubicSpline,
}

/// One animated property of one node: sorted keyframe times and their values.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Strictly increasing keyframe times, seconds.
    pub times: Vec<f64>,
    /// `times.len() × width` values (`× 3` for cubic splines: in-tangent, value,
    /// out-tangent per key).
    pub values: Vec<f64>,
    pub width: usize,
    pub interpolation: Interpolation,
    /// The values are unit quaternions `[x, y, z, w]`.
    pub rotation: bool,
}

impl Track {
    /// The value of key `k` (for cubic splines the spline vertex, not a tangent).
    fn value(&self, k: usize) -> &[f64] {
        let w = self.width;
        match self.interpolation {
            Interpolation::CubicSpline => &self.values[(3 * k + 1) * w..(3 * k + 2) * w],
            _ => &self.values[k * w..(k + 1) * w],
        }
    }

    fn in_tangent(&self, k: usize) -> &[f64] {
        &self.values[3 * k * self.width..(3 * k + 1) * self.width]
    }

    fn out_tangent(&self, k: usize) -> &[f64] {
        &self.values[(3 * k + 2) * self.width..(3 * k + 3) * self.width]
    }

    /// The first and last keyframe times.
    pub fn span(&self) -> (f64, f64) {
        (self.times[0], self.times[self.times.len() - 1])
    }

    /// The track's value at time `tau` (seconds), written to `out` (`width` values).
    pub fn sample(&self, tau: f64, out: &mut [f64]) {
        let n = self.times.len();
        let w = self.width;
        debug_assert_eq!(out.len(), w);
        // Before the first key (and at it), after the last key: hold. (A NaN `tau`
        // holds the first key too.)
        if n == 1 || tau.is_nan() || tau <= self.times[0] {
            out.copy_from_slice(self.value(0));
        } else if tau >= self.times[n - 1] {
            out.copy_from_slice(self.value(n - 1));
        } else {
            let k = self.times.partition_point(|&t| t <= tau) - 1;
            let (t0, t1) = (self.times[k], self.times[k + 1]);
            let u = (tau - t0) / (t1 - t0);
            match self.interpolation {
                Interpolation::Step => out.copy_from_slice(self.value(k)),
                Interpolation::Linear => {
                    let (a, b) = (self.value(k), self.value(k + 1));
                    if self.rotation {
                        let q = slerp(quat(a), quat(b), u);
                        out.copy_from_slice(&q);
                    } else if u == 0.0 {
                        out.copy_from_slice(a);
                    } else {
                        for i in 0..w {
                            out[i] = a[i] + (b[i] - a[i]) * u;
                        }
                    }
                }
                Interpolation::CubicSpline => {
                    let dt = t1 - t0;
                    let (u2, u3) = (u * u, u * u * u);
                    let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
                    let h10 = u3 - 2.0 * u2 + u;
                    let h01 = -2.0 * u3 + 3.0 * u2;
                    let h11 = u3 - u2;
                    let (v0, b0) = (self.value(k), self.out_tangent(k));
                    let (v1, a1) = (self.value(k + 1), self.in_tangent(k + 1));
                    // Shortest arc: the next key (and its tangent) on the same side.
                    let sign = if self.rotation && dot(v0, v1) < 0.0 { -1.0 } else { 1.0 };
                    for i in 0..w {
                        out[i] = h00 * v0[i] + h10 * dt * b0[i] + sign * (h01 * v1[i] + h11 * dt * a1[i]);
                    }
                }
            }
        }
        if self.rotation {
            normalize(out);
        }
    }
}

fn quat(v: &[f64]) -> [f64; 4] {
    [v[0], v[1], v[2], v[3]]
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Scales `v` to unit length (left alone when it is zero; the loader refuses zero
/// rotation keys, and a spline that passes through zero is an authoring error).
fn normalize(v: &mut [f64]) {
    let len = dot(v, v).sqrt();
    if len > 0.0 && len.is_finite() {
        for x in v {
            *x /= len;
        }
    }
}

/// Spherical linear interpolation of two rotations along the shortest arc; the
/// keys need not be exactly unit length (quantised rotations are not). Exactly
/// `a` (normalised) at `u = 0` and `±b` at `u = 1`.
pub fn slerp(mut a: [f64; 4], mut b: [f64; 4], u: f64) -> [f64; 4] {
    normalize(&mut a);
    normalize(&mut b);
    let mut d = dot(&a, &b);
    if d < 0.0 {
        b = b.map(|x| -x);
        d = -d;
    }
    if u == 0.0 {
        return a;
    }
    if u == 1.0 {
        return b;
    }
    let (wa, wb) = if d > 1.0 - 1e-12 {
        // (Nearly) the same rotation: linear, then normalised.
        (1.0 - u, u)
    } else {
        let theta = d.min(1.0).acos();
        let s = theta.sin();
        (((1.0 - u) * theta).sin() / s, (u * theta).sin() / s)
    };
    let mut q = [0.0; 4];
    for i in 0..4 {
        q[i] = wa * a[i] + wb * b[i];
    }
    normalize(&mut q);
    q
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DQuat, DVec3};

    fn track(times: &[f64], values: &[f64], width: usize, interpolation: Interpolation, rotation: bool) -> Track {
        Track { times: times.to_vec(), values: values.to_vec(), width, interpolation, rotation }
    }

    fn at(t: &Track, tau: f64) -> Vec<f64> {
        let mut out = vec![0.0; t.width];
        t.sample(tau, &mut out);
        out
    }

    #[test]
    fn step_and_linear_hold_outside() {
        let s = track(&[1.0, 2.0, 4.0], &[0.0, 10.0, 20.0], 1, Interpolation::Step, false);
        assert_eq!(at(&s, 0.0), [0.0]);
        assert_eq!(at(&s, 1.999), [0.0]);
        assert_eq!(at(&s, 2.0), [10.0]);
        assert_eq!(at(&s, 3.9), [10.0]);
        assert_eq!(at(&s, 9.0), [20.0]);
        let l = Track { interpolation: Interpolation::Linear, ..s };
        assert_eq!(at(&l, 1.5), [5.0]);
        assert_eq!(at(&l, 3.0), [15.0]);
        assert_eq!(at(&l, -1.0), [0.0]);
        assert_eq!(at(&l, 5.0), [20.0]);
        assert_eq!(at(&l, f64::NAN), [0.0]);
    }

    #[test]
    fn cubic_spline_is_the_hermite_curve() {
        // Keys 0 → 1 over [0, 2] with out-tangent 3 and in-tangent -1 (per second).
        let c = track(&[0.0, 2.0], &[9.0, 0.0, 3.0, -1.0, 1.0, 7.0], 1, Interpolation::CubicSpline, false);
        for i in 0..=8 {
            let tau = i as f64 * 0.25;
            let u = tau / 2.0;
            let want = (2.0 * u.powi(3) - 3.0 * u * u + 1.0) * 0.0
                + (u.powi(3) - 2.0 * u * u + u) * 2.0 * 3.0
                + (-2.0 * u.powi(3) + 3.0 * u * u) * 1.0
                - (u.powi(3) - u * u) * 2.0;
            assert!((at(&c, tau)[0] - want).abs() < 1e-12, "τ={tau}");
        }
        // Derivative at the start is the out-tangent: (p(h) - p(0)) / h → 3.
        let h = 1e-6;
        assert!(((at(&c, h)[0] - at(&c, 0.0)[0]) / h - 3.0).abs() < 1e-4);
        // Outside: the spline vertices, not the tangents.
        assert_eq!(at(&c, -1.0), [0.0]);
        assert_eq!(at(&c, 3.0), [1.0]);
    }

    #[test]
    fn slerp_takes_the_shortest_arc_whatever_the_sign() {
        let a = DQuat::from_axis_angle(DVec3::Y, 0.0);
        let b = DQuat::from_axis_angle(DVec3::Y, 100f64.to_radians());
        let flipped = -b;
        for q1 in [b, flipped] {
            let t = track(
                &[0.0, 1.0],
                &[a.x, a.y, a.z, a.w, q1.x, q1.y, q1.z, q1.w],
                4,
                Interpolation::Linear,
                true,
            );
            let v = at(&t, 0.5);
            let q = DQuat::from_xyzw(v[0], v[1], v[2], v[3]);
            let want = DQuat::from_axis_angle(DVec3::Y, 50f64.to_radians());
            assert!((q * DVec3::X - want * DVec3::X).length() < 1e-12, "{q}");
        }
    }

    #[test]
    fn slerp_constant_angular_speed() {
        let a = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.3);
        let b = DQuat::from_axis_angle(DVec3::new(-1.0, 0.5, 0.2).normalize(), 2.0);
        let total = a.angle_between(b);
        for i in 0..=10 {
            let u = i as f64 / 10.0;
            let q = slerp(a.to_array(), b.to_array(), u);
            let q = DQuat::from_array(q);
            assert!((a.angle_between(q) - u * total).abs() < 1e-9);
        }
    }
}
