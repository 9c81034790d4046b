//! One analytic tile (32×32 pixels of a 256² frame, default adaptive settings) of
//! each paper scene, and the same tile rendered stochastically at 16 spp, in the
//! same run: `cargo bench --bench analytic`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use staa::accel;
use staa::render::analytic::Analytic;
use staa::render::film::{Rect, RegionSamples};
use staa::render::stochastic::Stochastic;
use staa::render::counters::{AnalyticCounters, StochasticCounters};
use staa::render::RegionSampler;
use staa::scene::{load_scene, Aovs, Method};
use std::path::PathBuf;

fn tile(c: &mut Criterion) {
    let mut g = c.benchmark_group("tile");
    g.sample_size(10);
    for name in ["checker_fall", "spot_sweep", "door_swing"] {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/{name}.toml"));
        let overrides: Vec<(String, String)> =
            [("render.width", "256"), ("render.height", "256")].iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        let mut scene = load_scene(&path, &overrides).expect("scene");
        let accel = accel::build(&scene, scene.settings.accel).expect("accel");
        // A tile on the moving object's path.
        let region = Rect::new(112, 96, 144, 128);
        g.throughput(Throughput::Elements(region.area() as u64));
        let analytic = Analytic::with_shortcuts(&scene, accel.as_ref(), Aovs::default(), true);
        g.bench_function(format!("{name}/analytic"), |b| {
            b.iter(|| {
                let mut out = RegionSamples::new(region);
                let mut counters = AnalyticCounters::default();
                analytic.sample_region(region, region, &mut out, &mut counters);
                out
            })
        });
        scene.settings.method = Method::Stochastic;
        scene.settings.spp = 16;
        let stochastic = Stochastic::new(&scene, accel.as_ref(), Aovs::default());
        g.bench_function(format!("{name}/stochastic16"), |b| {
            b.iter(|| {
                let mut out = RegionSamples::new(region);
                let mut counters = StochasticCounters::default();
                stochastic.sample_region(region, region, &mut out, &mut counters);
                out
            })
        });
    }
    g.finish();
}

criterion_group!(benches, tile);
criterion_main!(benches);
