//! Assembling crop images into their full frame (`staa merge`).
//!
//! Each crop carries its place: its data window inside the display window (the full
//! frame). The rules, checked before any pixel is copied:
//!
//! * every part has the **same display window** and the **same channel names**;
//! * every part's data window lies **inside** the display window;
//! * the parts **tile the frame exactly**: two parts that share a pixel are an
//!   error naming both files and the shared rectangle; pixels no part covers are
//!   an error naming the uncovered rectangle (the bounding box of what is missing)
//!   and how many pixels are missing;
//! * header attributes (checked first): every part must have the same custom attributes, except
//!   `staa.renderSeconds` (parts that differ in a setting are not one render; in
//!   particular `staa.fingerprint`, the hash of the scene and settings `staa render`
//!   records, so crops of different scenes are refused); the merged image keeps
//!   them, with `staa.renderSeconds` the **sum** over the parts (total render time
//!   spent on the frame), dropped if a part has none. Values are quoted as written
//!   (`"stochastic"`), never as Rust debug text.
//!
//! Pixels are copied, never recomputed, so the merged image has exactly the bits
//! of the parts. Errors are [`Error::Invalid`] (bad input to `staa merge`, exit 2).
//! Pure in-memory work: reading and writing the files is the caller's.

use std::path::{Path, PathBuf};

use super::image::{AttrValue, Channel, Image, Window};
use crate::{Error, Result};

/// The attribute that is summed rather than required to agree.
pub const RENDER_SECONDS: &str = "staa.renderSeconds";
/// The attribute `staa render` writes with the fingerprint of the scene and
/// settings (`Scene::fingerprint`): crops that differ in it are of different scenes.
pub const FINGERPRINT: &str = "staa.fingerprint";

fn window_text(w: &Window) -> String {
    format!("{}x{} at ({}, {})", w.width, w.height, w.x, w.y)
}

/// `x0,y0,x1,y1` of the intersection of two windows, if they share a pixel.
fn intersection(a: &Window, b: &Window) -> Option<(i64, i64, i64, i64)> {
    let x0 = (a.x as i64).max(b.x as i64);
    let y0 = (a.y as i64).max(b.y as i64);
    let x1 = a.x_end().min(b.x_end());
    let y1 = a.y_end().min(b.y_end());
    (x0 < x1 && y0 < y1).then_some((x0, y0, x1, y1))
}

/// Attribute equality by bits (a NaN attribute equals itself).
fn same_value(a: &AttrValue, b: &AttrValue) -> bool {
    match (a, b) {
        (AttrValue::F32(x), AttrValue::F32(y)) => x.to_bits() == y.to_bits(),
        (AttrValue::F64(x), AttrValue::F64(y)) => x.to_bits() == y.to_bits(),
        _ => a == b,
    }
}

fn sorted_names(im: &Image) -> Vec<&str> {
    let mut n: Vec<&str> = im.channel_names().collect();
    n.sort_unstable();
    n
}

/// Merges `parts` (each with the file it came from, for messages) into the full
/// frame: an image of the display window's size at its position, not a crop,
/// channels in the first part's order. See the module documentation for the rules.
pub fn merge_crops(parts: &[(PathBuf, Image)]) -> Result<Image> {
    let Some((first_path, first)) = parts.first() else {
        return Err(Error::invalid("staa merge: no input files"));
    };
    let display = first.display_window();
    let names = sorted_names(first);
    for (path, im) in parts {
        check_part(path, im, first_path, &display, &names)?;
    }
    // Before the geometry: two frames of a sequence "overlap" everywhere, and the
    // differing attribute is the better message.
    let attributes = merged_attributes(parts)?;

    // Overlaps, pairwise on the rectangles (a few hundred parts at most in practice).
    for (i, (pa, a)) in parts.iter().enumerate() {
        for (pb, b) in &parts[i + 1..] {
            if let Some((x0, y0, x1, y1)) = intersection(&a.data_window(), &b.data_window()) {
                return Err(Error::invalid(format!(
                    "{} and {} overlap in pixels x {x0}..{x1}, y {y0}..{y1} \
                     (crops given to staa merge must not share pixels)",
                    pa.display(),
                    pb.display()
                )));
            }
        }
    }
    // No overlaps and all inside: complete exactly when the areas add up.
    let covered: u128 = parts.iter().map(|(_, im)| im.pixel_count() as u128).sum();
    let full = display.width as u128 * display.height as u128;
    if covered != full {
        return Err(missing_error(parts, &display, full - covered));
    }

    let (w, h) = (display.width, display.height);
    let mut out = Image::new(w, h);
    out.origin = (display.x, display.y);
    out.attributes = attributes;
    out.channels = first
        .channels
        .iter()
        .map(|c| Channel { name: c.name.clone(), data: vec![0.0f32; w * h] })
        .collect();
    for (_, im) in parts {
        let dx = (im.origin.0 as i64 - display.x as i64) as usize;
        let dy = (im.origin.1 as i64 - display.y as i64) as usize;
        for c in &mut out.channels {
            // check_part made sure every part has this channel.
            let Some(src) = im.channel(&c.name) else { continue };
            for row in 0..im.height {
                let to = (dy + row) * w + dx;
                c.data[to..to + im.width].copy_from_slice(&src[row * im.width..(row + 1) * im.width]);
            }
        }
    }
    Ok(out)
}

fn check_part(path: &Path, im: &Image, first_path: &Path, display: &Window, names: &[&str]) -> Result<()> {
    if im.display_window() != *display {
        return Err(Error::invalid(format!(
            "{} belongs to a frame {}, {} to a frame {}: crops of different frames cannot be merged",
            path.display(),
            window_text(&im.display_window()),
            first_path.display(),
            window_text(display)
        )));
    }
    if !display.contains(&im.data_window()) {
        return Err(Error::invalid_at(
            path,
            None,
            format!(
                "its pixels ({}) are not inside its display window ({})",
                window_text(&im.data_window()),
                window_text(display)
            ),
        ));
    }
    let own = sorted_names(im);
    if own != names {
        let missing: Vec<&str> = names.iter().filter(|n| !own.contains(n)).copied().collect();
        let extra: Vec<&str> = own.iter().filter(|n| !names.contains(n)).copied().collect();
        return Err(Error::invalid(format!(
            "{} has channels [{}], {} has [{}] (missing: [{}], extra: [{}]): all crops need the same channels",
            path.display(),
            own.join(", "),
            first_path.display(),
            names.join(", "),
            missing.join(", "),
            extra.join(", ")
        )));
    }
    Ok(())
}

/// The bounding box of the pixels no part covers, for the error message.
fn missing_error(parts: &[(PathBuf, Image)], display: &Window, missing: u128) -> Error {
    let (w, h) = (display.width, display.height);
    let mut covered = vec![false; w * h];
    for (_, im) in parts {
        let dx = (im.origin.0 as i64 - display.x as i64) as usize;
        let dy = (im.origin.1 as i64 - display.y as i64) as usize;
        for row in dy..dy + im.height {
            covered[row * w + dx..row * w + dx + im.width].fill(true);
        }
    }
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for y in 0..h {
        for x in 0..w {
            if !covered[y * w + x] {
                x0 = x0.min(x);
                y0 = y0.min(y);
                x1 = x1.max(x + 1);
                y1 = y1.max(y + 1);
            }
        }
    }
    let files: Vec<String> = parts.iter().map(|(p, _)| p.display().to_string()).collect();
    let off = |v: usize, o: i32| v as i64 + o as i64;
    Error::invalid(format!(
        "the crops do not cover the {}x{} frame: {missing} pixels are missing, within x {}..{}, y {}..{} \
         (crop files: {})",
        w,
        h,
        off(x0, display.x),
        off(x1, display.x),
        off(y0, display.y),
        off(y1, display.y),
        files.join(", ")
    ))
}

fn merged_attributes(parts: &[(PathBuf, Image)]) -> Result<Vec<(String, AttrValue)>> {
    let (first_path, first) = &parts[0];
    let rest = |im: &Image| -> Vec<(String, AttrValue)> {
        let mut v: Vec<(String, AttrValue)> =
            im.attributes.iter().filter(|(n, _)| n != RENDER_SECONDS).cloned().collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    };
    let reference = rest(first);
    for (path, im) in &parts[1..] {
        let own = rest(im);
        let names_a: Vec<&str> = reference.iter().map(|(n, _)| n.as_str()).collect();
        let names_b: Vec<&str> = own.iter().map(|(n, _)| n.as_str()).collect();
        if names_a != names_b {
            return Err(Error::invalid(format!(
                "{} has header attributes [{}], {} has [{}]: crops of one render have the same attributes",
                path.display(),
                names_b.join(", "),
                first_path.display(),
                names_a.join(", ")
            )));
        }
        // The fingerprint last: a differing setting with an attribute of its own
        // (staa.seed) is the better message.
        let pairs = || reference.iter().zip(&own);
        let named = pairs().filter(|((n, _), _)| n != FINGERPRINT).chain(pairs().filter(|((n, _), _)| n == FINGERPRINT));
        for ((name, a), (_, b)) in named {
            if !same_value(a, b) {
                let what = if name == FINGERPRINT { "different scenes or settings" } else { "different renders" };
                return Err(Error::invalid(format!(
                    "{} has {name} = {b}, {} has {a}: crops of {what} cannot be merged",
                    path.display(),
                    first_path.display()
                )));
            }
        }
    }
    let mut out = first.attributes.clone();
    let seconds: Option<f64> = parts
        .iter()
        .map(|(_, im)| match im.attribute(RENDER_SECONDS) {
            Some(AttrValue::F32(v)) => Some(*v as f64),
            Some(AttrValue::F64(v)) => Some(*v),
            _ => None,
        })
        .sum();
    match seconds {
        Some(s) => {
            let value = match first.attribute(RENDER_SECONDS) {
                Some(AttrValue::F64(_)) => AttrValue::F64(s),
                _ => AttrValue::F32(s as f32),
            };
            // Keep the attribute where the first part had it.
            if let Some(slot) = out.iter_mut().find(|(n, _)| n == RENDER_SECONDS) {
                slot.1 = value;
            }
        }
        None => out.retain(|(n, _)| n != RENDER_SECONDS),
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A full frame with distinct bits in every pixel of every channel.
    fn full_frame(w: usize, h: usize) -> Image {
        let mut im = Image::new(w, h);
        for (k, name) in ["R", "G", "B", "A", "Z", "motion.X"].iter().enumerate() {
            let data = (0..w * h).map(|i| f32::from_bits(0x3f00_0000 + (k * w * h + i) as u32)).collect();
            im.set_channel(*name, data).unwrap();
        }
        im.set_attribute("staa.method", AttrValue::Text("analytic".into()));
        im.set_attribute(RENDER_SECONDS, AttrValue::F32(1.5));
        im
    }

    /// The crop `x0..x1, y0..y1` of `full`, as `staa render --crop` writes it.
    fn crop(full: &Image, x0: usize, y0: usize, x1: usize, y1: usize) -> Image {
        let mut im = Image::new(x1 - x0, y1 - y0);
        for c in &full.channels {
            let mut data = Vec::new();
            for y in y0..y1 {
                data.extend_from_slice(&c.data[y * full.width + x0..y * full.width + x1]);
            }
            im.set_channel(c.name.clone(), data).unwrap();
        }
        im.attributes = full.attributes.clone();
        im.origin = (x0 as i32, y0 as i32);
        im.display = Some(full.data_window());
        im
    }

    fn named(parts: Vec<Image>) -> Vec<(PathBuf, Image)> {
        parts.into_iter().enumerate().map(|(i, im)| (PathBuf::from(format!("part{i}.exr")), im)).collect()
    }

    fn same_bits(a: &Image, b: &Image) -> bool {
        (a.width, a.height, a.origin, a.display) == (b.width, b.height, b.origin, b.display)
            && a.channels.len() == b.channels.len()
            && a.channels.iter().all(|c| {
                b.channel(&c.name)
                    .is_some_and(|d| c.data.iter().zip(d).all(|(x, y)| x.to_bits() == y.to_bits()))
            })
    }

    fn invalid_message(r: Result<Image>) -> String {
        match r {
            Err(Error::Invalid { message, at }) => {
                format!("{}{message}", at.map(|l| format!("{l}: ")).unwrap_or_default())
            }
            Err(other) => panic!("expected Invalid, got {other:?}"),
            Ok(_) => panic!("expected an error"),
        }
    }

    #[test]
    fn four_unequal_crops_rebuild_the_frame() {
        let full = full_frame(13, 9);
        let parts = named(vec![
            crop(&full, 0, 0, 5, 4),
            crop(&full, 5, 0, 13, 4),
            crop(&full, 0, 4, 9, 9),
            crop(&full, 9, 4, 13, 9),
        ]);
        let merged = merge_crops(&parts).unwrap();
        assert!(same_bits(&merged, &full));
        assert!(!merged.is_crop());
        assert_eq!(merged.attribute("staa.method"), Some(&AttrValue::Text("analytic".into())));
        assert_eq!(merged.attribute(RENDER_SECONDS), Some(&AttrValue::F32(6.0)));
        // Any order of the inputs.
        let mut rev = parts.clone();
        rev.reverse();
        assert!(same_bits(&merge_crops(&rev).unwrap(), &full));
        // A single full frame merges to itself.
        assert!(same_bits(&merge_crops(&named(vec![full.clone()])).unwrap(), &full));
    }

    #[test]
    fn overlap_gap_and_mismatch_are_errors_naming_files() {
        let full = full_frame(10, 6);
        let m = invalid_message(merge_crops(&named(vec![crop(&full, 0, 0, 6, 6), crop(&full, 5, 0, 10, 6)])));
        assert!(m.contains("part0.exr") && m.contains("part1.exr") && m.contains("x 5..6, y 0..6"), "{m}");

        let m = invalid_message(merge_crops(&named(vec![crop(&full, 0, 0, 4, 6), crop(&full, 6, 0, 10, 6)])));
        assert!(m.contains("12 pixels are missing") && m.contains("x 4..6, y 0..6"), "{m}");
        assert!(m.contains("part0.exr") && m.contains("part1.exr"), "{m}");

        let mut other = crop(&full, 5, 0, 10, 6);
        other.display = Some(Window::new(0, 0, 10, 7));
        let m = invalid_message(merge_crops(&named(vec![crop(&full, 0, 0, 5, 6), other])));
        assert!(m.contains("part1.exr") && m.contains("10x7"), "{m}");

        let mut fewer = crop(&full, 5, 0, 10, 6);
        fewer.channels.retain(|c| c.name != "motion.X");
        let m = invalid_message(merge_crops(&named(vec![crop(&full, 0, 0, 5, 6), fewer])));
        assert!(m.contains("part1.exr") && m.contains("missing: [motion.X]"), "{m}");

        let mut seed = crop(&full, 5, 0, 10, 6);
        seed.set_attribute("staa.method", AttrValue::Text("stochastic".into()));
        let m = invalid_message(merge_crops(&named(vec![crop(&full, 0, 0, 5, 6), seed])));
        assert!(m.contains("staa.method") && m.contains("part1.exr"), "{m}");
        assert!(m.contains("= \"stochastic\"") && !m.contains("Text("), "no debug text: {m}");
        let mut print = crop(&full, 5, 0, 10, 6);
        let mut first = crop(&full, 0, 0, 5, 6);
        first.set_attribute(FINGERPRINT, AttrValue::Text("0123456789abcdef".into()));
        print.set_attribute(FINGERPRINT, AttrValue::Text("fedcba9876543210".into()));
        let m = invalid_message(merge_crops(&named(vec![first, print])));
        assert!(m.contains("different scenes or settings") && m.contains("\"fedcba9876543210\""), "{m}");

        let mut outside = crop(&full, 5, 0, 10, 6);
        outside.origin = (6, 0);
        let m = invalid_message(merge_crops(&named(vec![crop(&full, 0, 0, 5, 6), outside])));
        assert!(m.contains("part1.exr") && m.contains("not inside"), "{m}");

        assert!(invalid_message(merge_crops(&[])).contains("no input"));

        // Render seconds: dropped when a part lacks them.
        let mut a = crop(&full, 0, 0, 5, 6);
        let b = crop(&full, 5, 0, 10, 6);
        a.attributes.retain(|(n, _)| n != RENDER_SECONDS);
        let merged = merge_crops(&named(vec![a.clone(), b.clone()])).unwrap();
        assert_eq!(merged.attribute(RENDER_SECONDS), None);
        assert_eq!(merged.attribute("staa.method"), Some(&AttrValue::Text("analytic".into())));
        // Another attribute missing from one part is an error.
        let mut c = b.clone();
        c.attributes.retain(|(n, _)| n != "staa.method");
        let m = invalid_message(merge_crops(&named(vec![a, c])));
        assert!(m.contains("attributes") && m.contains("part1.exr"), "{m}");
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: std::env::var("STAA_PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(64),
            .. ProptestConfig::default()
        })]

        /// Any guillotine split of any frame, in any order, merges to the frame;
        /// dropping a part is always reported as missing pixels.
        #[test]
        fn prop_any_split_merges_exactly(w in 1usize..24, h in 1usize..24, cuts in prop::collection::vec((any::<bool>(), 0.0f64..1.0), 0..6), rot in 0usize..8) {
            let full = full_frame(w, h);
            let mut rects = vec![(0usize, 0usize, w, h)];
            for (vertical, at) in cuts {
                let (i, _) = rects.iter().enumerate().max_by_key(|(_, r)| (r.2 - r.0) * (r.3 - r.1)).unwrap();
                let (x0, y0, x1, y1) = rects[i];
                if vertical && x1 - x0 >= 2 {
                    let x = x0 + 1 + ((x1 - x0 - 1) as f64 * at) as usize;
                    let x = x.min(x1 - 1);
                    rects[i] = (x0, y0, x, y1);
                    rects.push((x, y0, x1, y1));
                } else if !vertical && y1 - y0 >= 2 {
                    let y = (y0 + 1 + ((y1 - y0 - 1) as f64 * at) as usize).min(y1 - 1);
                    rects[i] = (x0, y0, x1, y);
                    rects.push((x0, y, x1, y1));
                }
            }
            let n = rects.len();
            rects.rotate_left(rot % n);
            let parts = named(rects.iter().map(|r| crop(&full, r.0, r.1, r.2, r.3)).collect());
            let merged = merge_crops(&parts).unwrap();
            prop_assert!(same_bits(&merged, &full));
            if n > 1 {
                let m = invalid_message(merge_crops(&parts[1..]));
                prop_assert!(m.contains("missing"), "{}", m);
            }
        }
    }
}
