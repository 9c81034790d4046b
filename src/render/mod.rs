//! Rendering: the tile scheduler, the methods, shading and reconstruction.
//!
//! * [`film`] — samples, regions, the spatial-filter reconstruction and the output
//!   channels ([`Channel`]).
//! * [`counters`] — what each method counts, as types ([`Counters`]).
//! * [`camera`] — primary ray directions.
//! * [`shade`] — surface points and direct lighting, shared by all methods.
//! * [`stochastic`] — distributed ray tracing in `(x, y, t)` and the
//!   instantaneous method.
//! * [`analytic`] — the paper's method; [`adaptive`] its refinement decisions,
//!   [`closest`] where a borrowed visible list is shaded.
//!
//! Parallelism lives only here, at the tile level: each tile asks its method for
//! the samples of the tile grown by the filter's apron (recomputing apron samples
//! rather than sharing them, which keeps memory bounded per tile), reconstructs its
//! own pixels and writes them into the frame. Since every sample is a pure function
//! of `(seed, pixel, index, dimension)`, the frame is bit-identical for any thread
//! count, tile size or crop window.

pub mod adaptive;
pub mod analytic;
pub mod camera;
pub mod closest;
pub mod counters;
pub mod film;
pub mod patches;
pub mod shade;
pub mod shadow_plan;
pub mod stochastic;
pub mod visibility;

pub use counters::Counters;
pub use film::{Channel, CryptoLayer};

use crate::accel::Accel;
use crate::math::filter::Spatial;
use crate::scene::{Aovs, Method, Scene};
use crate::{Error, Result};
use counters::Merge;
use film::{CryptoLayer as Layer, PixelValue, Rect, RegionSamples};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// What a method must provide: the samples of every pixel of a region.
pub trait RegionSampler: Sync {
    /// What the method counts (merged over tiles by summation).
    type Counters: Merge + Default + Send;

    /// Fills the samples of every pixel of `region` (a tile grown by the filter's
    /// apron). `core` is the tile itself: per-pixel statistics count only its
    /// pixels, so totals do not depend on the tiling.
    fn sample_region(&self, region: Rect, core: Rect, out: &mut RegionSamples, counters: &mut Self::Counters);
}

/// How to run a render (what is not part of the scene).
pub struct RenderOptions {
    /// Worker threads; `None` = all cores.
    pub threads: Option<usize>,
    /// Pixel window of the full frame to render; `None` = the whole frame.
    pub crop: Option<Rect>,
    /// Output variables beyond `R, G, B, A, Z`.
    pub aovs: Aovs,
    /// Set to stop the render early (SIGINT/SIGTERM); the render then fails with
    /// [`Error::Aborted`].
    pub cancel: Option<Arc<AtomicBool>>,
    /// Called with `(tiles done, tiles total)` after every tile.
    pub progress: Option<Box<dyn Fn(usize, usize) + Sync + Send>>,
    /// Use the exact shortcuts (static geometry, time-constant shading). They
    /// never change the image; off only to measure or test exactly that.
    pub shortcuts: bool,
    /// The frame number of a frame list, named when the render is interrupted.
    pub frame: Option<u32>,
    /// Count, per visibility sample, the triangles that cover it at some shutter
    /// time (the analytic method's `ideal_candidates`, what a perfect candidate
    /// stage would return): an extra exact solve of every candidate, for
    /// measuring candidate efficiency only. Does not change the image.
    pub count_ideal: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            threads: None,
            crop: None,
            aovs: Aovs::default(),
            cancel: None,
            progress: None,
            shortcuts: true,
            frame: None,
            count_ideal: false,
        }
    }
}

/// Named float channels over the rendered window, row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The rendered window within the full frame.
    pub window: Rect,
    pub full_width: u32,
    pub full_height: u32,
    pub channels: Vec<(String, Vec<f32>)>,
}

impl Frame {
    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels.iter().find(|(n, _)| n == name).map(|(_, d)| d.as_slice())
    }

    pub fn width(&self) -> u32 {
        self.window.width()
    }

    pub fn height(&self) -> u32 {
        self.window.height()
    }

    /// Whether every value of every channel is finite except where infinity is the
    /// documented value (`Z` of background).
    pub fn all_finite(&self) -> bool {
        self.channels.iter().all(|(name, d)| {
            if name == "Z" {
                d.iter().all(|v| !v.is_nan())
            } else {
                d.iter().all(|v| v.is_finite())
            }
        })
    }
}

/// How a render went: timings, the method's counters, the tiling.
#[derive(Debug, Clone)]
pub struct RenderStats<C = Counters> {
    /// Wall-clock seconds of the tile loop.
    pub render_seconds: f64,
    /// Summed over tiles (thread-seconds for phases, counts for the rest).
    pub counters: C,
    pub tiles: usize,
    pub threads: usize,
}

pub struct RenderOutput<C = Counters> {
    pub frame: Frame,
    pub stats: RenderStats<C>,
}

impl<C> RenderOutput<C> {
    fn map_counters<D>(self, f: impl FnOnce(C) -> D) -> RenderOutput<D> {
        let RenderStats { render_seconds, counters, tiles, threads } = self.stats;
        RenderOutput { frame: self.frame, stats: RenderStats { render_seconds, counters: f(counters), tiles, threads } }
    }
}

/// Renders `scene` with the method of its settings.
pub fn render(scene: &Scene, accel: &dyn Accel, opts: &RenderOptions) -> Result<RenderOutput> {
    let s = &scene.settings;
    if opts.aovs.error && !(s.method == Method::Analytic && s.target_error > 0.0) {
        return Err(Error::invalid(
            "the error AOV is the estimate of target-error mode: it needs the analytic method and render.target_error > 0 (--target-error E)",
        ));
    }
    match s.method {
        Method::Stochastic | Method::Instantaneous => {
            let sampler = stochastic::Stochastic::new(scene, accel, opts.aovs);
            Ok(run_tiles(scene, &sampler, opts)?.map_counters(Counters::Stochastic))
        }
        Method::Analytic => {
            let mut sampler = analytic::Analytic::with_shortcuts(scene, accel, opts.aovs, opts.shortcuts);
            sampler.count_ideal = opts.count_ideal;
            Ok(run_tiles(scene, &sampler, opts)?.map_counters(Counters::Analytic))
        }
    }
}

/// The tile scheduler: runs `sampler` over the crop window in tiles on a thread
/// pool and reconstructs the frame.
pub fn run_tiles<S: RegionSampler>(scene: &Scene, sampler: &S, opts: &RenderOptions) -> Result<RenderOutput<S::Counters>> {
    let s = &scene.settings;
    let full = Rect::new(0, 0, s.width, s.height);
    let window = match opts.crop {
        Some(c) => {
            if c.x1 > full.x1 || c.y1 > full.y1 || c.area() == 0 {
                return Err(Error::invalid(format!(
                    "crop window {},{},{},{} is empty or outside the {}x{} frame",
                    c.x0, c.y0, c.x1, c.y1, s.width, s.height
                )));
            }
            c
        }
        None => full,
    };
    let filter = Spatial::new(s.pixel_filter);
    let apron = filter.apron();
    let ts = s.tile_size.max(1);
    let mut tiles = Vec::new();
    let mut y = window.y0;
    while y < window.y1 {
        let mut x = window.x0;
        while x < window.x1 {
            tiles.push(Rect::new(x, y, (x + ts).min(window.x1), (y + ts).min(window.y1)));
            x += ts;
        }
        y += ts;
    }

    let channels = Channel::list(opts.aovs);
    let layers = Layer::list(scene, opts.aovs);
    let npix = window.area();
    // The frame's memory, before it is allocated (the CLI checks earlier, with its
    // side outputs; this is the check for every caller).
    let count = channels.len() as u64 + layers.iter().map(|l| l.channel_names().len() as u64).sum::<u64>();
    crate::scene::settings::check_frame_bytes(
        &format!("{} × {} pixels", window.width(), window.height()),
        npix as u64,
        count,
        false,
        false,
    )
    .map_err(Error::invalid)?;
    let frame = Mutex::new(Frame {
        window,
        full_width: s.width,
        full_height: s.height,
        channels: channels
            .iter()
            .map(|c| c.name().to_string())
            .chain(layers.iter().flat_map(Layer::channel_names))
            .map(|n| (n, vec![0.0f32; npix]))
            .collect(),
    });
    let totals = Mutex::new(S::Counters::default());
    let done = AtomicUsize::new(0);
    let total = tiles.len();

    let threads = opts.threads.unwrap_or(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Internal(format!("cannot start the thread pool: {e}")))?;
    let used_threads = pool.current_num_threads();
    let start = Instant::now();
    pool.install(|| {
        tiles.par_iter().for_each(|tile| {
            if opts.cancel.as_ref().is_some_and(|c| c.load(Ordering::Relaxed)) {
                return;
            }
            let region = tile.expand(apron, full);
            let mut samples = RegionSamples::new(region);
            let mut counters = S::Counters::default();
            sampler.sample_region(region, *tile, &mut samples, &mut counters);
            let values: Vec<PixelValue> = tile.pixels().map(|(px, py)| film::reconstruct(&filter, &samples, px, py)).collect();
            let mattes: Vec<Vec<Vec<f32>>> = layers
                .iter()
                .map(|l| tile.pixels().map(|(px, py)| film::reconstruct_mattes(&filter, &samples, px, py, l)).collect())
                .collect();
            {
                let mut f = frame.lock().unwrap_or_else(|p| p.into_inner());
                write_tile(&mut f, *tile, &values, &channels);
                write_mattes(&mut f, *tile, &mattes, &layers, channels.len());
            }
            totals.lock().unwrap_or_else(|p| p.into_inner()).merge(&counters);
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            if let Some(p) = &opts.progress {
                p(n, total);
            }
        });
    });
    let render_seconds = start.elapsed().as_secs_f64();
    let finished = done.load(Ordering::Relaxed);
    if finished < total {
        let of_frame = opts.frame.map(|f| format!(" of frame {f}")).unwrap_or_default();
        return Err(Error::Aborted(format!("interrupted after {finished} of {total} tiles{of_frame}; no output written")));
    }
    Ok(RenderOutput {
        frame: frame.into_inner().unwrap_or_else(|p| p.into_inner()),
        stats: RenderStats {
            render_seconds,
            counters: totals.into_inner().unwrap_or_else(|p| p.into_inner()),
            tiles: total,
            threads: used_threads,
        },
    })
}

/// Writes a tile's Cryptomatte values (per layer, per pixel, the layer's channels)
/// into the frame's channels from `first` on.
fn write_mattes(frame: &mut Frame, tile: Rect, mattes: &[Vec<Vec<f32>>], layers: &[Layer], first: usize) {
    let window = frame.window;
    let w = window.width() as usize;
    let mut c0 = first;
    for (layer, l) in mattes.iter().zip(layers) {
        let n = 4 * l.ranks.div_ceil(2);
        for ((px, py), v) in tile.pixels().zip(layer) {
            let at = (py - window.y0) as usize * w + (px - window.x0) as usize;
            for (k, &x) in v.iter().enumerate() {
                if let Some(ch) = frame.channels.get_mut(c0 + k) {
                    ch.1[at] = x;
                }
            }
        }
        c0 += n;
    }
}

/// Writes a tile's pixel values into the frame, `channels` in the frame's order.
fn write_tile(frame: &mut Frame, tile: Rect, values: &[PixelValue], channels: &[Channel]) {
    let window = frame.window;
    let w = window.width() as usize;
    for ((px, py), v) in tile.pixels().zip(values) {
        let at = (py - window.y0) as usize * w + (px - window.x0) as usize;
        for (data, c) in frame.channels.iter_mut().zip(channels) {
            data.1[at] = c.value(v);
        }
    }
}
