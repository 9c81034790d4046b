//! `staa render`: one frame, a frame list (`--frames`), a crop window (`--crop`).
//!
//! The scene file is read and loaded once per command (OBJ and PNG files included);
//! for each frame in turn it is baked at that frame (scene time differs), the
//! accelerator is built, the frame rendered and the EXR (and the optional preview
//! and stats) written atomically. A crop's EXR holds only the crop's pixels; its data
//! window is the crop and its display window the full frame. SIGINT/SIGTERM set the
//! render's cancel flag: the current frame stops after the tiles in flight, nothing
//! is written for it, and the command fails with [`Error::Aborted`] (exit 1). A second
//! signal ends the process at once.
//!
//! Touches: the scene file and what it references (reading), the output files, stderr.

use super::frames::{check_pattern, frame_path, parse_frames};
use super::outputs::{Distinct, Inputs, Origin, Output};
use super::progress::Progress;
use staa::accel;
use staa::output::{self, AttrValue, Channel, Image, OutputSet, Window};
use staa::render::film::Rect;
use staa::render::{self, Channel as FrameChannel, RenderOptions, RenderOutput};
use staa::scene::{settings, AccelKind, Aov, Method, Overrides, Scene, SceneDescription};
use staa::{Error, Result};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

#[derive(Debug, Args)]
pub(super) struct RenderArgs {
    /// The scene file (TOML; see scenes/README.md).
    scene: PathBuf,
    /// Output EXR (default: the scene's [output] path, else SCENE_STEM.exr, or
    /// SCENE_STEM.####.exr with --frames). With several frames the name needs a run
    /// of `#`, replaced by the zero-padded frame number: out.####.exr.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// The rendering method (scene key render.method).
    #[arg(long, value_enum)]
    method: Option<MethodArg>,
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
    /// Render to an error target (analytic): samples per pixel until the estimated
    /// standard error is below E in every channel (render.target_error; capped by
    /// render.max_samples).
    #[arg(long, value_name = "E")]
    target_error: Option<f64>,
    /// Also measure the RMSE over R, G, B against this EXR (same size as the
    /// render) and write it to --stats as measured_rmse.
    #[arg(long, value_name = "FILE.exr")]
    reference: Option<PathBuf>,
    /// Random seed (render.seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Accelerator (scene key render.accel).
    #[arg(long, value_enum)]
    accel: Option<AccelArg>,
    /// Render only the pixels x0 <= x < x1, y0 <= y < y1 (row 0 at the top) of the
    /// full frame, exactly as the full render has them; `staa merge` puts crops together.
    #[arg(long, value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true)]
    crop: Option<String>,
    /// Frames to render, in turn: A-B, A-BxS (every S-th), A,B,C, or combinations
    /// such as 1-10,20,30-40x5. Scene time of shutter time t is
    /// frame + open + t (close - open).
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    frames: Option<String>,
    /// Skip frames whose output EXR already exists (and say so).
    #[arg(long)]
    skip_existing: bool,
    /// Write render statistics as JSON (with several frames: a name with `#`).
    #[arg(long, value_name = "FILE.json")]
    stats: Option<PathBuf>,
    /// Also write an sRGB PNG preview (with several frames: a name with `#`).
    #[arg(long, value_name = "FILE.png")]
    preview: Option<PathBuf>,
    /// Override any scene setting by its dotted key, e.g. render.pixel_filter.width=2.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Extra output channels, a comma-separated list (added to the scene's [output]
    /// aovs; Z is always written).
    #[arg(long, value_enum, value_delimiter = ',', value_name = "LIST")]
    aov: Vec<AovArg>,
    /// Write the per-pixel sample counts as a heat map: visibility samples on the
    /// left, shading samples on the right, each scaled to its own maximum (with
    /// several frames: a name with `#`).
    #[arg(long, value_name = "FILE.png")]
    heatmap: Option<PathBuf>,
    /// Turn off the exact shortcuts (static geometry, time-constant shading,
    /// back-face skipping, occlusion skip, empty tiles): the same image, slower.
    /// For measuring them.
    #[arg(long)]
    no_shortcuts: bool,
    /// Also count, per visibility sample, the triangles that cover it at some
    /// shutter time (`ideal_candidates` in --stats; candidate efficiency is
    /// ideal / candidates): an extra exact solve of every candidate, slower. For
    /// measuring; the image is the same.
    #[arg(long)]
    count_ideal: bool,
    /// No progress display and no messages but errors.
    #[arg(long, short)]
    quiet: bool,
}

/// `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum MethodArg {
    Analytic,
    Stochastic,
    Instantaneous,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Method {
        match m {
            MethodArg::Analytic => Method::Analytic,
            MethodArg::Stochastic => Method::Stochastic,
            MethodArg::Instantaneous => Method::Instantaneous,
        }
    }
}

/// `--accel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum AccelArg {
    Embree,
    Bvh,
    #[value(alias = "brute_force")]
    Brute,
}

impl From<AccelArg> for AccelKind {
    fn from(a: AccelArg) -> AccelKind {
        match a {
            AccelArg::Embree => AccelKind::Embree,
            AccelArg::Bvh => AccelKind::Bvh,
            AccelArg::Brute => AccelKind::BruteForce,
        }
    }
}

/// `--aov`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum AovArg {
    #[value(name = "Z", alias = "z", alias = "depth")]
    Z,
    Motion,
    Id,
    Coverage,
    Samples,
    Cryptomatte,
    #[value(name = "cryptomatte_material")]
    CryptomatteMaterial,
    /// The estimated standard error per pixel (needs --target-error).
    Error,
}

impl From<AovArg> for Aov {
    fn from(a: AovArg) -> Aov {
        match a {
            AovArg::Z => Aov::Depth,
            AovArg::Motion => Aov::Motion,
            AovArg::Id => Aov::Id,
            AovArg::Coverage => Aov::Coverage,
            AovArg::Samples => Aov::Samples,
            AovArg::Cryptomatte => Aov::Cryptomatte,
            AovArg::CryptomatteMaterial => Aov::CryptomatteMaterial,
            AovArg::Error => Aov::Error,
        }
    }
}

/// What the command line sets over the scene: the typed flags, then the `--set`s.
fn overrides(args: &RenderArgs) -> Result<Overrides> {
    if args.spp == Some(0) {
        return Err(Error::invalid("--spp must be at least 1"));
    }
    let mut set = Vec::with_capacity(args.set.len());
    for kv in &args.set {
        let Some((k, v)) = kv.split_once('=') else {
            return Err(Error::invalid(format!("--set {kv:?}: expected KEY=VALUE")));
        };
        if k.trim().is_empty() {
            return Err(Error::invalid(format!("--set {kv:?}: empty key")));
        }
        set.push((k.trim().to_string(), v.trim().to_string()));
    }
    Ok(Overrides {
        method: args.method.map(Method::from),
        spp: args.spp,
        resolution: args.res.as_deref().map(parse_res).transpose()?,
        seed: args.seed,
        accel: args.accel.map(AccelKind::from),
        target_error: args.target_error,
        set,
    })
}

pub(super) fn parse_res(s: &str) -> Result<(u32, u32)> {
    let bad = || Error::invalid(format!("--res {s:?}: expected WIDTHxHEIGHT with positive integers, e.g. 512x512"));
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok((w, h))
}

/// `x0,y0,x1,y1` with `x0 < x1`, `y0 < y1` (whether it fits the frame is checked
/// once the scene's resolution is known).
pub(crate) fn parse_crop(s: &str) -> Result<Rect> {
    let bad = |why: &str| {
        Error::invalid(format!(
            "--crop {s:?}: {why}; expected X0,Y0,X1,Y1, the pixels x0 <= x < x1, y0 <= y < y1 (row 0 at the top)"
        ))
    };
    let v: Vec<&str> = s.split(',').map(str::trim).collect();
    if v.len() != 4 {
        return Err(bad("four numbers needed"));
    }
    let mut n = [0u32; 4];
    for (slot, text) in n.iter_mut().zip(&v) {
        if text.is_empty() || !text.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad(&format!("{text:?} is not a non-negative integer")));
        }
        *slot = text.parse().map_err(|_| bad(&format!("{text} is too large")))?;
    }
    let [x0, y0, x1, y1] = n;
    if x0 >= x1 || y0 >= y1 {
        return Err(bad("the window is empty (x1 must exceed x0, y1 must exceed y0)"));
    }
    Ok(Rect::new(x0, y0, x1, y1))
}

/// The output name (pattern) when `-o` is not given, and where it came from.
fn default_output(args: &RenderArgs, scene: &SceneDescription) -> (PathBuf, Origin) {
    if let Some(p) = &scene.outputs().path {
        return (p.clone(), Origin::Scene(scene.outputs().path_origin.clone()));
    }
    let stem = args.scene.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "staa".into());
    let name = if args.frames.is_some() { format!("{stem}.####.exr") } else { format!("{stem}.exr") };
    (PathBuf::from(name), Origin::Default)
}

/// The files one frame writes, checked (see `outputs.rs`).
struct FrameOutputs {
    exr: Output,
    heatmap: Option<Output>,
    preview: Option<Output>,
    stats: Option<Output>,
}

impl FrameOutputs {
    fn iter(&self) -> impl Iterator<Item = &Output> {
        std::iter::once(&self.exr).chain(&self.heatmap).chain(&self.preview).chain(&self.stats)
    }
}

/// SIGINT and SIGTERM set the returned flag; a second one ends the process (exit 1).
fn install_signal_handlers() -> Result<Arc<AtomicBool>> {
    let cancel = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // Order matters: the shutdown hook sees the flag as it was before this signal.
        signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&cancel))
            .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&cancel)))
            .map_err(|e| Error::Internal(format!("cannot install the signal handler: {e}")))?;
    }
    Ok(cancel)
}

/// What every frame of one command shares.
struct Job<'a> {
    args: &'a RenderArgs,
    crop: Option<Rect>,
    cancel: Arc<AtomicBool>,
    progress: Arc<Progress>,
    /// Frames to render (after --skip-existing).
    count: usize,
    /// Whether --frames was given (frame numbers appear in messages and headers).
    framed: bool,
    /// Where the EXR's name (pattern) came from.
    exr_origin: Origin,
    /// `--reference`: its size and R, G, B interleaved.
    reference: Option<(usize, usize, Vec<f32>)>,
}

impl Job<'_> {
    /// The outputs of `frame`, whose EXR is `exr`, resolved and checked against
    /// each other (not yet against the scene's inputs).
    fn outputs(&self, frame: Option<u32>, exr: &Path) -> Result<FrameOutputs> {
        let args = self.args;
        let side = |flag: &'static str, pattern: &Option<PathBuf>| -> Result<Option<Output>> {
            pattern.as_ref().map(|p| Output::resolve(&Origin::Flag(flag), &path_for(p, frame)?)).transpose()
        };
        let outs = FrameOutputs {
            exr: Output::resolve(&self.exr_origin, exr)?,
            heatmap: side("--heatmap", &args.heatmap)?,
            preview: side("--preview", &args.preview)?,
            stats: side("--stats", &args.stats)?,
        };
        let mut distinct = Distinct::default();
        for o in outs.iter() {
            distinct.add(o, "")?;
        }
        Ok(outs)
    }

    fn frame_label(&self, frame: Option<u32>) -> String {
        frame.map(|f| format!(" of frame {f}")).unwrap_or_default()
    }

    fn aborted(&self, what: String, index: usize) -> Error {
        let written = if self.framed { format!(" ({index} of {} frames written before it)", self.count) } else { String::new() };
        Error::Aborted(format!("{what}{written}"))
    }

    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// Renders and writes one frame, baked from the scene already; `index` is its
    /// place in the job, `wall` when its work began (the scene's loading included)
    /// and `load_seconds` how long getting its scene took.
    fn frame(&self, index: usize, frame: Option<u32>, scene: Scene, out_path: &Path, wall: Instant, load_seconds: f64) -> Result<()> {
        let args = self.args;
        // Resolved again (the job checked them before its first frame): what is at
        // the paths may have changed since.
        let outs = self.outputs(frame, out_path)?;
        let mut inputs = Inputs::default();
        inputs.add(&args.scene, "the scene file");
        inputs.add_scene(&scene.inputs);
        if let Some(r) = &args.reference {
            inputs.add(r, "the --reference image");
        }
        for o in outs.iter() {
            inputs.check(o)?;
        }
        let s = &scene.settings;
        if let Some(c) = self.crop {
            if c.x1 > s.width || c.y1 > s.height {
                return Err(Error::invalid(format!(
                    "--crop {},{},{},{}: outside the {}x{} frame",
                    c.x0, c.y0, c.x1, c.y1, s.width, s.height
                )));
            }
        }
        if let (Some((w, h, _)), Some(p)) = (&self.reference, &args.reference) {
            let (rw, rh) = self.crop.map_or((s.width, s.height), |c| (c.width(), c.height()));
            if (*w, *h) != (rw as usize, rh as usize) {
                return Err(Error::invalid(format!(
                    "--reference {}: {w}x{h} pixels, the render is {rw}x{rh}",
                    p.display()
                )));
            }
        }
        let t = Instant::now();
        let accel = accel::build_with(&scene, scene.settings.accel, !args.no_shortcuts)?;
        let accel_seconds = t.elapsed().as_secs_f64();
        if self.cancelled() {
            return Err(self.aborted(format!("interrupted before rendering{}; no output written", self.frame_label(frame)), index));
        }

        let mut aovs = scene.outputs.aovs;
        for &a in &args.aov {
            aovs.add(a.into());
        }
        // The heat map needs the sample counts; they go into the EXR only when asked.
        let write_samples = aovs.samples;
        if args.heatmap.is_some() {
            aovs.samples = true;
        }
        let progress = Arc::clone(&self.progress);
        let opts = RenderOptions {
            threads: args.threads,
            crop: self.crop,
            aovs,
            cancel: Some(Arc::clone(&self.cancel)),
            shortcuts: !args.no_shortcuts,
            count_ideal: args.count_ideal,
            progress: Some(Box::new(move |done, total| progress.update(index, done, total))),
            frame: frame.filter(|_| self.framed),
        };
        let mut out = match render::render(&scene, accel.as_ref(), &opts) {
            Ok(out) => out,
            Err(Error::Aborted(m)) => return Err(self.aborted(m, index)),
            Err(e) => return Err(e),
        };

        // Every output to its temporary first, then all renamed into place: a
        // failure leaves none of this frame's files.
        let t = Instant::now();
        let measured = self.reference.as_ref().map(|r| measured_rmse(&out.frame, &r.2));
        // The frame's channels move into the image, and from it into the EXR
        // encoder: the pixels are in memory once (settings::frame_bytes).
        let mut image = to_image(&scene, accel.name(), &mut out, frame);
        for layer in render::CryptoLayer::list(&scene, aovs) {
            let attrs = output::cryptomatte::header_attributes(layer.type_name, &layer.manifest);
            image.attributes.extend(attrs.into_iter().map(|(k, v)| (k, AttrValue::Text(v))));
        }
        let mut set = OutputSet::new();
        if let Some(h) = &outs.heatmap {
            let (values, width, height) = heatmap_values(&image)?;
            set.stage_heatmap_png(&h.target, &values, width, height)?;
        }
        if !write_samples {
            let counts = [FrameChannel::SamplesVisibility, FrameChannel::SamplesShading].map(FrameChannel::name);
            image.channels.retain(|c| !counts.contains(&c.name.as_str()));
        }
        if let Some(p) = &outs.preview {
            set.stage_png_preview(&p.target, &image)?;
        }
        set.stage_exr(&outs.exr.target, image)?;
        let write_seconds = t.elapsed().as_secs_f64();
        if let Some(st) = &outs.stats {
            let json = stats_json(&scene, accel.as_ref(), &out, frame, measured, wall.elapsed().as_secs_f64(), load_seconds, accel_seconds, write_seconds);
            set.stage_text(&st.target, &json)?;
        }
        set.commit()?;
        if !args.quiet {
            let w = out.frame.window;
            let crop = if self.crop.is_some() { format!(", crop {},{},{},{}", w.x0, w.y0, w.x1, w.y1) } else { String::new() };
            let frame_text = match frame {
                Some(f) if self.framed => format!("frame {f}: "),
                _ => String::new(),
            };
            // Target-error mode has no fixed count: say its target.
            let samples = if s.method == Method::Analytic && s.target_error > 0.0 {
                format!("target error {}", s.target_error)
            } else {
                format!("{} spp", scene.settings.samples_per_pixel())
            };
            self.progress.message(&format!(
                "staa: {frame_text}wrote {} ({}x{}{crop}, {}, {samples}) in {:.2} s",
                out_path.display(),
                s.width,
                s.height,
                s.method.name(),
                wall.elapsed().as_secs_f64()
            ));
        }
        Ok(())
    }
}

/// The frame's memory with every channel the command asks for (the scene's AOVs,
/// `--aov`, the sample counts `--heatmap` needs) and its side outputs, before
/// anything is rendered (`settings::frame_bytes`).
fn check_frame_memory(args: &RenderArgs, d: &SceneDescription, crop: Option<Rect>) -> Result<()> {
    let (s, o) = (d.settings(), d.outputs());
    let mut aovs = o.aovs;
    for &a in &args.aov {
        aovs.add(a.into());
    }
    if args.heatmap.is_some() {
        aovs.samples = true;
    }
    let (what, pixels) = match crop {
        Some(c) => (format!("the {} × {} crop", c.width(), c.height()), c.area() as u64),
        None => (format!("{} × {} pixels", s.width, s.height), s.width as u64 * s.height as u64),
    };
    let channels = FrameChannel::count(aovs, o.cryptomatte_ranks);
    settings::check_frame_bytes(&what, pixels, channels, args.heatmap.is_some(), args.preview.is_some())
        .map_err(Error::invalid)
}

/// `--reference`: an EXR with R, G, B, as `(width, height, rgb interleaved)`.
fn read_reference(path: &Path) -> Result<(usize, usize, Vec<f32>)> {
    let img = output::read_exr(path)?;
    let ch = |n: &str| {
        img.channel(n)
            .ok_or_else(|| Error::invalid(format!("--reference {}: no {n} channel", path.display())))
    };
    let (r, g, b) = (ch("R")?, ch("G")?, ch("B")?);
    let n = img.width * img.height;
    if [r, g, b].iter().any(|c| c.len() != n) {
        return Err(Error::invalid(format!("--reference {}: channels of the wrong length", path.display())));
    }
    let rgb = (0..n).flat_map(|i| [r[i], g[i], b[i]]).collect();
    Ok((img.width, img.height, rgb))
}

/// The RMSE over R, G, B of `frame` against `reference` (same size, interleaved).
fn measured_rmse(frame: &render::Frame, reference: &[f32]) -> f64 {
    let ch = |n: &str| frame.channel(n).unwrap_or(&[]);
    let (r, g, b) = (ch("R"), ch("G"), ch("B"));
    let n = r.len().min(g.len()).min(b.len());
    if n == 0 || reference.len() != 3 * n {
        return f64::NAN;
    }
    let sum: f64 = (0..n)
        .flat_map(|i| [r[i], g[i], b[i]])
        .zip(reference)
        .map(|(a, b)| ((a - b) as f64).powi(2))
        .sum();
    (sum / (3 * n) as f64).sqrt()
}

/// `pattern` for `frame` (unchanged without --frames).
fn path_for(pattern: &Path, frame: Option<u32>) -> Result<PathBuf> {
    match frame {
        Some(f) => frame_path(pattern, f),
        None => Ok(pattern.to_path_buf()),
    }
}

pub(super) fn run(args: &RenderArgs) -> Result<()> {
    let start = Instant::now();
    let overrides = overrides(args)?;
    match args.threads {
        Some(0) => return Err(Error::invalid("--threads must be at least 1")),
        Some(t) if t > super::MAX_THREADS => {
            return Err(Error::invalid(format!("--threads {t}: at most {}", super::MAX_THREADS)));
        }
        _ => {}
    }
    let crop = args.crop.as_deref().map(parse_crop).transpose()?;
    let frames = args.frames.as_deref().map(parse_frames).transpose()?;
    let n_frames = frames.as_ref().map(Vec::len);
    for (what, p) in [("--stats", &args.stats), ("--preview", &args.preview), ("--heatmap", &args.heatmap)] {
        if let Some(p) = p {
            check_pattern(what, p, n_frames)?;
        }
    }
    if let Some(o) = &args.output {
        check_pattern("-o", o, n_frames)?;
    }
    let cancel = install_signal_handlers()?;

    let list: Vec<Option<u32>> = match &frames {
        Some(f) => f.iter().copied().map(Some).collect(),
        None => vec![None],
    };
    let mut job = Job {
        args,
        crop,
        cancel,
        progress: Arc::new(Progress::new(true, 1)),
        count: 0,
        framed: frames.is_some(),
        exr_origin: Origin::Flag("-o"),
        reference: match &args.reference {
            Some(_) if frames.as_ref().is_some_and(|f| f.len() > 1) => {
                return Err(Error::invalid("--reference compares one render: it cannot go with several --frames"));
            }
            Some(p) => Some(read_reference(p)?),
            None => None,
        },
    };

    // The scene, read and loaded once for every frame: here when the output name
    // comes from it, else below, unless --skip-existing leaves nothing to render.
    let mut loading = Instant::now();
    let mut description = None;
    let pattern = match &args.output {
        Some(o) => o.clone(),
        None => {
            let d = SceneDescription::load(&args.scene, &overrides)?;
            let (p, origin) = default_output(args, &d);
            check_pattern("the output path", &p, n_frames).map_err(|e| match (&origin, e) {
                (Origin::Scene(o), Error::Invalid { message, .. }) => Error::Invalid { at: o.at.clone(), message },
                (_, e) => e,
            })?;
            description = Some(d);
            job.exr_origin = origin;
            p
        }
    };

    let mut todo = Vec::with_capacity(list.len());
    for frame in list {
        let out = path_for(&pattern, frame)?;
        if args.skip_existing && out.exists() {
            if !args.quiet {
                let what = frame.map(|f| format!("frame {f}")).unwrap_or_else(|| "the render".into());
                super::note(&format!("staa: skipping {what}: {} exists", out.display()));
            }
        } else {
            todo.push((frame, out));
        }
    }
    job.count = todo.len();

    if description.is_none() && !todo.is_empty() {
        loading = Instant::now();
        description = Some(SceneDescription::load(&args.scene, &overrides)?);
    }

    if let Some(d) = &description {
        check_frame_memory(args, d, crop)?;
    }

    // Every output of every frame checked before anything is rendered: each can
    // take a file, none is an input (the scene file, the OBJ and PNG files it
    // read), no two are one file.
    let mut inputs = Inputs::default();
    inputs.add(&args.scene, "the scene file");
    if let Some(d) = &description {
        inputs.add_scene(&d.inputs());
    }
    if let Some(r) = &args.reference {
        inputs.add(r, "the --reference image");
    }
    let mut distinct = Distinct::default();
    for (frame, out) in &todo {
        let label = match frame {
            Some(f) if todo.len() > 1 => format!("frame {f}'s "),
            _ => String::new(),
        };
        for o in job.outputs(*frame, out)?.iter() {
            inputs.check(o)?;
            distinct.add(o, &label)?;
        }
    }
    job.progress = Arc::new(Progress::new(args.quiet, todo.len()));
    let mut load_seconds = loading.elapsed().as_secs_f64();

    for (index, (frame, out)) in todo.iter().enumerate() {
        if job.cancelled() {
            job.progress.clear();
            let what = frame.map(|f| format!("frame {f}")).unwrap_or_else(|| "rendering".into());
            return Err(job.aborted(format!("interrupted before {what}; no output written for it"), index));
        }
        job.progress.start_frame(index, *frame);
        // The first frame's time includes reading the scene.
        let wall = if index == 0 { loading } else { Instant::now() };
        let baking = Instant::now();
        let scene = match &description {
            Some(d) => d.bake(*frame),
            None => Err(Error::Internal("the scene was not loaded".into())),
        };
        if index + 1 == todo.len() {
            // The last frame: what only baking needed (the scene-time description,
            // the OBJ meshes in object space) goes before the accelerator is built.
            description = None;
        }
        let result = scene.and_then(|scene| {
            let seconds = std::mem::take(&mut load_seconds) + baking.elapsed().as_secs_f64();
            job.frame(index, *frame, scene, out, wall, seconds)
        });
        if let Err(e) = result {
            job.progress.clear();
            if let (Some(f), false) = (frame, matches!(e, Error::Aborted(_))) {
                super::note(&format!("staa: frame {f} failed ({index} of {} frames written before it)", job.count));
            }
            return Err(e);
        }
    }
    job.progress.finish();
    if job.framed && !args.quiet && job.count > 1 {
        super::note(&format!("staa: {} frames written in {:.2} s", job.count, start.elapsed().as_secs_f64()));
    }
    Ok(())
}

/// Visibility | shading sample counts side by side, each scaled to its maximum
/// (a one-pixel magenta column between them): the values, width and height.
fn heatmap_values(image: &Image) -> Result<(Vec<f32>, usize, usize)> {
    let (w, h) = (image.width, image.height);
    let (Some(vis), Some(shade)) =
        (image.channel(FrameChannel::SamplesVisibility.name()), image.channel(FrameChannel::SamplesShading.name()))
    else {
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
    Ok((values, width, h))
}

/// The EXR image of a render: its header attributes, and the frame's channels,
/// taken out of `out` (not copied).
fn to_image(scene: &Scene, accel_name: &str, out: &mut RenderOutput, frame: Option<u32>) -> Image {
    let s = &scene.settings;
    let channels = std::mem::take(&mut out.frame.channels);
    let f = &out.frame;
    let mut attributes = vec![
        ("staa.method".into(), AttrValue::Text(s.method.name().into())),
        ("staa.spp".into(), AttrValue::I32(scene.settings.samples_per_pixel() as i32)),
        ("staa.seed".into(), AttrValue::Text(s.seed.to_string())),
        ("staa.shutter".into(), AttrValue::Text(format!("{} {}", scene.shutter.open, scene.shutter.close))),
        ("staa.renderSeconds".into(), AttrValue::F32(out.stats.render_seconds as f32)),
        ("staa.accel".into(), AttrValue::Text(accel_name.into())),
        ("staa.version".into(), AttrValue::Text(env!("CARGO_PKG_VERSION").into())),
        // What the pixels depend on: `staa merge` refuses crops that differ in it.
        ("staa.fingerprint".into(), AttrValue::Text(scene.fingerprint())),
    ];
    if let Some(frame) = frame {
        // parse_frames keeps frames within i32.
        attributes.push(("staa.frame".into(), AttrValue::I32(frame as i32)));
    }
    let full = Window::new(0, 0, f.full_width as usize, f.full_height as usize);
    let window = Window::new(f.window.x0 as i32, f.window.y0 as i32, f.width() as usize, f.height() as usize);
    Image {
        width: f.width() as usize,
        height: f.height() as usize,
        channels: channels.into_iter().map(|(name, data)| Channel { name, data }).collect(),
        attributes,
        origin: (window.x, window.y),
        display: (window != full).then_some(full),
    }
}

#[allow(clippy::too_many_arguments)]
fn stats_json(
    scene: &Scene,
    accel: &dyn accel::Accel,
    out: &RenderOutput,
    frame: Option<u32>,
    measured_rmse: Option<f64>,
    wall: f64,
    load: f64,
    accel_seconds: f64,
    write: f64,
) -> String {
    let s = &scene.settings;
    let counters = serde_json::to_value(&out.stats.counters).unwrap_or_default();
    let build = accel.build_stats();
    let w = out.frame.window;
    // Target-error mode: the estimated RMSE over the rendered window.
    let estimated_rmse = out
        .stats
        .counters
        .analytic()
        .filter(|_| s.method == Method::Analytic && s.target_error > 0.0)
        .map(|c| (c.target_variance_sum / w.area().max(1) as f64).sqrt());
    let json = serde_json::json!({
        "wall_seconds": wall,
        "method": s.method.name(),
        "accel": accel.name(),
        "width": s.width,
        "height": s.height,
        "frame": frame,
        "window": [w.x0, w.y0, w.x1, w.y1],
        "samples_per_pixel": scene.settings.samples_per_pixel(),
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
        "slabs": accel.slabs().stats(),
        "target_error": (s.target_error > 0.0).then_some(s.target_error),
        "estimated_rmse": estimated_rmse,
        "measured_rmse": measured_rmse,
        "counters": counters,
    });
    serde_json::to_string_pretty(&json).unwrap_or_default() + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_syntax() {
        assert_eq!(parse_crop("0,0,64,32").unwrap(), Rect::new(0, 0, 64, 32));
        assert_eq!(parse_crop(" 3, 4 ,5,6 ").unwrap(), Rect::new(3, 4, 5, 6));
        for bad in ["", "1,2,3", "1,2,3,4,5", "a,0,1,1", "-1,0,1,1", "5,0,5,1", "6,0,5,1", "0,3,1,3", "0,0,1,1.5", "0,0,99999999999,1"] {
            match parse_crop(bad) {
                Err(Error::Invalid { message, .. }) => assert!(message.contains("--crop"), "{bad}: {message}"),
                other => panic!("{bad:?}: {other:?}"),
            }
        }
    }
}
