//! The brute-force reference accelerator: every (triangle, segment) is a candidate
//! and rays test every triangle exactly in `f64`. Quadratic cost; it exists to
//! validate the real backends.

use super::{Accel, BuildStats, Candidate, Hit, Ray};
use crate::scene::Scene;
use glam::Vec3;

pub struct BruteForce {}

impl BruteForce {
    pub fn new(_scene: &Scene) -> Self {
        todo!("helper A")
    }
}

impl Accel for BruteForce {
    fn candidates(&self, _origin: Vec3, _dir: Vec3, _out: &mut Vec<Candidate>) {
        todo!()
    }
    fn intersect(&self, _ray: &Ray) -> Option<Hit> {
        todo!()
    }
    fn occluded(&self, _ray: &Ray) -> bool {
        todo!()
    }
    fn name(&self) -> &'static str {
        "brute"
    }
    fn build_stats(&self) -> BuildStats {
        BuildStats::default()
    }
}
