//! The paper's method (stub until the coverage solver lands).

use super::film::{Rect, RegionSamples};
use super::{Counters, RegionSampler};
use crate::accel::Accel;
use crate::scene::{Aovs, Scene};
use crate::{Error, Result};

pub struct Analytic;

impl Analytic {
    pub fn new(_scene: &Scene, _accel: &dyn Accel, _aovs: Aovs) -> Result<Self> {
        Err(Error::NotSupported("the analytic method is not implemented yet".into()))
    }
}

impl RegionSampler for Analytic {
    fn sample_region(&self, _region: Rect, _out: &mut RegionSamples, _counters: &mut Counters) {}
}
