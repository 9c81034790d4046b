//! Motion in scene time: keys at scene times (frames) with linear interpolation
//! between them — one generic [`Track`] for object transforms, camera frames and light
//! states (DESIGN.md §1).
//!
//! Between keys every component is linear in scene time; a rotation whose two keys
//! share an axis interpolates its angle (so spins beyond 180° work), otherwise the
//! quaternions are slerped. Outside the keys the first/last key holds. What a key
//! interpolates to is the [`Keyframe`] trait's business: a transform key gives the
//! composed `world_from_object`, a camera key the interpolated frame.
//!
//! Pure math on `f64` glam types; no scene types, no errors beyond `String` reasons.

use glam::{DAffine3, DMat3, DQuat, DVec3};

/// Linear interpolation of `a` and `b`; exactly `a` at `u = 0` and `b` at `u = 1`.
pub fn lerp(a: f64, b: f64, u: f64) -> f64 {
    if u == 0.0 {
        a
    } else if u == 1.0 {
        b
    } else {
        a + (b - a) * u
    }
}

/// [`lerp`] per component.
pub fn lerp3(a: DVec3, b: DVec3, u: f64) -> DVec3 {
    DVec3::new(lerp(a.x, b.x, u), lerp(a.y, b.y, u), lerp(a.z, b.z, u))
}

/// Element-wise interpolation of two affine maps (exact at the ends).
pub fn lerp_affine(a: &DAffine3, b: &DAffine3, u: f64) -> DAffine3 {
    if u == 0.0 {
        return *a;
    }
    if u == 1.0 {
        return *b;
    }
    DAffine3 {
        matrix3: DMat3::from_cols(
            lerp3(a.matrix3.x_axis, b.matrix3.x_axis, u),
            lerp3(a.matrix3.y_axis, b.matrix3.y_axis, u),
            lerp3(a.matrix3.z_axis, b.matrix3.z_axis, u),
        ),
        translation: lerp3(a.translation, b.translation, u),
    }
}

/// The matrix that maps normals under the linear map `m`: the cofactor matrix with the
/// sign of the determinant, i.e. the direction of the inverse transpose, defined even
/// when `m` is singular (a zero scale).
pub fn normal_matrix(m: &DMat3) -> DMat3 {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    let cof = DMat3::from_cols(b.cross(c), c.cross(a), a.cross(b));
    if m.determinant() < 0.0 {
        -cof
    } else {
        cof
    }
}

/// The segment of sorted key `times` containing scene time `s`: `(i, u)` with the
/// value `lerp(key[i], key[i + 1], u)`, or `(i, 0)` when `s` is at or outside an end.
pub fn locate(times: &[f64], s: f64) -> (usize, f64) {
    let n = times.len();
    // (A NaN `s` also returns here, so the search below always finds a key.)
    if n <= 1 || s.is_nan() || s <= times[0] {
        return (0, 0.0);
    }
    if s >= times[n - 1] {
        return (n - 1, 0.0);
    }
    // First key after s (exists since s < last).
    let hi = times.partition_point(|&t| t <= s);
    let lo = hi - 1;
    let u = (s - times[lo]) / (times[hi] - times[lo]);
    (lo, u)
}

/// A key of a [`Track`]: what it is worth on its own, and between two keys.
pub trait Keyframe {
    /// What the track evaluates to (a key itself, or what it describes).
    type Value;
    /// The value at this key.
    fn value(&self) -> Self::Value;
    /// The value a fraction `u ∈ (0, 1)` of the way from `a` to `b`.
    fn lerp(a: &Self, b: &Self, u: f64) -> Self::Value;
}

/// Keys at strictly increasing scene times; constant before the first and after
/// the last.
#[derive(Debug, Clone, PartialEq)]
pub struct Track<K> {
    times: Vec<f64>,
    keys: Vec<K>,
}

impl<K: Keyframe> Track<K> {
    /// One key, at all times.
    pub fn constant(key: K) -> Self {
        Track { times: vec![0.0], keys: vec![key] }
    }

    /// Keys at `times`, which the caller has checked to increase strictly; `None`
    /// when there are no keys or the lengths differ.
    pub fn new(times: Vec<f64>, keys: Vec<K>) -> Option<Self> {
        (!keys.is_empty() && times.len() == keys.len()).then_some(Track { times, keys })
    }

    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// The key segment containing scene time `s` (see [`locate`]).
    pub fn locate(&self, s: f64) -> (usize, f64) {
        locate(&self.times, s)
    }

    /// The value at scene time `s`.
    pub fn at(&self, s: f64) -> K::Value {
        let (i, u) = self.locate(s);
        if u == 0.0 {
            self.keys[i].value()
        } else {
            K::lerp(&self.keys[i], &self.keys[i + 1], u)
        }
    }
}

/// A rotation by `angle` radians about a unit `axis` (the angle is kept, not
/// reduced, so that interpolating it spins as far as asked).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisAngle {
    pub axis: DVec3,
    pub angle: f64,
}

impl AxisAngle {
    pub const IDENTITY: AxisAngle = AxisAngle { axis: DVec3::Y, angle: 0.0 };

    pub fn quat(&self) -> DQuat {
        DQuat::from_axis_angle(self.axis, self.angle)
    }
}

/// Interpolates two rotation keys: by angle about the common axis when the axes agree
/// (or are opposite, or one rotation is the identity), else by slerp.
pub fn interpolate_rotation(a: AxisAngle, b: AxisAngle, u: f64) -> DQuat {
    const SAME: f64 = 1.0 - 1e-12;
    if a.angle == 0.0 {
        return DQuat::from_axis_angle(b.axis, lerp(0.0, b.angle, u));
    }
    if b.angle == 0.0 {
        return DQuat::from_axis_angle(a.axis, lerp(a.angle, 0.0, u));
    }
    let d = a.axis.dot(b.axis);
    if d >= SAME {
        DQuat::from_axis_angle(a.axis, lerp(a.angle, b.angle, u))
    } else if d <= -SAME {
        DQuat::from_axis_angle(a.axis, lerp(a.angle, -b.angle, u))
    } else {
        a.quat().slerp(b.quat(), u)
    }
}

/// The transform of an object at one key: `world = translate + R · (scale ⊙ local)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransformKey {
    pub translate: DVec3,
    pub rotate: AxisAngle,
    pub scale: DVec3,
}

impl TransformKey {
    pub const IDENTITY: TransformKey =
        TransformKey { translate: DVec3::ZERO, rotate: AxisAngle::IDENTITY, scale: DVec3::ONE };

    pub fn world_from_object(&self) -> DAffine3 {
        compose(self.translate, self.rotate.quat(), self.scale)
    }
}

fn compose(translate: DVec3, rotation: DQuat, scale: DVec3) -> DAffine3 {
    DAffine3 { matrix3: DMat3::from_quat(rotation) * DMat3::from_diagonal(scale), translation: translate }
}

/// A transform track evaluates to `world_from_object`.
impl Keyframe for TransformKey {
    type Value = DAffine3;
    fn value(&self) -> DAffine3 {
        self.world_from_object()
    }
    fn lerp(a: &Self, b: &Self, u: f64) -> DAffine3 {
        compose(lerp3(a.translate, b.translate, u), interpolate_rotation(a.rotate, b.rotate, u), lerp3(a.scale, b.scale, u))
    }
}

/// A camera at one key, in world space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraKey {
    pub position: DVec3,
    pub look_at: DVec3,
    pub up: DVec3,
}

impl CameraKey {
    /// `camera_from_world`: eye at the origin, looking down `-Z`, `+Y` up, `+X` right.
    pub fn camera_from_world(&self) -> Result<DAffine3, String> {
        if self.look_at == self.position {
            return Err("`look_at` equals `position`: the camera looks nowhere".into());
        }
        // The difference of two finite points overflows only beyond ~1e308: halve
        // both then (the direction is the same).
        let d = self.look_at - self.position;
        let d = if d.is_finite() { d } else { self.look_at * 0.5 - self.position * 0.5 };
        let forward = crate::math::unit_vector(d).ok_or("`look_at` equals `position`: the camera looks nowhere")?;
        let up = crate::math::unit_vector(self.up).ok_or("`up` is the zero vector")?;
        let right = forward.cross(up);
        let rl = right.length();
        if rl < 1e-9 {
            return Err("`up` is parallel to the viewing direction".into());
        }
        let right = right / rl;
        let true_up = right.cross(forward);
        let world_from_camera =
            DAffine3 { matrix3: DMat3::from_cols(right, true_up, -forward), translation: self.position };
        Ok(world_from_camera.inverse())
    }
}

/// A camera track evaluates to the camera frame, every component linear between keys.
impl Keyframe for CameraKey {
    type Value = CameraKey;
    fn value(&self) -> CameraKey {
        *self
    }
    fn lerp(a: &Self, b: &Self, u: f64) -> CameraKey {
        CameraKey {
            position: lerp3(a.position, b.position, u),
            look_at: lerp3(a.look_at, b.look_at, u),
            up: lerp3(a.up, b.up, u),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: DVec3, b: DVec3, eps: f64) -> bool {
        (a - b).abs().max_element() <= eps
    }

    #[test]
    fn locate_holds_outside_and_interpolates_inside() {
        let t = [0.0, 1.0, 3.0];
        assert_eq!(locate(&t, -5.0), (0, 0.0));
        assert_eq!(locate(&t, 0.0), (0, 0.0));
        assert_eq!(locate(&t, 0.5), (0, 0.5));
        assert_eq!(locate(&t, 1.0), (1, 0.0));
        assert_eq!(locate(&t, 2.0), (1, 0.5));
        assert_eq!(locate(&t, 3.0), (2, 0.0));
        assert_eq!(locate(&t, 9.0), (2, 0.0));
        assert_eq!(locate(&[2.0], 9.0), (0, 0.0));
        assert_eq!(locate(&t, f64::NAN), (0, 0.0));
    }

    #[test]
    fn tracks_need_keys_of_matching_length() {
        assert!(Track::<CameraKey>::new(vec![], vec![]).is_none());
        let key = CameraKey { position: DVec3::ZERO, look_at: -DVec3::Z, up: DVec3::Y };
        assert!(Track::new(vec![0.0, 1.0], vec![key]).is_none());
        let track = Track::new(vec![0.0, 2.0], vec![key, CameraKey { position: DVec3::X * 2.0, ..key }]).unwrap();
        assert_eq!(track.at(1.0).position, DVec3::X);
        assert_eq!(track.at(5.0).position, DVec3::X * 2.0);
        assert_eq!(Track::constant(key).at(-3.0), key);
    }

    #[test]
    fn angle_lerp_spins_beyond_half_a_turn() {
        let a = AxisAngle { axis: DVec3::Z, angle: 0.0 };
        let b = AxisAngle { axis: DVec3::Z, angle: 2.0 * std::f64::consts::PI * 0.75 };
        // Halfway: 135°, which slerp (shortest way, -90° at the end) would not give.
        let q = interpolate_rotation(a, b, 0.5);
        let x = q * DVec3::X;
        let want = DVec3::new((135f64).to_radians().cos(), (135f64).to_radians().sin(), 0.0);
        assert!(close(x, want, 1e-12), "{x} vs {want}");
        // Opposite axes: the same rotation, still by angle.
        let c = AxisAngle { axis: -DVec3::Z, angle: -(270f64).to_radians() };
        let q2 = interpolate_rotation(AxisAngle { axis: DVec3::Z, angle: 1e-300 }, c, 0.5);
        assert!(close(q2 * DVec3::X, want, 1e-12));
    }

    #[test]
    fn different_axes_slerp() {
        let a = AxisAngle { axis: DVec3::X, angle: 0.5 };
        let b = AxisAngle { axis: DVec3::Y, angle: 0.5 };
        let q = interpolate_rotation(a, b, 0.5);
        let want = a.quat().slerp(b.quat(), 0.5);
        assert!(q.abs_diff_eq(want, 1e-15));
        // Ends are the keys.
        assert!(interpolate_rotation(a, b, 0.0).abs_diff_eq(a.quat(), 1e-15));
        assert!(interpolate_rotation(a, b, 1.0).abs_diff_eq(b.quat(), 1e-15));
    }

    #[test]
    fn door_formula() {
        // PAPER_SCENES door_swing: hinge at (-0.75, 0, 0), φ = 0 → 90° about +Y.
        let key = |deg: f64| TransformKey {
            translate: DVec3::new(-0.75, 0.0, 0.0),
            rotate: AxisAngle { axis: DVec3::Y, angle: deg.to_radians() },
            scale: DVec3::ONE,
        };
        let track = Track::new(vec![0.0, 1.0], vec![key(0.0), key(90.0)]).unwrap();
        for i in 0..=16 {
            let t = i as f64 / 16.0;
            let phi = t * std::f64::consts::FRAC_PI_2;
            let m = track.at(t);
            for p in [DVec3::new(1.5, 1.25, 0.05), DVec3::new(0.3, -1.25, -0.05), DVec3::ZERO] {
                let want =
                    DVec3::new(-0.75 + p.x * phi.cos() + p.z * phi.sin(), p.y, -p.x * phi.sin() + p.z * phi.cos());
                assert!(close(m.transform_point3(p), want, 1e-12), "t={t} p={p}");
            }
        }
        let edge = track.at(1.0).transform_point3(DVec3::new(1.5, 0.0, 0.0));
        assert!(close(edge, DVec3::new(-0.75, 0.0, -1.5), 1e-12));
    }

    #[test]
    fn camera_frame_conventions() {
        let cam = CameraKey { position: DVec3::new(0.0, 0.0, 4.0), look_at: DVec3::ZERO, up: DVec3::Y };
        let m = cam.camera_from_world().unwrap();
        assert!(close(m.transform_point3(DVec3::ZERO), DVec3::new(0.0, 0.0, -4.0), 1e-15));
        assert!(close(m.transform_point3(DVec3::new(1.0, 2.0, 0.0)), DVec3::new(1.0, 2.0, -4.0), 1e-15));
        // Looking along +X from the origin: world +X is camera -Z, world +Z is camera +X (right).
        let side = CameraKey { position: DVec3::ZERO, look_at: DVec3::X, up: DVec3::Y };
        let m = side.camera_from_world().unwrap();
        assert!(close(m.transform_vector3(DVec3::X), -DVec3::Z, 1e-15));
        assert!(close(m.transform_vector3(DVec3::Z), DVec3::X, 1e-15));
        assert!(close(m.transform_vector3(DVec3::Y), DVec3::Y, 1e-15));
        assert!(CameraKey { position: DVec3::ONE, look_at: DVec3::ONE, up: DVec3::Y }.camera_from_world().is_err());
        assert!(CameraKey { position: DVec3::ZERO, look_at: DVec3::Y, up: DVec3::Y }.camera_from_world().is_err());
    }

    #[test]
    fn normal_matrix_is_inverse_transpose_direction() {
        let m = DMat3::from_cols(DVec3::new(2.0, 0.3, 0.0), DVec3::new(0.1, 1.0, 0.2), DVec3::new(0.0, -0.4, 3.0));
        let n = normal_matrix(&m);
        let it = m.inverse().transpose();
        for v in [DVec3::X, DVec3::Y, DVec3::new(0.3, -0.7, 0.2)] {
            assert!(close((n * v).normalize(), (it * v).normalize(), 1e-12));
        }
        // A mirror: still the inverse transpose's direction (the normal of the mirrored surface).
        let mirror = DMat3::from_diagonal(DVec3::new(-1.0, 1.0, 1.0));
        assert!(close(normal_matrix(&mirror) * DVec3::X, -DVec3::X, 0.0));
        // Singular: defined, no NaN.
        let flat = DMat3::from_diagonal(DVec3::new(1.0, 1.0, 0.0));
        assert!(close(normal_matrix(&flat) * DVec3::Z, DVec3::Z, 0.0));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(
            std::env::var("STAA_PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(256)))]

        /// Same-axis keys: the interpolated rotation is the rotation by the lerped angle,
        /// for any angles (also beyond ±180°).
        #[test]
        fn same_axis_lerps_angle(ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
                                 a0 in -20.0f64..20.0, a1 in -20.0f64..20.0, u in 0.0f64..1.0) {
            let axis = DVec3::new(ax, ay, az);
            prop_assume!(axis.length() > 0.1);
            let axis = axis.normalize();
            let q = interpolate_rotation(AxisAngle { axis, angle: a0 }, AxisAngle { axis, angle: a1 }, u);
            let want = DQuat::from_axis_angle(axis, a0 + (a1 - a0) * u);
            let p = DVec3::new(0.3, -1.2, 0.7);
            prop_assert!(close(q * p, want * p, 1e-9));
        }

        /// Slerp keeps unit length and constant angular speed between different axes.
        #[test]
        fn slerp_constant_speed(b in -1.0f64..1.0, c in -1.0f64..1.0, a0 in 0.1f64..3.0, a1 in 0.1f64..3.0, u in 0.0f64..1.0) {
            let ka = AxisAngle { axis: DVec3::X, angle: a0 };
            let axis = DVec3::new(b, c, 0.5).normalize();
            let kb = AxisAngle { axis, angle: a1 };
            let q0 = interpolate_rotation(ka, kb, 0.0);
            let q1 = interpolate_rotation(ka, kb, 1.0);
            let qu = interpolate_rotation(ka, kb, u);
            prop_assert!((qu.length() - 1.0).abs() < 1e-12);
            let total = q0.angle_between(q1);
            prop_assert!((q0.angle_between(qu) - u * total).abs() < 1e-7);
        }
    }
}
