//! Primary rays of the pinhole camera in render space (camera space: eye at the
//! origin, looking down `-Z`, `+Y` up). Film coordinates are in pixels with
//! `(0, 0)` the top-left corner of the image and `y` growing downwards.

use crate::scene::Camera;
use glam::{DVec3, Vec3};

/// Maps film positions to eye-ray directions.
#[derive(Debug, Clone, Copy)]
pub struct Projection {
    width: f64,
    height: f64,
    /// `tan(fov_y / 2)`.
    tan_half: f64,
}

impl Projection {
    pub fn new(camera: &Camera, width: u32, height: u32) -> Self {
        Projection { width: width as f64, height: height as f64, tan_half: (camera.fov_y as f64 * 0.5).tan() }
    }

    /// Unnormalised direction through film position `(fx, fy)`: the point on the
    /// plane `z = -1`.
    pub fn dir_f64(&self, fx: f64, fy: f64) -> DVec3 {
        let aspect = self.width / self.height;
        let x = (2.0 * fx / self.width - 1.0) * self.tan_half * aspect;
        let y = (1.0 - 2.0 * fy / self.height) * self.tan_half;
        DVec3::new(x, y, -1.0)
    }

    pub fn dir(&self, fx: f64, fy: f64) -> Vec3 {
        self.dir_f64(fx, fy).as_vec3()
    }

    /// Film position of a render-space point (inverse of [`Projection::dir_f64`]);
    /// `None` behind the eye.
    pub fn project(&self, p: DVec3) -> Option<(f64, f64)> {
        if !(p.z < 0.0) {
            return None;
        }
        let aspect = self.width / self.height;
        let x = p.x / -p.z / (self.tan_half * aspect);
        let y = p.y / -p.z / self.tan_half;
        Some(((x + 1.0) * 0.5 * self.width, (1.0 - y) * 0.5 * self.height))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_convention_pixel_centres_on_z0_plane() {
        // PAPER_SCENES: camera at z = 4, fov 2 atan(0.5); pixel centre x = (px+0.5)/W·4 − 2.
        let cam = Camera { fov_y: 2.0 * 0.5f32.atan() };
        let p = Projection::new(&cam, 256, 256);
        let d = p.dir_f64(10.5, 200.5);
        let hit = d * 4.0; // plane z = 0 is at distance 4 along -Z from the eye
        assert!((hit.x - (10.5 / 256.0 * 4.0 - 2.0)).abs() < 1e-6);
        assert!((hit.y - (2.0 - 200.5 / 256.0 * 4.0)).abs() < 1e-6);
        let (fx, fy) = p.project(hit).unwrap();
        assert!((fx - 10.5).abs() < 1e-6 && (fy - 200.5).abs() < 1e-6);
        assert!(p.project(DVec3::new(0.0, 0.0, 1.0)).is_none());
    }
}
