//! What the methods count while sampling, as types: one struct per method, merged
//! across tiles by summation (so totals do not depend on scheduling, timings aside),
//! and serialised with serde under the names `--stats` has always written (the
//! timings as `seconds.<phase>`, thread-seconds summed over tiles).

use serde::Serialize;

/// Summing the counters of two tiles.
pub trait Merge {
    fn merge(&mut self, other: &Self);
}

/// A counters struct whose fields all add up.
macro_rules! counters {
    ($(#[$m:meta])* pub struct $name:ident { $( $(#[$fm:meta])* pub $f:ident : $t:ty, )* }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Default, PartialEq, Serialize)]
        pub struct $name { $( $(#[$fm])* pub $f: $t, )* }

        impl Merge for $name {
            fn merge(&mut self, other: &Self) {
                $( self.$f += other.$f; )*
            }
        }
    };
}

counters! {
    /// The analytic method's counters.
    pub struct AnalyticCounters {
        /// Visibility positions solved (initial and adaptive), apron pixels included.
        pub visibility_samples: u64,
        /// Candidates the accelerator returned for them.
        pub candidates: u64,
        /// Candidates of static meshes decided by one coverage test.
        pub static_coverage_tests: u64,
        /// Candidates of moving meshes decided by the root-finding solver.
        pub moving_coverage_solves: u64,
        /// Moving solves that found no coverage at all (wasted work).
        pub empty_coverage_solves: u64,
        /// Moving candidates rejected by the conservative bound test before any
        /// solve (their slabs' time ranges cannot hold coverage).
        pub quick_rejects: u64,
        /// With `count_ideal` only (else 0): the candidates that cover the sample
        /// at some shutter time, by an extra exact solve of every candidate.
        pub ideal_candidates: u64,
        /// Candidates skipped at the solve as back faces of closed meshes seen
        /// from outside (whole back-facing slabs are left out at the build; see
        /// the accelerator's slab counters).
        pub back_faces_skipped: u64,
        /// Candidates skipped as hidden at every time (the occlusion skip).
        pub occluded_skipped: u64,
        /// Spans of the visible lists.
        pub visible_spans: u64,
        /// Depth-crossing root solves.
        pub depth_solves: u64,
        /// Extra spatial shading positions (adaptive shading in space).
        pub shading_positions_adaptive: u64,
        /// Visibility positions refined in time (adaptive shading in time).
        pub shading_positions_temporal: u64,
        /// Pixels of the tiles' cores that see something.
        pub nonbg_pixels: u64,
        /// Their visibility positions.
        pub nonbg_visibility_samples: u64,
        /// Their shading evaluations.
        pub nonbg_shading_samples: u64,
        /// Shadow rays cast (apron samples included).
        pub shadow_rays_cast: u64,
        /// Shadow rays skipped because nothing can block them (the exact shortcut of
        /// `render::shadow_plan`; apron samples included).
        pub shadow_rays_skipped: u64,
        /// Target-error mode: the estimated variance of the tiles' core pixels
        /// (mean over R, G, B), summed; divided by the pixel count it is the
        /// estimated mean squared error of the image.
        #[serde(rename = "target.variance_sum")]
        pub target_variance_sum: f64,
        #[serde(rename = "seconds.candidates")]
        pub seconds_candidates: f64,
        #[serde(rename = "seconds.coverage")]
        pub seconds_coverage: f64,
        #[serde(rename = "seconds.depth")]
        pub seconds_depth: f64,
        #[serde(rename = "seconds.shading")]
        pub seconds_shading: f64,
        #[serde(rename = "seconds.aov")]
        pub seconds_aov: f64,
    }
}

counters! {
    /// The stochastic and instantaneous methods' counters.
    pub struct StochasticCounters {
        /// Samples of the tiles' cores.
        pub samples: u64,
        #[serde(rename = "seconds.trace_and_shade")]
        pub seconds_trace_and_shade: f64,
        #[serde(rename = "seconds.aov")]
        pub seconds_aov: f64,
    }
}

/// The counters of a render, by method (serialised as the method's struct).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Counters {
    Analytic(AnalyticCounters),
    Stochastic(StochasticCounters),
}

impl Counters {
    /// The analytic method's counters, when it ran.
    pub fn analytic(&self) -> Option<&AnalyticCounters> {
        match self {
            Counters::Analytic(c) => Some(c),
            Counters::Stochastic(_) => None,
        }
    }

    /// Thread-seconds spent on AOVs (motion vectors, ids).
    pub fn aov_seconds(&self) -> f64 {
        match self {
            Counters::Analytic(c) => c.seconds_aov,
            Counters::Stochastic(c) => c.seconds_aov,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_merge_by_sum_and_keep_their_stats_names() {
        let mut a = AnalyticCounters { candidates: 3, seconds_depth: 0.5, ..Default::default() };
        a.merge(&AnalyticCounters { candidates: 4, seconds_depth: 0.25, nonbg_pixels: 1, ..Default::default() });
        assert_eq!((a.candidates, a.seconds_depth, a.nonbg_pixels), (7, 0.75, 1));
        let json = serde_json::to_value(Counters::Analytic(a)).unwrap();
        assert_eq!(json["candidates"], 7);
        assert_eq!(json["seconds.depth"], 0.75);
        assert_eq!(json.as_object().unwrap().len(), 24);
        let json = serde_json::to_value(Counters::Stochastic(StochasticCounters { samples: 2, ..Default::default() })).unwrap();
        let mut keys: Vec<&String> = json.as_object().unwrap().keys().collect();
        keys.sort();
        assert_eq!(keys, ["samples", "seconds.aov", "seconds.trace_and_shade"]);
    }
}
