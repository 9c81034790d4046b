//! The `staa` command line: `staa render`, `staa diff`.
//!
//! Exit codes: 0 success; 2 bad input or usage (the message names the file and
//! line where there is one); 1 any other failure (write errors, interruption,
//! internal errors). No output file is left behind on failure: every file is
//! written to a temporary name and renamed into place only when complete.

use crate::accel;
use crate::output::{self, AttrValue, Channel, Image};
use crate::render::{self, RenderOptions, RenderOutput};
use crate::scene::{load::load_scene, Method, Scene};
use crate::{Error, Result};
use clap::{Args, Parser, Subcommand};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

#[derive(Debug, Parser)]
#[command(name = "staa", version, about = "Spatial-temporal antialiasing motion-blur renderer")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Render a scene file to a multichannel OpenEXR image.
    Render(RenderArgs),
    /// Compare two EXR images over R, G, B: RMSE, PSNR, max absolute difference.
    Diff(DiffArgs),
    /// Measure run time against error (and scaling, backends, the Fig. 5 ladder);
    /// writes OUT/BENCHMARKS.md, OUT/bench/*.png, *.csv, *.json.
    Bench(BenchArgs),
}

#[derive(Debug, Args)]
struct BenchArgs {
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
    /// Suites to run: any of error, ladder, accel, scaling.
    #[arg(long, value_delimiter = ',', default_value = "error,ladder,accel,scaling")]
    suites: Vec<String>,
    /// Fewer configurations (a smoke test of the command).
    #[arg(long)]
    quick: bool,
}

#[derive(Debug, Args)]
struct RenderArgs {
    /// The scene file (TOML; see scenes/README.md).
    scene: PathBuf,
    /// Output EXR (default: the scene's [output] path, else SCENE_STEM.exr).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// analytic | stochastic | instantaneous (scene key render.method).
    #[arg(long)]
    method: Option<String>,
    /// Samples per pixel: render.spp for stochastic/instantaneous,
    /// render.visibility_samples for analytic.
    #[arg(long)]
    spp: Option<u32>,
    /// Resolution WxH (render.width, render.height).
    #[arg(long, value_name = "WxH")]
    res: Option<String>,
    /// Worker threads (default: all cores). Does not change the image.
    #[arg(long)]
    threads: Option<usize>,
    /// Random seed (render.seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Accelerator: embree | bvh | brute (render.accel).
    #[arg(long)]
    accel: Option<String>,
    /// Write render statistics as JSON.
    #[arg(long, value_name = "FILE.json")]
    stats: Option<PathBuf>,
    /// Also write an sRGB PNG preview.
    #[arg(long, value_name = "FILE.png")]
    preview: Option<PathBuf>,
    /// Override any scene setting by its dotted key, e.g. render.pixel_filter.width=2.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Extra output channels, any of: Z,motion,id,coverage,samples (added to the
    /// scene's [output] aovs; Z is always written).
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    aov: Vec<String>,
    /// Write the per-pixel sample counts as a heat map: visibility samples on the
    /// left, shading samples on the right, each scaled to its own maximum.
    #[arg(long, value_name = "FILE.png")]
    heatmap: Option<PathBuf>,
    /// No progress display.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Debug, Args)]
struct DiffArgs {
    a: PathBuf,
    b: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs the command line; returns the process exit code.
pub fn main() -> u8 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    let result = match cli.command {
        Command::Render(args) => cmd_render(&args),
        Command::Diff(args) => cmd_diff(&args),
        Command::Bench(args) => cmd_bench(&args),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("staa: error: {e}");
            e.exit_code()
        }
    }
}

/// The scene-key overrides implied by the command-line flags, then `--set`s.
fn overrides(args: &RenderArgs) -> Result<Vec<(String, String)>> {
    let mut o = Vec::new();
    if let Some(m) = &args.method {
        if Method::parse(m).is_none() {
            return Err(Error::invalid(format!("--method {m:?}: expected analytic, stochastic or instantaneous")));
        }
        o.push(("render.method".into(), format!("{m:?}")));
    }
    if let Some(spp) = args.spp {
        if spp == 0 {
            return Err(Error::invalid("--spp must be at least 1"));
        }
        // Only the key of the effective method is used; setting both is harmless.
        o.push(("render.spp".into(), spp.to_string()));
        o.push(("render.visibility_samples".into(), spp.to_string()));
    }
    if let Some(res) = &args.res {
        let (w, h) = parse_res(res)?;
        o.push(("render.width".into(), w.to_string()));
        o.push(("render.height".into(), h.to_string()));
    }
    if let Some(seed) = args.seed {
        o.push(("render.seed".into(), seed.to_string()));
    }
    if let Some(a) = &args.accel {
        o.push(("render.accel".into(), format!("{a:?}")));
    }
    for kv in &args.set {
        let Some((k, v)) = kv.split_once('=') else {
            return Err(Error::invalid(format!("--set {kv:?}: expected KEY=VALUE")));
        };
        if k.trim().is_empty() {
            return Err(Error::invalid(format!("--set {kv:?}: empty key")));
        }
        o.push((k.trim().to_string(), v.trim().to_string()));
    }
    Ok(o)
}

fn parse_res(s: &str) -> Result<(u32, u32)> {
    let bad = || Error::invalid(format!("--res {s:?}: expected WIDTHxHEIGHT with positive integers, e.g. 512x512"));
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok((w, h))
}

fn output_path(args: &RenderArgs, scene: &Scene) -> PathBuf {
    if let Some(o) = &args.output {
        return o.clone();
    }
    if let Some(p) = &scene.outputs.path {
        return p.clone();
    }
    let stem = args.scene.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "staa".into());
    PathBuf::from(format!("{stem}.exr"))
}

/// Samples per pixel of the method that runs (for stats and headers).
fn samples_per_pixel(scene: &Scene) -> u32 {
    match scene.settings.method {
        Method::Analytic => scene.settings.visibility_samples,
        Method::Stochastic | Method::Instantaneous => scene.settings.spp,
    }
}

fn cmd_render(args: &RenderArgs) -> Result<()> {
    let wall = Instant::now();
    let overrides = overrides(args)?;
    if args.threads == Some(0) {
        return Err(Error::invalid("--threads must be at least 1"));
    }

    let t = Instant::now();
    let scene = load_scene(&args.scene, &overrides)?;
    let load_seconds = t.elapsed().as_secs_f64();
    let out_path = output_path(args, &scene);

    let t = Instant::now();
    let accel = accel::build(&scene, scene.settings.accel)?;
    let accel_seconds = t.elapsed().as_secs_f64();

    let cancel = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&cancel))
            .map_err(|e| Error::Internal(format!("cannot install the signal handler: {e}")))?;
    }
    let show_progress = !args.quiet && std::io::stderr().is_terminal();
    let bar = if show_progress {
        let bar = indicatif::ProgressBar::new(1);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} tiles, ETA {eta}") {
            bar.set_style(style);
        }
        Some(bar)
    } else {
        None
    };
    let progress_bar = bar.clone();
    let mut aovs = scene.outputs.aovs;
    for a in &args.aov {
        match a.trim() {
            "Z" | "z" | "depth" => aovs.depth = true,
            "motion" => aovs.motion = true,
            "id" => aovs.id = true,
            "coverage" => aovs.coverage = true,
            "samples" => aovs.samples = true,
            other => return Err(Error::invalid(format!("--aov {other:?}: expected any of Z, motion, id, coverage, samples"))),
        }
    }
    // The heat map needs the sample counts; they go into the EXR only when asked.
    let write_samples = aovs.samples;
    if args.heatmap.is_some() {
        aovs.samples = true;
    }
    let opts = RenderOptions {
        threads: args.threads,
        crop: None,
        aovs,
        cancel: Some(Arc::clone(&cancel)),
        shortcuts: true,
        progress: Some(Box::new(move |done, total| {
            if let Some(b) = &progress_bar {
                b.set_length(total as u64);
                b.set_position(done as u64);
            }
        })),
    };
    let result = render::render(&scene, accel.as_ref(), &opts);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let out = result?;

    let t = Instant::now();
    let mut image = to_image(&scene, accel.name(), &out);
    if let Some(p) = &args.heatmap {
        write_heatmap(p, &image)?;
    }
    if !write_samples {
        image.channels.retain(|c| !c.name.starts_with("samples."));
    }
    output::write_exr(&out_path, &image)?;
    if let Some(p) = &args.preview {
        output::write_png_preview(p, &image)?;
    }
    let write_seconds = t.elapsed().as_secs_f64();

    if let Some(stats_path) = &args.stats {
        let json = stats_json(&scene, accel.as_ref(), &out, wall.elapsed().as_secs_f64(), load_seconds, accel_seconds, write_seconds);
        write_text_atomic(stats_path, &json)?;
    }
    if !args.quiet {
        eprintln!(
            "staa: wrote {} ({}x{}, {}, {} spp) in {:.2} s",
            out_path.display(),
            scene.settings.width,
            scene.settings.height,
            scene.settings.method.name(),
            samples_per_pixel(&scene),
            wall.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

fn to_image(scene: &Scene, accel_name: &str, out: &RenderOutput) -> Image {
    let s = &scene.settings;
    let f = &out.frame;
    Image {
        width: f.width() as usize,
        height: f.height() as usize,
        channels: f.channels.iter().map(|(n, d)| Channel { name: n.clone(), data: d.clone() }).collect(),
        attributes: vec![
            ("staa.method".into(), AttrValue::Text(s.method.name().into())),
            ("staa.spp".into(), AttrValue::I32(samples_per_pixel(scene) as i32)),
            ("staa.seed".into(), AttrValue::Text(s.seed.to_string())),
            ("staa.shutter".into(), AttrValue::Text(format!("{} {}", scene.shutter.open, scene.shutter.close))),
            ("staa.renderSeconds".into(), AttrValue::F32(out.stats.render_seconds as f32)),
            ("staa.accel".into(), AttrValue::Text(accel_name.into())),
            ("staa.version".into(), AttrValue::Text(env!("CARGO_PKG_VERSION").into())),
        ],
    }
}

/// Visibility | shading sample counts side by side, each scaled to its maximum
/// (a one-pixel magenta column between them).
fn write_heatmap(path: &Path, image: &Image) -> Result<()> {
    let (w, h) = (image.width, image.height);
    let (Some(vis), Some(shade)) = (image.channel("samples.visibility"), image.channel("samples.shading")) else {
        return Err(Error::Internal("sample counts were not computed".into()));
    };
    let norm = |c: &[f32]| {
        let m = c.iter().cloned().fold(0.0f32, f32::max);
        c.iter().map(|v| if m > 0.0 { v / m } else { 0.0 }).collect::<Vec<f32>>()
    };
    let (vis, shade) = (norm(vis), norm(shade));
    let width = 2 * w + 1;
    let mut values = Vec::with_capacity(width * h);
    for y in 0..h {
        values.extend_from_slice(&vis[y * w..(y + 1) * w]);
        values.push(f32::NAN);
        values.extend_from_slice(&shade[y * w..(y + 1) * w]);
    }
    output::write_heatmap_png(path, &values, width, h)
}

fn stats_json(
    scene: &Scene,
    accel: &dyn accel::Accel,
    out: &RenderOutput,
    wall: f64,
    load: f64,
    accel_seconds: f64,
    write: f64,
) -> String {
    let s = &scene.settings;
    let mut counters = serde_json::Map::new();
    for (k, v) in &out.stats.counters.values {
        counters.insert((*k).to_string(), serde_json::json!(v));
    }
    let build = accel.build_stats();
    let json = serde_json::json!({
        "wall_seconds": wall,
        "method": s.method.name(),
        "accel": accel.name(),
        "width": s.width,
        "height": s.height,
        "samples_per_pixel": samples_per_pixel(scene),
        "seed": s.seed,
        "threads": out.stats.threads,
        "tiles": out.stats.tiles,
        "triangles": scene.triangle_count(),
        "objects": scene.objects.len(),
        "phases": {
            "load_seconds": load,
            "accel_build_seconds": accel_seconds,
            "render_seconds": out.stats.render_seconds,
            "write_seconds": write,
        },
        "accel_memory_bytes": build.memory_bytes,
        "counters": counters,
    });
    serde_json::to_string_pretty(&json).unwrap_or_default() + "\n"
}

/// Writes a small text file through a temporary name and a rename.
fn write_text_atomic(path: &Path, text: &str) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "stats".into());
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    std::fs::write(&tmp, text).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::write(path, e)
    })?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::write(path, e)
    })
}

fn cmd_bench(args: &BenchArgs) -> Result<()> {
    let (width, height) = parse_res(&args.res)?;
    let mut suites = crate::bench::Suites { error: false, ladder: false, accel: false, scaling: false };
    for s in &args.suites {
        match s.as_str() {
            "error" => suites.error = true,
            "ladder" => suites.ladder = true,
            "accel" => suites.accel = true,
            "scaling" => suites.scaling = true,
            other => return Err(Error::invalid(format!("--suites: unknown suite {other:?} (error, ladder, accel, scaling)"))),
        }
    }
    if args.repeats == 0 || args.reference_spp < 2 || args.threads == Some(0) || !(args.target_rmse > 0.0) {
        return Err(Error::invalid("--repeats and --threads must be >= 1, --reference-spp >= 2, --target-rmse > 0"));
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
    eprintln!("staa bench: {} configurations; wrote {}", rows.len(), opts.out_dir.join("BENCHMARKS.md").display());
    Ok(())
}

fn cmd_diff(args: &DiffArgs) -> Result<()> {
    let a = output::read_exr(&args.a)?;
    let b = output::read_exr(&args.b)?;
    let d = output::diff(&a, &b)?;
    if args.json {
        let json = serde_json::json!({ "rmse": d.rmse, "psnr": if d.psnr.is_finite() { serde_json::json!(d.psnr) } else { serde_json::json!("inf") }, "max_abs": d.max_abs, "pixels": d.pixels });
        println!("{}", serde_json::to_string_pretty(&json).unwrap_or_default());
    } else {
        println!("rmse {:.6e}  psnr {:.2} dB  max_abs {:.6e}  ({} pixels)", d.rmse, d.psnr, d.max_abs, d.pixels);
    }
    Ok(())
}
