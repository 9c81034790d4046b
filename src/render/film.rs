//! Samples and their reconstruction into pixels (the paper's eq. 17 outer sum).
//!
//! A method produces, for every pixel of a region, a list of [`Sample`]s at film
//! positions inside that pixel's square (inside the filter's support, centred on
//! the pixel, when the filter is narrower than a pixel: [`Spatial::place`]). A
//! pixel's value is the spatial filter's weighted mean over the samples of all
//! pixels its support reaches: `Σ h(x_s - c) v_s / Σ h(x_s - c)`, summed in a fixed
//! order (row by row over the neighbouring pixels, then sample order), so the
//! result depends only on the samples, never on tiling or threads. Samples of
//! pixels outside the full image do not exist. A pixel whose support holds no
//! weight but which has samples takes its sample nearest the centre (never a hole).
//!
//! AOVs come from the pixel's own samples only: `Z` is the front-most depth, `id`
//! and `motion` belong to the sample with that depth, `coverage` is the mean alpha.
//!
//! Cryptomatte layers ([`CryptoLayer`], [`reconstruct_mattes`]) are filtered like
//! colour: each object's coverage of each sample (the analytic method's exact
//! visible time per object, [`PixelSamples::mattes`]; a hit's object with coverage
//! 1 for the stochastic methods) weighted by the pixel filter, divided by the
//! pixel's total weight, ranked. Their channels follow [`Channel::list`]'s.

use super::shade::saturate;
use crate::math::filter::Spatial;
use crate::output::cryptomatte::{channel_names, CryptoId, Manifest, PixelCoverage};
use crate::scene::{Aovs, Rgb, Scene};
use glam::Vec2;

/// One reconstructed sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Film position in pixels (absolute, `y` down).
    pub x: f32,
    pub y: f32,
    pub rgb: Rgb,
    /// Covered (non-background) measure of the sample: 0..1.
    pub alpha: f32,
    /// Camera distance of the front-most surface; `inf` when nothing is hit.
    pub depth: f32,
    /// Object index of the front-most surface; `-1` for background.
    pub id: i32,
    /// Screen-space motion over the shutter (pixels) of the front-most surface.
    pub motion: Vec2,
}

/// Per-pixel sample lists for a rectangular region of pixels.
#[derive(Debug, Clone, Default)]
pub struct RegionSamples {
    pub region: Rect,
    /// Row-major over `region`.
    pub pixels: Vec<PixelSamples>,
}

#[derive(Debug, Clone, Default)]
pub struct PixelSamples {
    pub samples: Vec<Sample>,
    /// Visibility (spatial) samples taken for this pixel.
    pub visibility_samples: u32,
    /// Shading evaluations spent on this pixel.
    pub shading_samples: u32,
    /// How many leading `samples` carry their own visibility (the coverage AOV
    /// averages only those); 0 means all of them.
    pub coverage_samples: u32,
    /// Per-object coverage of the samples, for Cryptomatte: `(sample index,
    /// object, coverage)`, kept only when a layer is asked for. `None`: each
    /// sample covers its `id` object by its `alpha` (the stochastic methods).
    pub mattes: Option<Vec<Matte>>,
    /// Estimated standard error of the pixel, largest over R, G, B (target-error
    /// mode; 0 otherwise).
    pub error: f32,
}

/// One object's coverage of one sample (the analytic method: its visible time,
/// temporal-filter weighted, `τ_l`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Matte {
    pub sample: u32,
    pub object: u32,
    pub coverage: f32,
}

/// One Cryptomatte layer of a render: its type name, the ID of each object's name
/// (objects by index), the manifest and the rank count.
#[derive(Debug, Clone, PartialEq)]
pub struct CryptoLayer {
    /// `CryptoObject` or `CryptoMaterial`.
    pub type_name: &'static str,
    /// Per object of the scene.
    pub ids: Vec<CryptoId>,
    pub manifest: Manifest,
    pub ranks: usize,
}

impl CryptoLayer {
    /// The layers `aovs` asks for over `scene`'s objects.
    pub fn list(scene: &Scene, aovs: Aovs) -> Vec<CryptoLayer> {
        let ranks = scene.outputs.cryptomatte_ranks;
        let layer = |type_name: &'static str, names: Vec<&str>| {
            let mut manifest = Manifest::new();
            let ids = names.into_iter().map(|n| manifest.insert(n)).collect();
            CryptoLayer { type_name, ids, manifest, ranks }
        };
        let mut out = Vec::new();
        if aovs.cryptomatte {
            out.push(layer("CryptoObject", scene.objects.iter().map(|o| o.name.as_str()).collect()));
        }
        if aovs.cryptomatte_material {
            let names = &scene.outputs.material_names;
            out.push(layer(
                "CryptoMaterial",
                (0..scene.objects.len()).map(|i| names.get(i).map_or("default", String::as_str)).collect(),
            ));
        }
        out
    }

    /// `<type>00.R`, … (four per two ranks).
    pub fn channel_names(&self) -> Vec<String> {
        channel_names(self.type_name, self.ranks)
    }
}

/// The layer's channel values of pixel `(px, py)` ([`CryptoLayer::channel_names`]
/// order): the same filter weights as colour in [`reconstruct`].
pub fn reconstruct_mattes(filter: &Spatial, samples: &RegionSamples, px: u32, py: u32, layer: &CryptoLayer) -> Vec<f32> {
    let apron = filter.apron();
    let cx = px as f32 + 0.5;
    let cy = py as f32 + 0.5;
    let mut acc = PixelCoverage::new();
    let mut sum_w = 0.0f64;
    let id = |object: u32| layer.ids.get(object as usize).copied();
    for qy in py.saturating_sub(apron)..=py + apron {
        for qx in px.saturating_sub(apron)..=px + apron {
            let Some(cell) = samples.get(qx, qy) else { continue };
            let weights: Vec<f32> = cell.samples.iter().map(|s| filter.eval(s.x - cx, s.y - cy)).collect();
            sum_w += weights.iter().map(|&w| w as f64).sum::<f64>();
            match &cell.mattes {
                Some(mattes) => {
                    for m in mattes {
                        let w = weights.get(m.sample as usize).copied().unwrap_or(0.0);
                        if let (Some(i), true) = (id(m.object), w != 0.0) {
                            acc.add(i, w as f64 * m.coverage as f64);
                        }
                    }
                }
                None => {
                    for (s, &w) in cell.samples.iter().zip(&weights) {
                        if let (Some(i), true) = (u32::try_from(s.id).ok().and_then(id), w != 0.0) {
                            acc.add(i, w as f64 * s.alpha as f64);
                        }
                    }
                }
            }
        }
    }
    acc.channel_values(sum_w, layer.ranks)
}

impl RegionSamples {
    pub fn new(region: Rect) -> Self {
        RegionSamples { region, pixels: vec![PixelSamples::default(); region.area()] }
    }

    pub fn get(&self, px: u32, py: u32) -> Option<&PixelSamples> {
        self.region.index(px, py).map(|i| &self.pixels[i])
    }

    pub fn get_mut(&mut self, px: u32, py: u32) -> Option<&mut PixelSamples> {
        self.region.index(px, py).map(move |i| &mut self.pixels[i])
    }
}

/// A half-open rectangle of pixels `[x0, x1) × [y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Rect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Rect {
    pub fn new(x0: u32, y0: u32, x1: u32, y1: u32) -> Self {
        Rect { x0, y0, x1: x1.max(x0), y1: y1.max(y0) }
    }

    pub fn width(&self) -> u32 {
        self.x1 - self.x0
    }

    pub fn height(&self) -> u32 {
        self.y1 - self.y0
    }

    pub fn area(&self) -> usize {
        self.width() as usize * self.height() as usize
    }

    pub fn contains(&self, px: u32, py: u32) -> bool {
        px >= self.x0 && px < self.x1 && py >= self.y0 && py < self.y1
    }

    pub fn index(&self, px: u32, py: u32) -> Option<usize> {
        if self.contains(px, py) {
            Some((py - self.y0) as usize * self.width() as usize + (px - self.x0) as usize)
        } else {
            None
        }
    }

    /// This rectangle grown by `n` pixels on every side, clipped to `bounds`.
    pub fn expand(&self, n: u32, bounds: Rect) -> Rect {
        Rect::new(
            self.x0.saturating_sub(n).max(bounds.x0),
            self.y0.saturating_sub(n).max(bounds.y0),
            (self.x1 + n).min(bounds.x1),
            (self.y1 + n).min(bounds.y1),
        )
    }

    pub fn pixels(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        (self.y0..self.y1).flat_map(move |y| (self.x0..self.x1).map(move |x| (x, y)))
    }
}

/// An output channel of a frame. [`Channel::list`] is the one place that decides
/// which channels a render has and in which order; names and values both come from
/// here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    R,
    G,
    B,
    /// Covered fraction of the shutter.
    A,
    /// Camera distance of the front-most surface (always written).
    Z,
    MotionX,
    MotionY,
    Id,
    Coverage,
    SamplesVisibility,
    SamplesShading,
    /// Estimated standard error of the pixel (target-error mode).
    Error,
}

impl Channel {
    /// The channels of a render with `aovs`, in the frame's order.
    pub fn list(aovs: Aovs) -> Vec<Channel> {
        let mut c = vec![Channel::R, Channel::G, Channel::B, Channel::A, Channel::Z];
        if aovs.motion {
            c.extend([Channel::MotionX, Channel::MotionY]);
        }
        if aovs.id {
            c.push(Channel::Id);
        }
        if aovs.coverage {
            c.push(Channel::Coverage);
        }
        if aovs.samples {
            c.extend([Channel::SamplesVisibility, Channel::SamplesShading]);
        }
        if aovs.error {
            c.push(Channel::Error);
        }
        c
    }

    /// How many float channels a frame with `aovs` has: [`Channel::list`]'s and
    /// those of each Cryptomatte layer with `ranks` ranks (what [`crate::render`]
    /// allocates, for the memory check before it does).
    pub fn count(aovs: Aovs, ranks: usize) -> u64 {
        let layers = aovs.cryptomatte as u64 + aovs.cryptomatte_material as u64;
        Channel::list(aovs).len() as u64 + layers * 4 * ranks.div_ceil(2) as u64
    }

    /// The EXR channel name (dotted names are layers of one part).
    pub fn name(self) -> &'static str {
        match self {
            Channel::R => "R",
            Channel::G => "G",
            Channel::B => "B",
            Channel::A => "A",
            Channel::Z => "Z",
            Channel::MotionX => "motion.X",
            Channel::MotionY => "motion.Y",
            Channel::Id => "id",
            Channel::Coverage => "coverage",
            Channel::SamplesVisibility => "samples.visibility",
            Channel::SamplesShading => "samples.shading",
            Channel::Error => "error",
        }
    }

    /// Whether this is one of the sample-count channels (`--aov samples`).
    pub fn is_sample_count(self) -> bool {
        matches!(self, Channel::SamplesVisibility | Channel::SamplesShading)
    }

    /// The channel's value in a reconstructed pixel.
    pub fn value(self, v: &PixelValue) -> f32 {
        match self {
            Channel::R => v.rgb.x,
            Channel::G => v.rgb.y,
            Channel::B => v.rgb.z,
            Channel::A => v.alpha,
            Channel::Z => v.depth,
            Channel::MotionX => v.motion.x,
            Channel::MotionY => v.motion.y,
            Channel::Id => v.id as f32,
            Channel::Coverage => v.coverage,
            Channel::SamplesVisibility => v.visibility_samples as f32,
            Channel::SamplesShading => v.shading_samples as f32,
            Channel::Error => v.error,
        }
    }
}

/// Reconstructed values of one pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelValue {
    pub rgb: Rgb,
    pub alpha: f32,
    pub depth: f32,
    pub id: i32,
    pub motion: Vec2,
    pub coverage: f32,
    pub visibility_samples: u32,
    pub shading_samples: u32,
    pub error: f32,
}

/// Filters the samples around pixel `(px, py)`. `samples` must hold every pixel
/// within the filter's apron that exists in the image.
pub fn reconstruct(filter: &Spatial, samples: &RegionSamples, px: u32, py: u32) -> PixelValue {
    let apron = filter.apron();
    let cx = px as f32 + 0.5;
    let cy = py as f32 + 0.5;
    let mut sum = Rgb::ZERO;
    let mut sum_alpha = 0.0f32;
    let mut sum_w = 0.0f32;
    let y0 = py.saturating_sub(apron);
    let x0 = px.saturating_sub(apron);
    for qy in y0..=py + apron {
        for qx in x0..=px + apron {
            let Some(cell) = samples.get(qx, qy) else { continue };
            for s in &cell.samples {
                let w = filter.eval(s.x - cx, s.y - cy);
                if w != 0.0 {
                    // Saturating (the identity on finite values): radiance near
                    // f32::MAX must not sum to inf.
                    sum = saturate(sum + s.rgb * w);
                    sum_alpha += s.alpha * w;
                    sum_w += w;
                }
            }
        }
    }
    let (rgb, alpha) = if sum_w != 0.0 {
        (saturate(sum / sum_w), sum_alpha / sum_w)
    } else {
        // No weight in the support: the samples (placed inside it, see
        // `Spatial::place`) fell on its zero edge, or a narrow support lost them to
        // the f32 rounding of far film coordinates, or negative lobes cancelled.
        // The limit of the filter shrinking to the pixel centre: the own sample
        // nearest it (the first of equals). Black only with no sample at all.
        let nearest = samples.get(px, py).and_then(|cell| {
            cell.samples.iter().min_by(|a, b| {
                let d = |s: &Sample| (s.x - cx).powi(2) + (s.y - cy).powi(2);
                d(a).total_cmp(&d(b))
            })
        });
        nearest.map_or((Rgb::ZERO, 0.0), |s| (s.rgb, s.alpha))
    };

    let own = samples.get(px, py);
    let mut depth = f32::INFINITY;
    let mut id = -1;
    let mut motion = Vec2::ZERO;
    let mut coverage = 0.0;
    let (mut nv, mut ns, mut error) = (0, 0, 0.0);
    if let Some(cell) = own {
        let n_cov = match cell.coverage_samples {
            0 => cell.samples.len(),
            n => (n as usize).min(cell.samples.len()),
        };
        for (k, s) in cell.samples.iter().enumerate() {
            if s.depth < depth {
                depth = s.depth;
                id = s.id;
                motion = s.motion;
            }
            if k < n_cov {
                coverage += s.alpha;
            }
        }
        if n_cov > 0 {
            coverage /= n_cov as f32;
        }
        nv = cell.visibility_samples;
        ns = cell.shading_samples;
        error = cell.error;
    }
    PixelValue { rgb, alpha, depth, id, motion, coverage, visibility_samples: nv, shading_samples: ns, error }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{PixelFilter, PixelFilterKind};

    fn sample(x: f32, y: f32, v: f32, depth: f32, id: i32) -> Sample {
        Sample { x, y, rgb: Rgb::splat(v), alpha: 1.0, depth, id, motion: Vec2::ZERO }
    }

    #[test]
    fn box_filter_is_the_plain_mean_of_own_samples() {
        let filter = Spatial::new(PixelFilter { kind: PixelFilterKind::Box, width: 1.0 });
        let mut rs = RegionSamples::new(Rect::new(0, 0, 2, 1));
        rs.get_mut(0, 0).unwrap().samples = vec![sample(0.1, 0.1, 1.0, 5.0, 3), sample(0.9, 0.9, 0.0, 2.0, 4)];
        rs.get_mut(1, 0).unwrap().samples = vec![sample(1.0, 0.5, 100.0, 1.0, 7)];
        let v = reconstruct(&filter, &rs, 0, 0);
        assert_eq!(v.rgb, Rgb::splat(0.5));
        assert_eq!(v.depth, 2.0);
        assert_eq!(v.id, 4);
        let v = reconstruct(&filter, &rs, 1, 0);
        assert_eq!(v.rgb, Rgb::splat(100.0));
    }

    #[test]
    fn wide_filters_reach_neighbours() {
        let filter = Spatial::new(PixelFilter { kind: PixelFilterKind::Triangle, width: 2.0 });
        let mut rs = RegionSamples::new(Rect::new(0, 0, 2, 1));
        rs.get_mut(0, 0).unwrap().samples = vec![sample(0.5, 0.5, 1.0, 1.0, 0)];
        rs.get_mut(1, 0).unwrap().samples = vec![sample(1.25, 0.5, 0.0, 1.0, 0)];
        let v = reconstruct(&filter, &rs, 0, 0);
        // Weights 1 and 0.25.
        assert!((v.rgb.x - 1.0 / 1.25).abs() < 1e-6, "{}", v.rgb);
    }
}
