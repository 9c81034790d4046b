//! The in-memory image the renderer fills and the writers encode: named `f32`
//! channels of one size, plus typed header attributes, plus where the pixels sit in
//! the full frame (OpenEXR's data window inside its display window), so a crop
//! rendered on one machine can be put back in place on another.

use crate::{Error, Result};

/// One float channel, row-major, row 0 at the top of the image.
///
/// Names follow the OpenEXR single-part convention: `R`, `G`, `B`, `A`, `Z`, and
/// dotted names such as `motion.X` or `samples.shading` for what compositing tools
/// show as layers.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub name: String,
    pub data: Vec<f32>,
}

/// A header attribute value. These are the four scalar kinds OpenEXR readers
/// (the reference library, the `exr` crate, Nuke, Houdini, ...) all show.
/// `Text` is stored as the string's UTF-8 bytes.
#[derive(Debug, Clone, PartialEq)]
pub enum AttrValue {
    Text(String),
    F32(f32),
    F64(f64),
    I32(i32),
}

/// As a user would write it: text in quotes (escaped like a Rust string), numbers
/// as numbers (no Rust debug text such as `Text("stochastic")` in messages).
impl std::fmt::Display for AttrValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AttrValue::Text(s) => write!(f, "{s:?}"),
            AttrValue::F32(v) => write!(f, "{v}"),
            AttrValue::F64(v) => write!(f, "{v}"),
            AttrValue::I32(v) => write!(f, "{v}"),
        }
    }
}

/// A rectangle of pixels in OpenEXR's integer pixel space: the top-left pixel
/// `(x, y)` (`y` grows downwards, as in the image) and the size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Window {
    pub x: i32,
    pub y: i32,
    pub width: usize,
    pub height: usize,
}

impl Window {
    pub fn new(x: i32, y: i32, width: usize, height: usize) -> Self {
        Window {
            x,
            y,
            width,
            height,
        }
    }

    /// One past the right-most column.
    pub fn x_end(&self) -> i64 {
        self.x as i64 + self.width as i64
    }

    /// One past the bottom row.
    pub fn y_end(&self) -> i64 {
        self.y as i64 + self.height as i64
    }

    /// Whether every pixel of `inner` lies inside `self`.
    pub fn contains(&self, inner: &Window) -> bool {
        inner.x >= self.x
            && inner.y >= self.y
            && inner.x_end() <= self.x_end()
            && inner.y_end() <= self.y_end()
    }

    /// `x0,y0,x1,y1` with exclusive ends, the form `staa render --crop` takes.
    pub fn to_crop_string(&self) -> String {
        format!("{},{},{},{}", self.x, self.y, self.x_end(), self.y_end())
    }
}

/// A multichannel float image.
///
/// Invariant checked by [`Image::validate`] (and so by every writer): every channel
/// holds `width * height` values, channel names are unique, non-empty, shorter than
/// 256 bytes and free of NUL; attribute names likewise; the data window and the
/// display window fit OpenEXR's coordinate range.
///
/// Position: the pixels cover [`Image::data_window`], `width × height` pixels whose
/// top-left pixel is `origin` in the coordinates of the full frame,
/// [`Image::display_window`]. A full render has `origin = (0, 0)` and
/// `display = None` (the display window is the data window); a crop of a
/// `W × H` frame has `origin = (x0, y0)` and
/// `display = Some(Window::new(0, 0, W, H))`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub channels: Vec<Channel>,
    pub attributes: Vec<(String, AttrValue)>,
    /// Position of the top-left pixel in the full frame (the OpenEXR data window's
    /// minimum corner). `(0, 0)` for a full frame.
    pub origin: (i32, i32),
    /// The full frame (the OpenEXR display window) when it is not the data window
    /// itself, as for a crop. `None` means "the same as the data window".
    pub display: Option<Window>,
}

/// OpenEXR (and the `exr` crate) keep window corners within ±(2³¹ − 1) / 2.
const MAX_COORD: i64 = (i32::MAX / 2) as i64;

impl Image {
    /// An image of the given size with no channels and no attributes, at the
    /// origin, that is its own display window.
    pub fn new(width: usize, height: usize) -> Self {
        Image {
            width,
            height,
            channels: Vec::new(),
            attributes: Vec::new(),
            origin: (0, 0),
            display: None,
        }
    }

    /// Where the pixels are: `width × height` at `origin`.
    pub fn data_window(&self) -> Window {
        Window::new(self.origin.0, self.origin.1, self.width, self.height)
    }

    /// The full frame the pixels belong to: `display`, or the data window.
    pub fn display_window(&self) -> Window {
        self.display.unwrap_or_else(|| self.data_window())
    }

    /// Whether this image is only part of its display window.
    pub fn is_crop(&self) -> bool {
        self.display_window() != self.data_window()
    }

    /// Number of pixels, `width * height`.
    pub fn pixel_count(&self) -> usize {
        self.width * self.height
    }

    /// The values of channel `name`, if present.
    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.data.as_slice())
    }

    /// The values of channel `name` for writing, if present.
    pub fn channel_mut(&mut self, name: &str) -> Option<&mut [f32]> {
        self.channels
            .iter_mut()
            .find(|c| c.name == name)
            .map(|c| c.data.as_mut_slice())
    }

    /// The names of all channels, in storage order.
    pub fn channel_names(&self) -> impl Iterator<Item = &str> {
        self.channels.iter().map(|c| c.name.as_str())
    }

    /// Adds a channel, or replaces the data of an existing one of that name.
    /// `data` must hold `width * height` values.
    pub fn set_channel(&mut self, name: impl Into<String>, data: Vec<f32>) -> Result<()> {
        let name = name.into();
        if data.len() != self.pixel_count() {
            return Err(Error::Internal(format!(
                "channel `{name}` has {} values, the {}x{} image needs {}",
                data.len(),
                self.width,
                self.height,
                self.pixel_count()
            )));
        }
        match self.channels.iter_mut().find(|c| c.name == name) {
            Some(c) => c.data = data,
            None => self.channels.push(Channel { name, data }),
        }
        Ok(())
    }

    /// Adds a channel of `width * height` copies of `value` (or resets an existing one).
    pub fn set_channel_filled(&mut self, name: impl Into<String>, value: f32) -> Result<()> {
        let n = self.pixel_count();
        self.set_channel(name, vec![value; n])
    }

    /// The value at pixel `(x, y)` of channel `name` (`y = 0` is the top row).
    pub fn pixel(&self, name: &str, x: usize, y: usize) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.channel(name).map(|d| d[y * self.width + x])
    }

    /// The attribute `name`, if present.
    pub fn attribute(&self, name: &str) -> Option<&AttrValue> {
        self.attributes
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v)
    }

    /// Sets attribute `name`, replacing an earlier value of that name.
    pub fn set_attribute(&mut self, name: impl Into<String>, value: AttrValue) {
        let name = name.into();
        match self.attributes.iter_mut().find(|(n, _)| *n == name) {
            Some((_, v)) => *v = value,
            None => self.attributes.push((name, value)),
        }
    }

    /// Checks the invariants every writer relies on. A violation is a bug in the
    /// code that built the image, so it is an [`Error::Internal`].
    pub fn validate(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(Error::Internal(format!(
                "image is {}x{}: both sides must be at least 1",
                self.width, self.height
            )));
        }
        // OpenEXR stores the data window as i32 bounds.
        if self.width > i32::MAX as usize || self.height > i32::MAX as usize {
            return Err(Error::Internal(format!(
                "image {}x{} is too large",
                self.width, self.height
            )));
        }
        let n = self.width.checked_mul(self.height).ok_or_else(|| {
            Error::Internal(format!("image {}x{} is too large", self.width, self.height))
        })?;
        for (what, w) in [
            ("data", self.data_window()),
            ("display", self.display_window()),
        ] {
            let fits = |lo: i32, end: i64| lo as i64 > -MAX_COORD && end - 1 < MAX_COORD;
            if w.width == 0 || w.height == 0 || !fits(w.x, w.x_end()) || !fits(w.y, w.y_end())
            {
                return Err(Error::Internal(format!(
                    "{what} window {}x{} at ({}, {}) is empty or outside OpenEXR's coordinate range",
                    w.width, w.height, w.x, w.y
                )));
            }
        }
        for (i, c) in self.channels.iter().enumerate() {
            check_name("channel", &c.name)?;
            if c.data.len() != n {
                return Err(Error::Internal(format!(
                    "channel `{}` has {} values, the {}x{} image needs {n}",
                    c.name,
                    c.data.len(),
                    self.width,
                    self.height
                )));
            }
            if self.channels[..i].iter().any(|o| o.name == c.name) {
                return Err(Error::Internal(format!(
                    "channel `{}` appears twice",
                    c.name
                )));
            }
        }
        for (i, (name, _)) in self.attributes.iter().enumerate() {
            check_name("attribute", name)?;
            if self.attributes[..i].iter().any(|(o, _)| o == name) {
                return Err(Error::Internal(format!("attribute `{name}` appears twice")));
            }
        }
        Ok(())
    }
}

/// OpenEXR names are NUL-terminated byte strings of 1 to 255 bytes.
fn check_name(what: &str, name: &str) -> Result<()> {
    if name.is_empty() {
        return Err(Error::Internal(format!("{what} name is empty")));
    }
    if name.len() > 255 {
        return Err(Error::Internal(format!(
            "{what} name `{}...` is {} bytes long, OpenEXR allows 255",
            name.chars().take(32).collect::<String>(),
            name.len()
        )));
    }
    if name.contains('\0') {
        return Err(Error::Internal(format!(
            "{what} name {name:?} contains a NUL byte"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn helpers_find_and_replace() {
        let mut im = Image::new(3, 2);
        im.set_channel("R", vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
            .unwrap();
        im.set_channel_filled("motion.X", 0.5).unwrap();
        assert_eq!(im.channel("R").unwrap()[4], 4.0);
        assert_eq!(im.pixel("R", 1, 1), Some(4.0));
        assert_eq!(im.pixel("R", 3, 0), None);
        assert_eq!(im.channel("G"), None);
        im.set_channel("R", vec![9.0; 6]).unwrap();
        assert_eq!(im.channels.len(), 2);
        assert_eq!(im.channel("R").unwrap(), &[9.0; 6]);
        assert!(matches!(
            im.set_channel("G", vec![0.0; 5]),
            Err(Error::Internal(_))
        ));
        im.set_attribute("spp", AttrValue::I32(4));
        im.set_attribute("spp", AttrValue::I32(8));
        assert_eq!(im.attributes.len(), 1);
        assert_eq!(im.attribute("spp"), Some(&AttrValue::I32(8)));
        assert!(im.validate().is_ok());
    }

    #[test]
    fn validate_rejects_broken_images() {
        let good = {
            let mut im = Image::new(2, 2);
            im.set_channel_filled("R", 0.0).unwrap();
            im
        };
        assert!(good.validate().is_ok());

        let mut im = good.clone();
        im.channels.push(Channel {
            name: "R".into(),
            data: vec![0.0; 4],
        });
        assert!(matches!(im.validate(), Err(Error::Internal(m)) if m.contains("twice")));

        let mut im = good.clone();
        im.channels[0].data.pop();
        assert!(matches!(im.validate(), Err(Error::Internal(m)) if m.contains("3 values")));

        let mut im = good.clone();
        im.channels[0].name = String::new();
        assert!(im.validate().is_err());

        let mut im = good.clone();
        im.channels[0].name = "x".repeat(256);
        assert!(im.validate().is_err());
        im.channels[0].name = "x".repeat(255);
        assert!(im.validate().is_ok());

        let mut im = good.clone();
        im.attributes.push(("a\0b".into(), AttrValue::I32(1)));
        assert!(im.validate().is_err());

        let mut im = good.clone();
        im.attributes.push(("a".into(), AttrValue::I32(1)));
        im.attributes.push(("a".into(), AttrValue::I32(2)));
        assert!(im.validate().is_err());

        assert!(Image::new(0, 4).validate().is_err());
        assert!(Image::new(4, 0).validate().is_err());

        let mut im = good.clone();
        im.display = Some(Window::new(0, 0, 0, 5));
        assert!(im.validate().is_err());
        let mut im = good.clone();
        im.origin = (i32::MAX / 2 - 1, 0);
        assert!(im.validate().is_err());
        im.origin = (i32::MAX / 2 - 2, -(i32::MAX / 2) + 1);
        assert!(im.validate().is_ok());
    }

    #[test]
    fn windows() {
        let mut im = Image::new(4, 3);
        assert_eq!(im.data_window(), Window::new(0, 0, 4, 3));
        assert_eq!(im.display_window(), im.data_window());
        assert!(!im.is_crop());
        im.origin = (2, 5);
        im.display = Some(Window::new(0, 0, 10, 10));
        assert_eq!(im.data_window(), Window::new(2, 5, 4, 3));
        assert!(im.is_crop());
        assert!(im.display_window().contains(&im.data_window()));
        assert!(!Window::new(0, 0, 5, 7).contains(&im.data_window()));
        assert_eq!(im.data_window().to_crop_string(), "2,5,6,8");
        // A display window equal to the data window is not a crop.
        im.display = Some(im.data_window());
        assert!(!im.is_crop());
    }
}
