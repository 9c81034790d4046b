//! `staa bench`: run time against error, the Fig. 5 ladder, accelerators and
//! scaling (see [`crate::bench`]).

use staa::{Error, Result};
use clap::Args;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub(super) struct BenchArgs {
    /// Scenes (default: the three paper scenes).
    scenes: Vec<PathBuf>,
    /// Resolution of the error, ladder and backend suites.
    #[arg(long, value_name = "WxH", default_value = "256x256")]
    res: String,
    /// Samples per pixel of the stochastic reference (two half renders).
    #[arg(long, default_value_t = 4096)]
    reference_spp: u32,
    /// Renders per configuration; the median time is reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    #[arg(long)]
    threads: Option<usize>,
    /// Output folder for BENCHMARKS.md and bench/.
    #[arg(long, default_value = "docs")]
    out: PathBuf,
    /// Where references are cached.
    #[arg(long, default_value = "target/staa-bench-cache")]
    cache: PathBuf,
    /// Target RMSE of the time-to-error summary.
    #[arg(long, default_value_t = 0.002)]
    target_rmse: f64,
    /// Suites to run: any of error, ladder, accel, scaling, shortcuts, heavy
    /// (production-scale visibility: generated heavy scenes and candidate
    /// efficiency; not in the default set, it takes a while).
    #[arg(long, value_delimiter = ',', default_value = "error,ladder,accel,scaling,shortcuts")]
    suites: Vec<String>,
    /// Fewer configurations (a smoke test of the command).
    #[arg(long)]
    quick: bool,
}

pub(super) fn run(args: &BenchArgs) -> Result<()> {
    let (width, height) = super::render::parse_res(&args.res)?;
    let mut suites = crate::bench::Suites { error: false, ladder: false, accel: false, scaling: false, shortcuts: false, heavy: false };
    for s in &args.suites {
        match s.as_str() {
            "error" => suites.error = true,
            "ladder" => suites.ladder = true,
            "accel" => suites.accel = true,
            "scaling" => suites.scaling = true,
            "shortcuts" => suites.shortcuts = true,
            "heavy" => suites.heavy = true,
            other => return Err(Error::invalid(format!("--suites: unknown suite {other:?} (error, ladder, accel, scaling, shortcuts, heavy)"))),
        }
    }
    if args.repeats == 0 || args.reference_spp < 2 || args.threads.is_some_and(|t| t == 0 || t > super::MAX_THREADS) || !(args.target_rmse > 0.0) {
        return Err(Error::invalid("--repeats must be >= 1, --threads 1..=1024, --reference-spp >= 2, --target-rmse > 0"));
    }
    let scenes = if args.scenes.is_empty() {
        ["checker_fall", "spot_sweep", "door_swing"].iter().map(|s| PathBuf::from(format!("scenes/{s}.toml"))).collect()
    } else {
        args.scenes.clone()
    };
    let command = std::iter::once("staa".to_string())
        .chain(std::env::args().skip(1).map(|a| if a.contains(' ') { format!("{a:?}") } else { a }))
        .collect::<Vec<_>>()
        .join(" ");
    let opts = crate::bench::BenchOptions {
        scenes,
        width,
        height,
        reference_spp: args.reference_spp,
        repeats: args.repeats,
        threads: args.threads,
        out_dir: args.out.clone(),
        cache_dir: args.cache.clone(),
        target_rmse: args.target_rmse,
        suites,
        quick: args.quick,
        command,
    };
    let rows = crate::bench::run(&opts)?;
    super::note(&format!("staa bench: {} configurations; wrote {}", rows.len(), opts.out_dir.join("BENCHMARKS.md").display()));
    Ok(())
}

