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

/// Most worker threads `--threads` accepts (a thread pool of 10⁵ threads exhausts
/// the machine's memory before it renders anything).
pub const MAX_THREADS: usize = 1024;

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
    match args.threads {
        Some(0) => return Err(Error::invalid("--threads must be at least 1")),
        Some(t) if t > MAX_THREADS => {
            return Err(Error::invalid(format!("--threads {t}: at most {MAX_THREADS}")));
        }
        _ => {}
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
    let opts = RenderOptions {
        threads: args.threads,
        crop: None,
        aovs: scene.outputs.aovs,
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
    let image = to_image(&scene, accel.name(), &out);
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
