//! The brute-force reference accelerator: every (triangle, segment) is a candidate
//! and rays test every triangle exactly in `f64`. Quadratic cost; it exists to
//! validate the real backends (the Mitsuba pattern) and for tiny test scenes.
//! Its candidate slabs are [`Slabs::trivial`]: every (triangle, segment) is a
//! candidate of every sample, so the analytic method on it checks the real
//! backends' slabs instead of sharing them.

use super::slabs::{Rect2, Slabs};
use super::{Accel, BuildStats, Hit, Ray};
use crate::geometry::{ray_triangle_f64, triangle_at_f64, MotionMesh};
use crate::scene::Scene;
use std::sync::Arc;

struct MeshRef {
    mesh: Arc<MotionMesh>,
    casts_shadows: bool,
}

pub struct BruteForce {
    meshes: Vec<MeshRef>,
    slabs: Slabs,
}

impl BruteForce {
    pub fn new(scene: &Scene) -> Self {
        BruteForce {
            meshes: scene
                .objects
                .iter()
                .map(|o| MeshRef { mesh: Arc::clone(&o.mesh), casts_shadows: o.casts_shadows })
                .collect(),
            slabs: Slabs::trivial(scene, super::slabs::view_window(scene)),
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
            for ti in 0..m.mesh.triangle_count() as u32 {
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

impl Accel for BruteForce {

    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.closest(ray, false)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.closest(ray, true).is_some()
    }

    fn occluded_exact(&self, ray: &Ray) -> bool {
        self.closest(ray, true).is_some()
    }

    fn slabs(&self) -> &Slabs {
        &self.slabs
    }

    /// Every slab meeting `rect`, by a linear scan.
    fn slabs_in_rect(&self, rect: Rect2, out: &mut Vec<u32>) {
        self.slabs.in_rect_linear(rect, out);
    }

    fn name(&self) -> &'static str {
        "brute"
    }

    fn build_stats(&self) -> BuildStats {
        BuildStats::default()
    }
}
