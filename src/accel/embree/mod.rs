//! Intel Embree 3 backend (stub; see issue 2).

use super::{Accel, BuildStats, Candidate, Hit, Ray};
use crate::scene::Scene;
use crate::Result;
use glam::Vec3;

pub struct EmbreeAccel {}

impl EmbreeAccel {
    pub fn new(_scene: &Scene) -> Result<Self> {
        todo!("helper A")
    }
}

impl Accel for EmbreeAccel {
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
        "embree"
    }
    fn build_stats(&self) -> BuildStats {
        BuildStats::default()
    }
}
