//! Reconstruction filters: the spatial filter `h` over the image plane and the
//! temporal filter `f` over the shutter (the paper's eq. 3 and 17–18).
//!
//! The temporal filter is a normalised density on `[0, 1]` represented exactly as
//! a piecewise-linear curve (box and tent are special cases, an arbitrary shutter
//! curve the general one). The analytic method measures visible time with it
//! (`τ_l = ∫_{spans} f`) and stratifies shading samples in its cumulative measure;
//! the stochastic method draws `t` from it by inversion. Box is special-cased so
//! that the measure of `[a, b]` is exactly `b - a`.

use crate::scene::{PixelFilter, PixelFilterKind, TemporalFilter};

/// A separable spatial filter `h(dx, dy) = h1(dx) h1(dy)` with support
/// `[-radius, radius)` in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spatial {
    kind: PixelFilterKind,
    radius: f32,
}

impl Spatial {
    pub fn new(f: PixelFilter) -> Self {
        Spatial { kind: f.kind, radius: (f.width * 0.5).max(1e-6) }
    }

    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// How many pixels beyond a pixel's own square its samples can reach into
    /// (0 for a box of width <= 1).
    pub fn apron(&self) -> u32 {
        (self.radius - 0.5).max(0.0).ceil() as u32
    }

    /// Whether the support is narrower than a pixel (width < 1).
    pub fn is_narrow(&self) -> bool {
        self.radius < 0.5
    }

    /// The film coordinate of a sample of pixel `p` at unit position `u ∈ [0, 1)`:
    /// `p + u` over the pixel square when the filter is at least a pixel wide
    /// (exactly as before, bit for bit); inside the filter's support, centred on the
    /// pixel centre, when it is narrower (`p + ½ + (u − ½) width`). So every pixel's
    /// own samples lie in its support and estimate the same filtered integral a
    /// wide sampling would, and a filter shrinking to nothing tends to point
    /// sampling at the pixel centre instead of leaving pixels without samples.
    pub fn place(&self, p: u32, u: f64) -> f64 {
        if self.is_narrow() {
            p as f64 + 0.5 + (u - 0.5) * (2.0 * self.radius as f64)
        } else {
            p as f64 + u
        }
    }

    /// One-dimensional filter value at offset `x` from the pixel centre.
    pub fn eval1(&self, x: f32) -> f32 {
        let r = self.radius;
        // Half-open support so that a box of width 1 is exactly the pixel square.
        if !(x >= -r && x < r) {
            return 0.0;
        }
        match self.kind {
            PixelFilterKind::Box => 1.0,
            PixelFilterKind::Triangle => (1.0 - x.abs() / r).max(0.0),
            PixelFilterKind::Gaussian => {
                // sigma = r / 3 (pbrt's default: width 3, sigma 0.5), truncated to 0 at r.
                let sigma = r / 3.0;
                let g = |v: f32| (-(v * v) / (2.0 * sigma * sigma)).exp();
                (g(x) - g(r)).max(0.0)
            }
            PixelFilterKind::Mitchell => mitchell1(2.0 * x / r),
        }
    }

    pub fn eval(&self, dx: f32, dy: f32) -> f32 {
        self.eval1(dx) * self.eval1(dy)
    }
}

/// Mitchell–Netravali with `B = C = 1/3` on support `[-2, 2]`.
fn mitchell1(x: f32) -> f32 {
    const B: f32 = 1.0 / 3.0;
    const C: f32 = 1.0 / 3.0;
    let x = x.abs();
    let v = if x < 1.0 {
        (12.0 - 9.0 * B - 6.0 * C) * x * x * x + (-18.0 + 12.0 * B + 6.0 * C) * x * x + (6.0 - 2.0 * B)
    } else if x < 2.0 {
        (-B - 6.0 * C) * x * x * x + (6.0 * B + 30.0 * C) * x * x + (-12.0 * B - 48.0 * C) * x + (8.0 * B + 24.0 * C)
    } else {
        0.0
    };
    v / 6.0
}

/// The temporal filter as a normalised piecewise-linear density on `[0, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Temporal {
    /// `None`: box (uniform) — exact identity measure.
    curve: Option<Curve>,
}

#[derive(Debug, Clone, PartialEq)]
struct Curve {
    /// Knots `0 = x_0 < ... < x_n = 1`.
    xs: Vec<f64>,
    /// Density at the knots, normalised so the total integral is 1.
    ws: Vec<f64>,
    /// Cumulative integral at the knots.
    cum: Vec<f64>,
}

impl Temporal {
    /// Builds the filter. A curve must have been validated by the scene loader
    /// (sorted knots covering `[0, 1]`, finite non-negative weights, positive
    /// area); invalid curves fall back to a box.
    pub fn new(f: &TemporalFilter) -> Self {
        let points: Vec<(f64, f64)> = match f {
            TemporalFilter::Box => return Temporal { curve: None },
            TemporalFilter::Tent => vec![(0.0, 0.0), (0.5, 1.0), (1.0, 0.0)],
            TemporalFilter::Curve(p) => p.iter().map(|&(x, w)| (x as f64, w as f64)).collect(),
        };
        match Curve::new(&points) {
            Some(c) => Temporal { curve: Some(c) },
            None => Temporal { curve: None },
        }
    }

    pub fn is_box(&self) -> bool {
        self.curve.is_none()
    }

    /// `F(t) = ∫_0^t f`.
    pub fn cdf(&self, t: f64) -> f64 {
        match &self.curve {
            None => t.clamp(0.0, 1.0),
            Some(c) => c.cdf(t),
        }
    }

    /// `∫_a^b f` for `a <= b`.
    pub fn measure(&self, a: f64, b: f64) -> f64 {
        match &self.curve {
            None => b - a,
            Some(c) => c.cdf(b) - c.cdf(a),
        }
    }

    /// `F^{-1}(p)` for `p ∈ [0, 1]`: the time at which the cumulative measure reaches `p`.
    pub fn inverse(&self, p: f64) -> f64 {
        match &self.curve {
            None => p.clamp(0.0, 1.0),
            Some(c) => c.inverse(p),
        }
    }

    /// The density `f(t)`.
    pub fn density(&self, t: f64) -> f64 {
        match &self.curve {
            None => {
                if (0.0..=1.0).contains(&t) {
                    1.0
                } else {
                    0.0
                }
            }
            Some(c) => c.density(t),
        }
    }
}

impl Curve {
    fn new(points: &[(f64, f64)]) -> Option<Curve> {
        if points.len() < 2 {
            return None;
        }
        let ok_shape = points.windows(2).all(|w| w[1].0 > w[0].0)
            && points.iter().all(|&(x, w)| x.is_finite() && w.is_finite() && w >= 0.0)
            && points[0].0 == 0.0
            && points[points.len() - 1].0 == 1.0;
        if !ok_shape {
            return None;
        }
        let xs: Vec<f64> = points.iter().map(|p| p.0).collect();
        let mut ws: Vec<f64> = points.iter().map(|p| p.1).collect();
        let area: f64 = xs.windows(2).zip(ws.windows(2)).map(|(x, w)| 0.5 * (w[0] + w[1]) * (x[1] - x[0])).sum();
        if !(area > 0.0) {
            return None;
        }
        for w in &mut ws {
            *w /= area;
        }
        let mut cum = vec![0.0; xs.len()];
        for i in 1..xs.len() {
            cum[i] = cum[i - 1] + 0.5 * (ws[i - 1] + ws[i]) * (xs[i] - xs[i - 1]);
        }
        Some(Curve { xs, ws, cum })
    }

    fn piece(&self, t: f64) -> usize {
        // Index i with xs[i] <= t < xs[i+1], clamped to the last piece.
        let n = self.xs.len() - 1;
        match self.xs.binary_search_by(|x| x.partial_cmp(&t).unwrap_or(std::cmp::Ordering::Less)) {
            Ok(i) => i.min(n - 1),
            Err(i) => i.saturating_sub(1).min(n - 1),
        }
    }

    fn density(&self, t: f64) -> f64 {
        if !(0.0..=1.0).contains(&t) {
            return 0.0;
        }
        let i = self.piece(t);
        let u = (t - self.xs[i]) / (self.xs[i + 1] - self.xs[i]);
        self.ws[i] + (self.ws[i + 1] - self.ws[i]) * u
    }

    fn cdf(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        if t >= 1.0 {
            return 1.0;
        }
        let i = self.piece(t);
        let dx = t - self.xs[i];
        let h = self.xs[i + 1] - self.xs[i];
        let slope = (self.ws[i + 1] - self.ws[i]) / h;
        self.cum[i] + self.ws[i] * dx + 0.5 * slope * dx * dx
    }

    fn inverse(&self, p: f64) -> f64 {
        if p <= 0.0 {
            // The first time with positive density.
            return self.first_positive();
        }
        if p >= 1.0 {
            return 1.0;
        }
        let n = self.xs.len() - 1;
        let mut i = match self.cum.binary_search_by(|c| c.partial_cmp(&p).unwrap_or(std::cmp::Ordering::Less)) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        };
        i = i.min(n - 1);
        // Skip zero-measure pieces.
        while i < n - 1 && self.cum[i + 1] <= p {
            i += 1;
        }
        let h = self.xs[i + 1] - self.xs[i];
        let w0 = self.ws[i];
        let slope = (self.ws[i + 1] - w0) / h;
        let r = p - self.cum[i];
        // Solve w0 dx + slope/2 dx² = r for dx in [0, h] (cancellation-free).
        let dx = if slope.abs() < 1e-300 {
            if w0 > 0.0 {
                r / w0
            } else {
                0.0
            }
        } else {
            let disc = (w0 * w0 + 2.0 * slope * r).max(0.0);
            2.0 * r / (w0 + disc.sqrt())
        };
        (self.xs[i] + dx.clamp(0.0, h)).clamp(0.0, 1.0)
    }

    fn first_positive(&self) -> f64 {
        for i in 0..self.xs.len() - 1 {
            if self.ws[i] > 0.0 || self.ws[i + 1] > 0.0 {
                return self.xs[i];
            }
        }
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spatial(kind: PixelFilterKind, width: f32) -> Spatial {
        Spatial::new(PixelFilter { kind, width })
    }

    #[test]
    fn box_of_width_one_is_the_pixel_square() {
        let f = spatial(PixelFilterKind::Box, 1.0);
        assert_eq!(f.apron(), 0);
        assert_eq!(f.eval1(-0.5), 1.0);
        assert_eq!(f.eval1(0.4999), 1.0);
        assert_eq!(f.eval1(0.5), 0.0);
    }

    #[test]
    fn aprons_cover_the_support() {
        assert_eq!(spatial(PixelFilterKind::Triangle, 2.0).apron(), 1);
        assert_eq!(spatial(PixelFilterKind::Gaussian, 3.0).apron(), 1);
        assert_eq!(spatial(PixelFilterKind::Mitchell, 4.0).apron(), 2);
    }

    #[test]
    fn filters_peak_at_centre_and_vanish_at_radius() {
        for kind in [PixelFilterKind::Triangle, PixelFilterKind::Gaussian, PixelFilterKind::Mitchell] {
            let f = spatial(kind, 4.0);
            assert!(f.eval1(0.0) > f.eval1(0.7), "{kind:?}");
            assert!(f.eval1(2.0).abs() < 1e-6, "{kind:?}");
            assert_eq!(f.eval1(0.3), f.eval1(-0.3), "{kind:?} symmetric");
        }
        // Mitchell has a negative lobe and integrates to 1 on [-2, 2] (unit radius scale 2).
        let m = spatial(PixelFilterKind::Mitchell, 4.0);
        assert!(m.eval1(1.5) < 0.0);
        let n = 100_000;
        let integral: f32 = (0..n).map(|i| m.eval1(-2.0 + 4.0 * (i as f32 + 0.5) / n as f32)).sum::<f32>() * 4.0 / n as f32;
        assert!((integral - 1.0).abs() < 1e-3, "{integral}");
    }

    #[test]
    fn box_temporal_is_identity() {
        let f = Temporal::new(&TemporalFilter::Box);
        assert_eq!(f.measure(0.25, 0.75), 0.5);
        assert_eq!(f.inverse(0.3), 0.3);
        assert_eq!(f.cdf(0.3), 0.3);
    }

    #[test]
    fn tent_measure_and_inverse_are_consistent() {
        let f = Temporal::new(&TemporalFilter::Tent);
        assert!((f.cdf(0.5) - 0.5).abs() < 1e-15);
        assert!((f.cdf(0.25) - 0.125).abs() < 1e-15);
        assert!((f.density(0.5) - 2.0).abs() < 1e-15);
        for i in 0..=100 {
            let p = i as f64 / 100.0;
            let t = f.inverse(p);
            assert!((f.cdf(t) - p).abs() < 1e-12, "p={p} t={t}");
        }
    }

    #[test]
    fn shutter_curve_with_flat_zero_parts() {
        let f = Temporal::new(&TemporalFilter::Curve(vec![(0.0, 0.0), (0.2, 0.0), (0.3, 1.0), (0.7, 1.0), (0.8, 0.0), (1.0, 0.0)]));
        assert!(!f.is_box());
        assert_eq!(f.measure(0.0, 0.2), 0.0);
        assert!((f.cdf(1.0) - 1.0).abs() < 1e-15);
        for i in 1..100 {
            let p = i as f64 / 100.0;
            let t = f.inverse(p);
            assert!((0.2f32 as f64..=0.8f32 as f64).contains(&t), "p={p} t={t}");
            assert!((f.cdf(t) - p).abs() < 1e-12);
        }
        assert_eq!(f.inverse(0.0), 0.2f32 as f64);
    }
}
