//! `staa bench`: run time against error, the paper's Fig. 5 ladder, accelerator
//! comparisons and scaling curves, measured in-process and written as tables
//! (Markdown, CSV, JSON) and log-log plots (PNG) into `docs/`.
//!
//! * **Reference.** Per scene and resolution, two stochastic renders of
//!   `reference_spp / 2` samples with different seeds, averaged. Their difference
//!   estimates the reference's own noise `σ_ref`, which is subtracted from every
//!   measured mean squared error (`rmse = sqrt(max(0, mse − σ_ref²))`; the raw value
//!   is reported too). Cached under `cache_dir` keyed by a hash of the scene file,
//!   the settings and the staa version, so a rerun renders it only once.
//! * **Timing.** Each configuration is rendered `repeats` times; the median of the
//!   tile loop's wall time is reported (scene loading and the accelerator build are
//!   the same for every method and reported apart). Machines are shared and noisy:
//!   compare ratios from one run, not absolute seconds across runs.
//! * **Time to error.** For a target RMSE, each method's Pareto front (lowest error
//!   for the time) is interpolated log-log; the ratio says how much longer the
//!   slower method needs.
//!
//! Nothing here is used by rendering; it only drives it (a module of the `staa`
//! binary, not of the library).

mod plot;
mod report;

use staa::accel;
use staa::output::{self, Channel, Image};
use staa::render::counters::AnalyticCounters;
use staa::render::{self, Frame, RenderOptions};
use staa::scene::{load_scene, load_scene_str, AccelKind, Method, Scene};
use staa::{Error, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;


/// What to run.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub scenes: Vec<PathBuf>,
    pub width: u32,
    pub height: u32,
    pub reference_spp: u32,
    pub repeats: usize,
    pub threads: Option<usize>,
    /// Where `BENCHMARKS.md` and `bench/` go.
    pub out_dir: PathBuf,
    pub cache_dir: PathBuf,
    pub target_rmse: f64,
    pub suites: Suites,
    /// Fewer configurations (for a smoke test of the command itself).
    pub quick: bool,
    /// The command line that produced the run, quoted in the report.
    pub command: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Suites {
    pub error: bool,
    pub ladder: bool,
    pub accel: bool,
    pub scaling: bool,
    /// The exact shortcuts on and off, and the cost of the AOVs.
    pub shortcuts: bool,
    /// Production-scale visibility: run time against error on generated heavy
    /// scenes (a 398k-triangle moving sphere, a 65k-triangle rotating and
    /// translating torus knot), and candidate efficiency (ideal / candidates)
    /// on those and the given scenes.
    pub heavy: bool,
}

/// One rendered configuration and what it measured.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Row {
    pub suite: String,
    pub scene: String,
    pub label: String,
    pub method: String,
    pub accel: String,
    pub settings: String,
    /// Median render (tile loop) seconds over the repeats.
    pub seconds: f64,
    pub seconds_min: f64,
    pub seconds_max: f64,
    /// RMSE against the reference with the reference's noise removed, and raw.
    pub rmse: Option<f64>,
    pub rmse_raw: Option<f64>,
    pub psnr: Option<f64>,
    /// [`Self::rmse`] of the values clamped to `[0, 1]`, as a viewer shows them
    /// (image and reference), the reference's noise removed.
    pub rmse_clamped: Option<f64>,
    pub visibility_per_nonbg_pixel: Option<f64>,
    pub shading_per_nonbg_pixel: Option<f64>,
    pub candidates_per_visibility_sample: Option<f64>,
    /// Candidates that reached the solver (root solves and static tests) per
    /// visibility sample.
    pub solved_per_visibility_sample: Option<f64>,
    /// Moving coverage solves that found no coverage, per visibility sample.
    pub empty_per_visibility_sample: Option<f64>,
    /// (Triangle, segment) entries that cover the sample at some shutter time,
    /// per visibility sample: what a perfect candidate stage would return
    /// (only for configurations that count it, else `None`).
    pub ideal_per_visibility_sample: Option<f64>,
    /// Visible spans per visibility sample.
    pub spans_per_visibility_sample: Option<f64>,
    /// Thread-seconds spent on AOVs.
    pub aov_seconds: f64,
    /// Free-form x value for scaling curves (resolution, triangles, ...).
    pub x: Option<f64>,
    pub triangles: usize,
    pub accel_build_seconds: f64,
}

/// A configuration to render: settings as scene-key overrides.
#[derive(Debug, Clone)]
struct Config {
    label: String,
    overrides: Vec<(String, String)>,
    accel: Option<AccelKind>,
    /// The exact shortcuts ([`RenderOptions::shortcuts`]).
    shortcuts: bool,
    /// Every AOV computed (else none beyond the scene's).
    all_aovs: bool,
    /// Count the ideal candidates ([`RenderOptions::count_ideal`]).
    count_ideal: bool,
}

/// Stochastic sampling at `spp` samples per pixel (rows "stochastic N spp").
fn stochastic(spp: u32) -> Config {
    cfg(&format!("stochastic {spp} spp"), &[("render.method", "\"stochastic\""), ("render.spp", &spp.to_string())])
}

/// The analytic method with `render.target_error = e` its only setting (rows
/// "analytic target E").
fn analytic_target(e: &str) -> Config {
    cfg(&format!("analytic target {e}"), &[("render.method", "\"analytic\""), ("render.target_error", e)])
}

fn cfg(label: &str, pairs: &[(&str, &str)]) -> Config {
    Config {
        label: label.to_string(),
        overrides: pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
        accel: None,
        shortcuts: true,
        all_aovs: false,
        count_ideal: false,
    }
}

/// A scene given by file or by text (generated scaling scenes).
#[derive(Debug, Clone)]
enum SceneSource {
    File(PathBuf),
    Text { name: String, text: String },
}

impl SceneSource {
    fn name(&self) -> String {
        match self {
            SceneSource::File(p) => p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
            SceneSource::Text { name, .. } => name.clone(),
        }
    }

    fn load(&self, overrides: &[(String, String)]) -> Result<Scene> {
        match self {
            SceneSource::File(p) => load_scene(p, overrides),
            SceneSource::Text { name, text } => load_scene_str(Path::new(&format!("{name}.toml")), text, overrides),
        }
    }

    fn content(&self) -> Result<String> {
        match self {
            SceneSource::File(p) => std::fs::read_to_string(p).map_err(|e| Error::io(p, e)),
            SceneSource::Text { text, .. } => Ok(text.clone()),
        }
    }
}

/// A rendered configuration, before comparison.
struct Measured {
    frame: Frame,
    seconds: Vec<f64>,
    counters: render::Counters,
    triangles: usize,
    accel_name: String,
    accel_build_seconds: f64,
    method: Method,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return f64::NAN;
    }
    s[s.len() / 2]
}

fn render_config(src: &SceneSource, base: &[(String, String)], config: &Config, opts: &BenchOptions) -> Result<Measured> {
    let mut overrides = base.to_vec();
    overrides.extend(config.overrides.iter().cloned());
    let mut scene = src.load(&overrides)?;
    if let Some(a) = config.accel {
        scene.settings.accel = a;
    }
    let t = Instant::now();
    let accel = accel::build_with(&scene, scene.settings.accel, config.shortcuts)?;
    let accel_build_seconds = t.elapsed().as_secs_f64();
    let aovs = if config.all_aovs {
        staa::scene::Aovs { depth: true, motion: true, id: true, coverage: true, samples: true, cryptomatte: false, cryptomatte_material: false, error: false }
    } else {
        staa::scene::Aovs::default()
    };
    let ropts = RenderOptions { threads: opts.threads, shortcuts: config.shortcuts, aovs, count_ideal: config.count_ideal, ..RenderOptions::default() };
    let mut seconds = Vec::new();
    let mut last = None;
    for _ in 0..opts.repeats.max(1) {
        let out = render::render(&scene, accel.as_ref(), &ropts)?;
        seconds.push(out.stats.render_seconds);
        last = Some(out);
    }
    let out = last.ok_or_else(|| Error::Internal("no render".into()))?;
    Ok(Measured {
        frame: out.frame,
        seconds,
        counters: out.stats.counters,
        triangles: scene.triangle_count(),
        accel_name: accel.name().to_string(),
        accel_build_seconds,
        method: scene.settings.method,
    })
}

fn rgb(frame: &Frame) -> Vec<f32> {
    let ch = |n: &str| frame.channel(n).unwrap_or(&[]);
    let (r, g, b) = (ch("R"), ch("G"), ch("B"));
    (0..r.len().min(g.len()).min(b.len())).flat_map(|i| [r[i], g[i], b[i]]).collect()
}

fn mse(a: &[f32], b: &[f32]) -> f64 {
    if a.len() != b.len() || a.is_empty() {
        return f64::NAN;
    }
    a.iter().zip(b).map(|(x, y)| ((x - y) as f64).powi(2)).sum::<f64>() / a.len() as f64
}

/// Values as a viewer shows them: clamped to `[0, 1]` (a few fireflies of a
/// specular highlight then cannot dominate an image's RMSE).
fn clamped(v: &[f32]) -> Vec<f32> {
    v.iter().map(|x| x.clamp(0.0, 1.0)).collect()
}

/// The averaged reference and its own mean squared noise, as rendered and
/// clamped to `[0, 1]` ([`clamped`]: the average of the two halves, clamped; the
/// noise from the two clamped halves).
struct Reference {
    rgb: Vec<f32>,
    noise_mse: f64,
    rgb_clamped: Vec<f32>,
    noise_mse_clamped: f64,
}

fn reference(src: &SceneSource, base: &[(String, String)], opts: &BenchOptions) -> Result<Reference> {
    let half = (opts.reference_spp / 2).max(1);
    let key = {
        let content = src.content()?;
        let words: Vec<u64> = content
            .bytes()
            .chain(format!("{base:?}|{half}|{}", env!("CARGO_PKG_VERSION")).bytes())
            .map(|b| b as u64)
            .collect();
        staa::math::sampling::hash(&words)
    };
    std::fs::create_dir_all(&opts.cache_dir).map_err(|e| Error::write(&opts.cache_dir, e))?;
    let mut halves = Vec::new();
    for seed in [1u64, 2] {
        let path = opts.cache_dir.join(format!("{}-{key:016x}-{seed}.exr", src.name()));
        let data = if path.exists() {
            let img = output::read_exr(&path)?;
            let ch = |n: &str| img.channel(n).map(|c| c.to_vec()).unwrap_or_default();
            let (r, g, b) = (ch("R"), ch("G"), ch("B"));
            (0..r.len()).flat_map(|i| [r[i], g[i], b[i]]).collect::<Vec<f32>>()
        } else {
            eprintln!("staa bench: rendering the reference {} ({half} spp, seed {seed})", src.name());
            let c = cfg("reference", &[("render.method", "\"stochastic\""), ("render.spp", &half.to_string()), ("render.seed", &seed.to_string())]);
            let m = render_config(src, base, &c, &BenchOptions { repeats: 1, ..opts.clone() })?;
            let f = &m.frame;
            let mut img = Image::new(f.width() as usize, f.height() as usize);
            img.channels = ["R", "G", "B"]
                .iter()
                .map(|n| Channel { name: n.to_string(), data: f.channel(n).unwrap_or(&[]).to_vec() })
                .collect();
            output::write_exr(&path, &img)?;
            rgb(f)
        };
        halves.push(data);
    }
    let rgb: Vec<f32> = halves[0].iter().zip(&halves[1]).map(|(a, b)| 0.5 * (a + b)).collect();
    // mse(r1, r2) = 2 σ_half²; the mean of the two has σ² = σ_half² / 2.
    let noise_mse = mse(&halves[0], &halves[1]) / 4.0;
    let noise_mse_clamped = mse(&clamped(&halves[0]), &clamped(&halves[1])) / 4.0;
    Ok(Reference { rgb_clamped: clamped(&rgb), rgb, noise_mse, noise_mse_clamped })
}

fn row(suite: &str, scene: &str, config: &Config, m: &Measured, r: Option<&Reference>, x: Option<f64>) -> Row {
    let c = m.counters.analytic();
    // A ratio of two of the analytic method's counts (`None` for the others).
    let per = |num: fn(&AnalyticCounters) -> u64, den: fn(&AnalyticCounters) -> u64| {
        c.and_then(|c| (den(c) > 0).then(|| num(c) as f64 / den(c) as f64))
    };
    let (rmse, rmse_raw, psnr, rmse_clamped) = match r {
        Some(r) => {
            let image = rgb(&m.frame);
            let raw = mse(&image, &r.rgb);
            let corrected = (raw - r.noise_mse).max(0.0);
            let clamped = (mse(&clamped(&image), &r.rgb_clamped) - r.noise_mse_clamped).max(0.0);
            let psnr = if corrected > 0.0 { -10.0 * corrected.log10() } else { f64::INFINITY };
            (Some(corrected.sqrt()), Some(raw.sqrt()), Some(psnr), Some(clamped.sqrt()))
        }
        None => (None, None, None, None),
    };
    Row {
        suite: suite.to_string(),
        scene: scene.to_string(),
        label: config.label.clone(),
        method: m.method.name().to_string(),
        accel: m.accel_name.clone(),
        settings: config.overrides.iter().map(|(k, v)| format!("{}={}", k.trim_start_matches("render."), v.trim_matches('"'))).collect::<Vec<_>>().join(" "),
        seconds: median(&m.seconds),
        seconds_min: m.seconds.iter().cloned().fold(f64::INFINITY, f64::min),
        seconds_max: m.seconds.iter().cloned().fold(0.0, f64::max),
        rmse,
        rmse_raw,
        psnr,
        rmse_clamped,
        visibility_per_nonbg_pixel: per(|c| c.nonbg_visibility_samples, |c| c.nonbg_pixels),
        shading_per_nonbg_pixel: per(|c| c.nonbg_shading_samples, |c| c.nonbg_pixels),
        candidates_per_visibility_sample: per(|c| c.candidates, |c| c.visibility_samples),
        solved_per_visibility_sample: per(|c| c.moving_coverage_solves + c.static_coverage_tests, |c| c.visibility_samples),
        empty_per_visibility_sample: per(|c| c.empty_coverage_solves, |c| c.visibility_samples),
        ideal_per_visibility_sample: if config.count_ideal { per(|c| c.ideal_candidates, |c| c.visibility_samples) } else { None },
        spans_per_visibility_sample: per(|c| c.visible_spans, |c| c.visibility_samples),
        aov_seconds: m.counters.aov_seconds(),
        x,
        triangles: m.triangles,
        accel_build_seconds: m.accel_build_seconds,
    }
}

/// `(key, TOML value)` settings applied over a scene's own.
type Overrides = Vec<(String, String)>;

fn res_overrides(w: u32, h: u32) -> Overrides {
    vec![("render.width".into(), w.to_string()), ("render.height".into(), h.to_string())]
}

/// An analytic configuration: initial visibility positions `v`, temporal
/// shading samples `s`, extra visibility positions `va`, extra spatial shading
/// positions `sa`, temporal samples `st` where shading varies in time (0: off).
fn analytic(label: &str, v: u32, s: u32, va: u32, sa: u32, st: u32) -> Config {
    cfg(
        label,
        &[
            ("render.method", "\"analytic\""),
            ("render.visibility_samples", &v.to_string()),
            ("render.shading_samples", &s.to_string()),
            ("render.visibility_adaptive", &va.to_string()),
            ("render.shading_adaptive", &sa.to_string()),
            ("render.shading_samples_adaptive", &st.to_string()),
        ],
    )
}

/// The error-vs-time sweep of one scene: the stochastic spp ladder, non-adaptive
/// analytic settings dense enough for a fair Pareto front, and adaptive ones
/// (visibility and shading adaptivity, the latter in space and in time) from
/// the cheapest to beyond the largest non-adaptive budget but the last. One set
/// for every scene: which adaptive settings suit a scene shows in its front.
fn error_configs(quick: bool) -> Vec<Config> {
    let mut v = Vec::new();
    let spps: &[u32] = if quick { &[4, 16] } else { &[4, 16, 64, 256, 1024] };
    for &spp in spps {
        v.push(stochastic(spp));
    }
    // Target-error mode: render.target_error the only setting.
    let targets: &[&str] = if quick { &["0.008"] } else { &["0.008", "0.004", "0.002", "0.001"] };
    for e in targets {
        v.push(analytic_target(e));
    }
    v.push(analytic("analytic 1v 1s", 1, 1, 0, 0, 0));
    v.push(analytic("analytic 1v+8 8s 64t", 1, 8, 8, 0, 64));
    if !quick {
        v.push(analytic("analytic 1v 6s", 1, 6, 0, 0, 0));
        v.push(analytic("analytic 2v 8s", 2, 8, 0, 0, 0));
        v.push(analytic("analytic 4v 8s", 4, 8, 0, 0, 0));
        v.push(analytic("analytic 8v 8s", 8, 8, 0, 0, 0));
        v.push(analytic("analytic 16v 8s", 16, 8, 0, 0, 0));
        v.push(analytic("analytic 64v 8s", 64, 8, 0, 0, 0));
        v.push(analytic("analytic 1v+8 8s +8sh 32t", 1, 8, 8, 8, 32));
        v.push(analytic("analytic 2v+4 8s 32t", 2, 8, 4, 0, 32));
        v.push(analytic("analytic 2v+8 8s +32sh 32t", 2, 8, 8, 32, 32));
        v.push(analytic("analytic 2v+16 8s +16sh 64t", 2, 8, 16, 16, 64));
        v.push(analytic("analytic 4v+16 8s +16sh 64t", 4, 8, 16, 16, 64));
        v.push(analytic("analytic 8v+8 8s +32sh", 8, 8, 8, 32, 0));
        v.push(analytic("analytic 16v+8 8s +32sh", 16, 8, 8, 32, 0));
    }
    v
}

/// The paper's Fig. 5 ladder (a)–(f).
fn ladder_configs() -> Vec<Config> {
    let anal = |label: &str, v: u32, s: u32, va: u32, sa: u32| analytic(label, v, s, va, sa, 0);
    vec![
        cfg("(a) instantaneous", &[("render.method", "\"instantaneous\""), ("render.spp", "1")]),
        anal("(b) 1 vis, 1 temporal shading, no adaptivity", 1, 1, 0, 0),
        anal("(c) adaptive visibility 1+8", 1, 1, 8, 0),
        anal("(d) as (c), 6 temporal shading", 1, 6, 8, 0),
        anal("(e) as (d), adaptive shading up to 16", 1, 6, 8, 16),
        anal("(f) 16 spatial × 6 temporal, no adaptivity", 16, 6, 0, 0),
    ]
}

/// Runs the suites and writes the report. Returns every row.
pub fn run(opts: &BenchOptions) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    let base = res_overrides(opts.width, opts.height);
    let plots_dir = opts.out_dir.join("bench");
    std::fs::create_dir_all(&plots_dir).map_err(|e| Error::write(&plots_dir, e))?;
    let sources: Vec<SceneSource> = opts.scenes.iter().cloned().map(SceneSource::File).collect();
    let mut references = Vec::new();
    if opts.suites.error || opts.suites.ladder {
        for src in &sources {
            references.push(reference(src, &base, opts)?);
        }
    }
    if opts.suites.error {
        for (src, r) in sources.iter().zip(&references) {
            for c in error_configs(opts.quick) {
                eprintln!("staa bench: {} — {}", src.name(), c.label);
                let m = render_config(src, &base, &c, opts)?;
                rows.push(row("error", &src.name(), &c, &m, Some(r), None));
            }
        }
    }
    if opts.suites.ladder {
        for (src, r) in sources.iter().zip(&references) {
            for c in ladder_configs() {
                eprintln!("staa bench: ladder {} — {}", src.name(), c.label);
                let m = render_config(src, &base, &c, opts)?;
                rows.push(row("ladder", &src.name(), &c, &m, Some(r), None));
            }
        }
    }
    if opts.suites.accel {
        rows.extend(accel_suite(&sources, &base, opts)?);
    }
    if opts.suites.scaling {
        rows.extend(scaling_suite(opts)?);
    }
    if opts.suites.shortcuts {
        rows.extend(shortcuts_suite(&sources, &base, opts)?);
    }
    if opts.suites.heavy {
        rows.extend(heavy_suite(&sources, &base, opts)?);
    }
    report::write(opts, &rows)?;
    Ok(rows)
}

/// The accelerators available in this build.
pub fn accelerators() -> Vec<AccelKind> {
    let mut v = Vec::new();
    if cfg!(feature = "embree") {
        v.push(AccelKind::Embree);
    }
    v.push(AccelKind::Bvh);
    v
}

/// The given scenes and the 100k-triangle moving sphere.
fn with_moving_sphere(sources: &[SceneSource]) -> Vec<SceneSource> {
    let mut v = sources.to_vec();
    v.push(SceneSource::Text { name: "moving_sphere_100k".into(), text: sphere_scene(158, 316, 1.0, 1) });
    v
}

/// Whether two channels hold the same floats, bit for bit.
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

fn accel_suite(sources: &[SceneSource], base: &[(String, String)], opts: &BenchOptions) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    let sources = with_moving_sphere(sources);
    for src in &sources {
        let configs = [
            cfg("analytic default", &[("render.method", "\"analytic\"")]),
            cfg("stochastic 16 spp", &[("render.method", "\"stochastic\""), ("render.spp", "16")]),
        ];
        for c in configs {
            let mut frames = Vec::new();
            for a in accelerators() {
                let c = Config { accel: Some(a), label: format!("{} ({})", c.label, accel_name(a)), ..c.clone() };
                eprintln!("staa bench: accel {} — {}", src.name(), c.label);
                let m = render_config(src, base, &c, opts)?;
                rows.push(row("accel", &src.name(), &c, &m, None, None));
                frames.push(m.frame);
            }
            if frames.len() == 2 && c.label.starts_with("analytic") {
                let identical = frames[0].channels.iter().zip(&frames[1].channels).all(|(a, b)| a.0 == b.0 && same_bits(&a.1, &b.1));
                if !identical {
                    return Err(Error::Internal(format!("{}: analytic images differ between accelerators", src.name())));
                }
            }
        }
    }
    Ok(rows)
}

/// The exact shortcuts measured: each scene rendered analytic with them on and
/// off (the images must agree: coverage `A` bit for bit, colour to 1e-5, the
/// rounding of the static and moving solver paths), and with every AOV against
/// none. Rows `"shortcuts on"`, `"shortcuts off"`, `"all AOVs"`. At the fixed
/// default counts (`render.target_error = 0`): in target-error mode that rounding
/// moves the estimate across the target here and there, and with it where a pixel
/// stops, so the images could not be compared.
fn shortcuts_suite(sources: &[SceneSource], base: &[(String, String)], opts: &BenchOptions) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    let sources = with_moving_sphere(sources);
    let analytic = [("render.method", "\"analytic\""), ("render.target_error", "0")];
    for src in &sources {
        let on = cfg("shortcuts on", &analytic);
        let off = Config { label: "shortcuts off".into(), shortcuts: false, ..on.clone() };
        let aovs = Config { label: "all AOVs".into(), all_aovs: true, ..on.clone() };
        let mut frames = Vec::new();
        for c in [on, off, aovs] {
            eprintln!("staa bench: shortcuts {} — {}", src.name(), c.label);
            let m = render_config(src, base, &c, opts)?;
            rows.push(row("shortcuts", &src.name(), &c, &m, None, None));
            frames.push(m.frame);
        }
        let (a, b) = (&frames[0], &frames[1]);
        let colour = rgb(a);
        let worst = colour.iter().zip(rgb(b)).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        let same_a = a.channel("A").zip(b.channel("A")).is_some_and(|(x, y)| same_bits(x, y));
        if !(worst <= 1e-5) || !same_a {
            return Err(Error::Internal(format!("{}: the shortcuts changed the image (colour by {worst}, coverage identical: {same_a})", src.name())));
        }
        if !same_bits(&colour, &rgb(&frames[2])) {
            return Err(Error::Internal(format!("{}: asking for AOVs changed the colour", src.name())));
        }
    }
    // A scene where nothing moves: what the analytic method costs beyond an
    // instantaneous render with as many samples per pixel, when there is no motion
    // to solve (the same fixed positions, no adaptivity).
    let still = SceneSource::Text { name: STILL_SCENE.into(), text: sphere_scene(32, 64, 0.0, 1) };
    let configs = [
        cfg(
            STILL_ANALYTIC,
            &[
                ("render.method", "\"analytic\""),
                ("render.visibility_samples", "4"),
                ("render.visibility_adaptive", "0"),
                ("render.shading_adaptive", "0"),
                ("render.shading_samples_adaptive", "0"),
            ],
        ),
        cfg(STILL_INSTANT, &[("render.method", "\"instantaneous\""), ("render.spp", "4")]),
    ];
    for c in configs {
        eprintln!("staa bench: shortcuts {} — {}", still.name(), c.label);
        let m = render_config(&still, base, &c, opts)?;
        rows.push(row("shortcuts", &still.name(), &c, &m, None, None));
    }
    Ok(rows)
}

/// The shortcuts suite's scene where nothing moves (a sphere of 4k triangles in
/// front of the backdrop) and its two configurations.
pub(crate) const STILL_SCENE: &str = "static_sphere";
pub(crate) const STILL_ANALYTIC: &str = "analytic, 4 positions, no adaptivity";
pub(crate) const STILL_INSTANT: &str = "instantaneous 4 spp";

pub fn accel_name(a: AccelKind) -> &'static str {
    match a {
        AccelKind::Embree => "embree",
        AccelKind::Bvh => "bvh",
        AccelKind::BruteForce => "brute",
    }
}

/// A generated bench scene: `object` (its `[materials.grey]` line given by
/// `grey`) under a sun, in front of a checkered backdrop, seen from z = 4.
fn backdrop_scene(grey: &str, object: &str) -> String {
    format!(
        r#"
[render]
method = "analytic"
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
[materials.grey]
{grey}
[materials.wall]
albedo = {{ checker = {{ cell = 0.5, offset = [4, 4], even = 0.7, odd = 0.3 }} }}
[[objects]]
name = "backdrop"
shape = {{ quad = {{ size = [8, 8] }} }}
material = "wall"
[[objects.keys]]
time = 0
translate = [0, 0, -2]
{object}
[[lights]]
type = "sun"
direction = [1, 1, 2]
irradiance = 3.141592653589793
"#
    )
}

/// A UV sphere of `rings × sectors × 2` triangles translating by `motion` radii
/// over the shutter, with `segments` motion segments, in front of a backdrop.
fn sphere_scene(rings: u32, sectors: u32, motion: f64, segments: u32) -> String {
    let (x0, x1) = (-motion / 2.0, motion / 2.0);
    backdrop_scene(
        "albedo = 0.6",
        &format!(
            r#"[[objects]]
name = "sphere"
shape = {{ sphere = {{ radius = 1, rings = {rings}, sectors = {sectors} }} }}
material = "grey"
motion_segments = {segments}
[[objects.keys]]
time = 0
translate = [{x0}, 0, 0]
[[objects.keys]]
time = 1
translate = [{x1}, 0, 0]"#
        ),
    )
}

/// A `(2, 3)` torus knot tube of `along × around × 2` triangles (wound outwards,
/// closed), as OBJ text: centre curve `((2 + cos 3φ) cos 2φ, (2 + cos 3φ) sin 2φ,
/// sin 3φ) / 2`, tube radius 0.18.
fn torus_knot_obj(along: u32, around: u32) -> String {
    use glam::DVec3;
    use std::fmt::Write as _;
    let c = |phi: f64| DVec3::new((2.0 + (3.0 * phi).cos()) * (2.0 * phi).cos(), (2.0 + (3.0 * phi).cos()) * (2.0 * phi).sin(), (3.0 * phi).sin()) * 0.5;
    let tau = std::f64::consts::TAU;
    let h = 1e-4;
    let mut out = String::from("# (2, 3) torus knot, generated by staa bench\n");
    for i in 0..along {
        let phi = tau * i as f64 / along as f64;
        let p = c(phi);
        let t = (c(phi + h) - c(phi - h)).normalize();
        let acc = c(phi + h) - 2.0 * p + c(phi - h);
        let b = t.cross(acc).normalize();
        let n = b.cross(t);
        for j in 0..around {
            let th = tau * j as f64 / around as f64;
            let q = p + (n * th.cos() + b * th.sin()) * 0.18;
            let _ = writeln!(out, "v {:.9} {:.9} {:.9}", q.x, q.y, q.z);
        }
    }
    // (t, n, b) is right-handed, so the quad a b c d (along, then around) has
    // normal t × ∂/∂θ = −radial: listing it a d c b winds it outwards.
    let idx = |i: u32, j: u32| (i % along) * around + (j % around) + 1;
    for i in 0..along {
        for j in 0..around {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            let _ = writeln!(out, "f {a} {c} {b}\nf {a} {d} {c}");
        }
    }
    out
}

/// The torus knot of [`torus_knot_obj`] in `obj`, turning 540° about a tilted
/// axis while it slides a third of the frame, with 24 motion segments, in front of
/// a checkered backdrop.
fn knot_scene(obj: &Path) -> String {
    let path = obj.to_string_lossy().replace('\\', "\\\\").replace('"', "\\\"");
    backdrop_scene(
        "albedo = 0.6\nspecular = { color = 0.2, exponent = 20 }",
        &format!(
            r#"[[objects]]
name = "knot"
shape = {{ mesh = "{path}" }}
material = "grey"
motion_segments = 24
[[objects.keys]]
time = 0
translate = [-0.4, -0.1, 0]
rotate = {{ axis = [0.3, 1, 0.2], angle = 0 }}
[[objects.keys]]
time = 1
translate = [0.4, 0.1, 0.3]
rotate = {{ axis = [0.3, 1, 0.2], angle = 540 }}"#
        ),
    )
}

/// The production stress scene (`scenes/stress`), generated once into the cache
/// folder by its own script (`python3 stress/generate.py` beside the first scene
/// given, else `scenes/stress/generate.py`), at `scale` (1: the 1.03M-triangle
/// frame; the quick run takes a small one). `None`, with a note on stderr, where
/// the script or `python3` is missing or fails: the other heavy scenes still run.
fn stress_source(opts: &BenchOptions, scale: f64) -> Option<SceneSource> {
    let script = opts
        .scenes
        .iter()
        .filter_map(|p| p.parent().map(|d| d.join("stress").join("generate.py")))
        .chain([PathBuf::from("scenes/stress/generate.py")])
        .find(|p| p.is_file());
    let Some(script) = script else {
        eprintln!("staa bench: heavy: no stress/generate.py beside the scenes nor in scenes/: the stress scene is left out");
        return None;
    };
    let dir = opts.cache_dir.join(format!("stress-scale-{scale}"));
    let scene = dir.join("stress.toml");
    if !scene.is_file() {
        // Into a fresh folder first, renamed when complete: an interrupted run
        // leaves no half-written scene behind.
        let tmp = opts.cache_dir.join(format!("stress-scale-{scale}.tmp"));
        let _ = std::fs::remove_dir_all(&tmp);
        eprintln!("staa bench: generating the stress scene (scale {scale}) with {}", script.display());
        let status = std::process::Command::new("python3")
            .arg(&script)
            .arg("--out")
            .arg(&tmp)
            .arg("--scale")
            .arg(scale.to_string())
            .stdout(std::process::Stdio::null())
            .status();
        let renamed = match status {
            Ok(s) if s.success() => {
                // A folder without its scene (a run of an older layout) goes first.
                let _ = std::fs::remove_dir_all(&dir);
                std::fs::rename(&tmp, &dir).map_err(|e| e.to_string())
            }
            Ok(s) => Err(format!("it exited with {s}")),
            Err(e) => Err(format!("python3: {e}")),
        };
        if let Err(why) = renamed {
            eprintln!("staa bench: heavy: generating the stress scene failed ({why}): it is left out");
            return None;
        }
    }
    Some(SceneSource::File(scene))
}

/// The generated heavy scenes, each with its resolution: the 398k-triangle
/// moving sphere and the rotating torus knot (its OBJ written once into the
/// cache folder) at the bench's resolution, and the stress scene at 480 × 270
/// ([`stress_source`]; quick: a small one at 48 × 27).
fn heavy_sources(opts: &BenchOptions) -> Result<Vec<(SceneSource, Overrides)>> {
    let ((rings, sectors), (along, around)) = if opts.quick { ((32, 64), (64, 16)) } else { ((316, 632), (512, 64)) };
    let tris = |a: u32, b: u32| 2 * a * b;
    let obj = opts.cache_dir.join(format!("torus_knot_{}_outward.obj", tris(along, around)));
    if !obj.exists() {
        std::fs::create_dir_all(&opts.cache_dir).map_err(|e| Error::write(&opts.cache_dir, e))?;
        let tmp = obj.with_extension("obj.tmp");
        std::fs::write(&tmp, torus_knot_obj(along, around)).map_err(|e| Error::write(&tmp, e))?;
        std::fs::rename(&tmp, &obj).map_err(|e| Error::write(&obj, e))?;
    }
    let res = res_overrides(opts.width, opts.height);
    let mut out = vec![
        (SceneSource::Text { name: format!("moving_sphere_{}k", tris(rings, sectors) / 1000), text: sphere_scene(rings, sectors, 1.0, 1) }, res.clone()),
        (SceneSource::Text { name: format!("rotating_knot_{}k", tris(along, around) / 1000), text: knot_scene(&obj) }, res),
    ];
    let (scale, w, h) = if opts.quick { (0.02, 48, 27) } else { (1.0, 480, 270) };
    if let Some(stress) = stress_source(opts, scale) {
        out.push((stress, res_overrides(w, h)));
    }
    Ok(out)
}

/// Run time against error on the heavy scenes (rows of the `error` suite, so
/// they join its table and plots), and candidate efficiency — ideal /
/// candidates, by an extra exact solve of every candidate — of the default
/// analytic settings on the given scenes and the heavy ones (`efficiency` rows).
fn heavy_suite(sources: &[SceneSource], base: &[(String, String)], opts: &BenchOptions) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    let heavy = heavy_sources(opts)?;
    let mut configs: Vec<Config> = if opts.quick { vec![stochastic(4)] } else { [4, 16, 64, 256].map(stochastic).to_vec() };
    configs.push(cfg("analytic default", &[("render.method", "\"analytic\"")]));
    if !opts.quick {
        // Looser error targets than the default's: the analytic front at the
        // errors stochastic 16–64 spp reach (on the stress scene the front crosses
        // stochastic's there, docs/BENCHMARKS.md).
        for e in ["0.02", "0.01"] {
            configs.push(analytic_target(e));
        }
        configs.push(analytic("analytic 2v 8s", 2, 8, 0, 0, 0));
        configs.push(analytic("analytic 4v 8s", 4, 8, 0, 0, 0));
        configs.push(analytic("analytic 1v+8 8s 64t", 1, 8, 8, 0, 64));
    }
    for (src, res) in &heavy {
        let r = reference(src, res, opts)?;
        for c in &configs {
            eprintln!("staa bench: heavy {} — {}", src.name(), c.label);
            let m = render_config(src, res, c, opts)?;
            rows.push(row("error", &src.name(), c, &m, Some(&r), None));
        }
    }
    let ideal = Config { count_ideal: true, ..cfg("analytic default", &[("render.method", "\"analytic\"")]) };
    for (src, res) in sources.iter().map(|s| (s, base)).chain(heavy.iter().map(|(s, r)| (s, r.as_slice()))) {
        eprintln!("staa bench: candidate efficiency {}", src.name());
        let m = render_config(src, res, &ideal, &BenchOptions { repeats: 1, ..opts.clone() })?;
        rows.push(row("efficiency", &src.name(), &ideal, &m, None, None));
    }
    Ok(rows)
}

fn scaling_suite(opts: &BenchOptions) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    let analytic = cfg("analytic default", &[("render.method", "\"analytic\"")]);
    let stochastic = cfg("stochastic 16 spp", &[("render.method", "\"stochastic\""), ("render.spp", "16")]);
    let quick = opts.quick;
    // Resolution, on checker_fall when it is among the scenes.
    if let Some(cf) = opts.scenes.iter().find(|p| p.to_string_lossy().contains("checker_fall")) {
        let src = SceneSource::File(cf.clone());
        let sizes: &[u32] = if quick { &[64, 128] } else { &[128, 256, 512, 1024] };
        for &n in sizes {
            for c in [&analytic, &stochastic] {
                eprintln!("staa bench: scaling resolution {n} — {}", c.label);
                let m = render_config(&src, &res_overrides(n, n), c, opts)?;
                rows.push(row("scaling-resolution", "checker_fall", c, &m, None, Some((n * n) as f64)));
            }
        }
    }
    let res = res_overrides(opts.width, opts.height);
    // Triangle count: the moving sphere at several tessellations.
    let tess: &[(u32, u32)] = if quick { &[(16, 32), (32, 64)] } else { &[(16, 32), (45, 90), (90, 180), (158, 316), (316, 632)] };
    for &(r, s) in tess {
        let src = SceneSource::Text { name: format!("sphere_{}", r * s * 2), text: sphere_scene(r, s, 1.0, 1) };
        for c in [&analytic, &stochastic] {
            eprintln!("staa bench: scaling triangles {} — {}", r * s * 2, c.label);
            let m = render_config(&src, &res, c, opts)?;
            let tris = m.triangles as f64;
            rows.push(row("scaling-triangles", &src.name(), c, &m, None, Some(tris)));
        }
    }
    // Motion length: how far the sphere travels (in radii).
    let motions: &[f64] = if quick { &[0.0, 1.0] } else { &[0.0, 0.125, 0.5, 1.0, 2.0, 4.0] };
    for &mo in motions {
        let src = SceneSource::Text { name: format!("sphere_motion_{mo}"), text: sphere_scene(90, 180, mo, 1) };
        for c in [&analytic, &stochastic] {
            eprintln!("staa bench: scaling motion {mo} — {}", c.label);
            let m = render_config(&src, &res, c, opts)?;
            rows.push(row("scaling-motion", &src.name(), c, &m, None, Some(mo)));
        }
    }
    // Motion segments: door_swing with 1..64 segments.
    if let Some(door) = opts.scenes.iter().find(|p| p.to_string_lossy().contains("door_swing")) {
        let src = SceneSource::File(door.clone());
        let segs: &[u32] = if quick { &[1, 4] } else { &[1, 4, 16, 32, 64] };
        for &k in segs {
            for c in [&analytic, &stochastic] {
                let mut c = c.clone();
                c.overrides.push(("objects.1.motion_segments".into(), k.to_string()));
                eprintln!("staa bench: scaling segments {k} — {}", c.label);
                let m = render_config(&src, &res, &c, opts)?;
                rows.push(row("scaling-segments", "door_swing", &c, &m, None, Some(k as f64)));
            }
        }
    }
    Ok(rows)
}

/// The Pareto front of `(seconds, rmse)` points: sorted by time, each strictly
/// better in error than every faster one.
pub fn pareto(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = points.iter().copied().filter(|(t, e)| t.is_finite() && e.is_finite() && *t > 0.0).collect();
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut front: Vec<(f64, f64)> = Vec::new();
    for q in p {
        if front.last().is_none_or(|l| q.1 < l.1) {
            front.push(q);
        }
    }
    front
}

/// Time at which the front reaches `target` error, interpolated log-log between
/// the two points that bracket it; `None` when the front never gets there.
pub fn time_to_error(front: &[(f64, f64)], target: f64) -> Option<f64> {
    if let Some(first) = front.first() {
        if first.1 <= target {
            return Some(first.0);
        }
    }
    for w in front.windows(2) {
        let ((t0, e0), (t1, e1)) = (w[0], w[1]);
        if e0 > target && e1 <= target && e1 > 0.0 {
            let f = (target.ln() - e0.ln()) / (e1.ln() - e0.ln());
            return Some((t0.ln() + f * (t1.ln() - t0.ln())).exp());
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pareto_keeps_only_improving_points() {
        let f = pareto(&[(1.0, 0.1), (2.0, 0.2), (3.0, 0.05), (0.5, 0.3), (4.0, f64::NAN)]);
        assert_eq!(f, vec![(0.5, 0.3), (1.0, 0.1), (3.0, 0.05)]);
    }

    #[test]
    fn time_to_error_interpolates_log_log() {
        // rmse ∝ t^-1/2: from (1, 0.1) to (4, 0.05); 0.0707 is reached at t = 2.
        let t = time_to_error(&[(1.0, 0.1), (4.0, 0.05)], 0.1 / 2f64.sqrt()).unwrap();
        assert!((t - 2.0).abs() < 1e-9, "{t}");
        assert_eq!(time_to_error(&[(1.0, 0.1)], 0.01), None);
        assert_eq!(time_to_error(&[(1.0, 0.001)], 0.01), Some(1.0));
    }

    #[test]
    fn median_of_odd_and_even() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 3.0);
    }

    /// The knot tube is closed and wound outwards: its signed volume (sum of
    /// `a · (b × c)` / 6 over the faces) is positive and close to the tube's
    /// `π r² L`, so the front-faces-only shortcut culls its inner side.
    #[test]
    fn torus_knot_is_closed_and_wound_outwards() {
        use glam::DVec3;
        let text = torus_knot_obj(128, 16);
        let mut v = Vec::new();
        let mut volume = 0.0;
        let mut edges = std::collections::HashMap::<(usize, usize), i32>::new();
        for line in text.lines() {
            let w: Vec<&str> = line.split_whitespace().collect();
            match w.first() {
                Some(&"v") => v.push(DVec3::new(w[1].parse().unwrap(), w[2].parse().unwrap(), w[3].parse().unwrap())),
                Some(&"f") => {
                    let f: Vec<usize> = w[1..].iter().map(|x| x.parse::<usize>().unwrap() - 1).collect();
                    volume += v[f[0]].dot(v[f[1]].cross(v[f[2]])) / 6.0;
                    for k in 0..3 {
                        *edges.entry((f[k], f[(k + 1) % 3])).or_default() += 1;
                    }
                }
                _ => {}
            }
        }
        // Closed and consistently oriented: every directed edge once, its reverse once.
        assert!(edges.iter().all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1)));
        // Centre curve length, by fine sampling.
        let c = |phi: f64| DVec3::new((2.0 + (3.0 * phi).cos()) * (2.0 * phi).cos(), (2.0 + (3.0 * phi).cos()) * (2.0 * phi).sin(), (3.0 * phi).sin()) * 0.5;
        let n = 100_000;
        let length: f64 = (0..n).map(|i| (c(std::f64::consts::TAU * (i + 1) as f64 / n as f64) - c(std::f64::consts::TAU * i as f64 / n as f64)).length()).sum();
        let tube = std::f64::consts::PI * 0.18 * 0.18 * length;
        assert!(volume > 0.9 * tube && volume < 1.05 * tube, "signed volume {volume}, tube {tube}");
    }
}
