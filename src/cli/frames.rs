//! Frame lists and output-name patterns of `staa render --frames`.
//!
//! Why it exists: a farm manager hands each task a list of frames (`1-100`,
//! `1-100x2`, `1,5,9`, `1-10,20,30-40x5`) and an output name with a frame
//! placeholder (`out.####.exr`). This module turns those strings into frame
//! numbers and file names, and rejects anything it cannot read with
//! [`Error::Invalid`] (exit code 2). It touches nothing but strings.
//!
//! Grammar: `SPEC = ITEM ("," ITEM)*`, `ITEM = N | A "-" B | A "-" B "x" S` with
//! non-negative decimal integers, `A <= B`, `S >= 1`; spaces around items and
//! numbers are allowed. `A-BxS` is `A, A+S, A+2S, ...` up to `B`. Frames come in
//! the order written; a frame listed twice is rendered once (at its first place).
//! Negative frame numbers are not part of the grammar (a leading `-` is an error).

use staa::{Error, Result};
use std::path::{Path, PathBuf};

/// Largest frame number accepted (it must fit the EXR `staa.frame` int attribute).
pub const MAX_FRAME: u32 = i32::MAX as u32;
/// Largest number of frames one command may render.
pub const MAX_FRAMES: usize = 1_000_000;

/// Parses a `--frames` spec into frame numbers, in the order written, without
/// repeats.
pub fn parse_frames(spec: &str) -> Result<Vec<u32>> {
    let bad = |why: &str| {
        Error::invalid(format!(
            "--frames {spec:?}: {why}; expected e.g. 1-100, 1-100x2, 1,5,9 or 1-10,20,30-40x5"
        ))
    };
    if spec.trim().is_empty() {
        return Err(bad("empty frame list"));
    }
    let mut frames = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for item in spec.split(',') {
        let item = item.trim();
        if item.is_empty() {
            return Err(bad("empty item between commas"));
        }
        let (range, step) = match item.split_once(['x', 'X']) {
            Some((r, s)) => (r, Some(number(s).ok_or_else(|| bad(&format!("bad step in {item:?}")))?)),
            None => (item, None),
        };
        let (first, last) = match range.split_once('-') {
            Some((a, b)) => {
                let a = number(a).ok_or_else(|| bad(&format!("bad range start in {item:?}")))?;
                let b = number(b).ok_or_else(|| bad(&format!("bad range end in {item:?}")))?;
                (a, b)
            }
            None if step.is_some() => return Err(bad(&format!("a step needs a range A-BxS, found {item:?}"))),
            None => {
                let n = number(range).ok_or_else(|| bad(&format!("{item:?} is not a frame number")))?;
                (n, n)
            }
        };
        let step = step.unwrap_or(1);
        if step == 0 {
            return Err(bad(&format!("the step in {item:?} must be at least 1")));
        }
        if first > last {
            return Err(bad(&format!("the range {item:?} ends before it starts")));
        }
        if last > MAX_FRAME as u64 {
            return Err(bad(&format!("frame {last} is larger than {MAX_FRAME}")));
        }
        let count = (last - first) / step + 1;
        if frames.len() as u64 + count > MAX_FRAMES as u64 {
            return Err(bad(&format!("more than {MAX_FRAMES} frames")));
        }
        let mut f = first;
        while f <= last {
            if seen.insert(f) {
                frames.push(f as u32);
            }
            f += step;
        }
    }
    Ok(frames)
}

/// A non-negative decimal integer with optional surrounding spaces (no sign).
fn number(s: &str) -> Option<u64> {
    let s = s.trim();
    if s.is_empty() || s.len() > 12 || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

/// The run of `#` in `pattern`: `(byte start, length)`. `Ok(None)` when there is
/// none; an error when there are several runs (which one would be the frame?).
pub fn frame_placeholder(pattern: &Path) -> Result<Option<(usize, usize)>> {
    let s = pattern.to_string_lossy();
    let mut runs = Vec::new();
    let b = s.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'#' {
            let start = i;
            while i < b.len() && b[i] == b'#' {
                i += 1;
            }
            runs.push((start, i - start));
        } else {
            i += 1;
        }
    }
    match runs.len() {
        0 => Ok(None),
        1 => Ok(Some(runs[0])),
        _ => Err(Error::invalid(format!(
            "{}: {} runs of `#`; a frame pattern has one, e.g. out.####.exr",
            pattern.display(),
            runs.len()
        ))),
    }
}

/// `pattern` with its run of `#` replaced by `frame`, zero-padded to the run's
/// length (`out.####.exr`, 7 → `out.0007.exr`; 12345 → `out.12345.exr`). A pattern
/// without `#` is returned as it is.
pub fn frame_path(pattern: &Path, frame: u32) -> Result<PathBuf> {
    Ok(match frame_placeholder(pattern)? {
        None => pattern.to_path_buf(),
        Some((start, len)) => {
            let s = pattern.to_string_lossy();
            PathBuf::from(format!("{}{:0len$}{}", &s[..start], frame, &s[start + len..]))
        }
    })
}

/// Checks an output pattern against the number of frames: several frames need a
/// `#` run (else every frame would overwrite the same file), and a `#` run needs
/// `--frames`. `what` names the option in messages (`-o`, `--stats`, ...).
pub fn check_pattern(what: &str, pattern: &Path, frames: Option<usize>) -> Result<()> {
    let placeholder = frame_placeholder(pattern)
        .map_err(|e| Error::invalid(format!("{what}: {e}")))?;
    match (placeholder, frames) {
        (None, Some(n)) if n > 1 => Err(Error::invalid(format!(
            "{what} {}: {n} frames would all be written to this one file; put a run of `#` \
             where the frame number goes, e.g. out.####.exr",
            pattern.display()
        ))),
        (Some(_), None) => Err(Error::invalid(format!(
            "{what} {}: the name has a `#` frame placeholder but no --frames was given",
            pattern.display()
        ))),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn grammar() {
        assert_eq!(parse_frames("1-5").unwrap(), vec![1, 2, 3, 4, 5]);
        assert_eq!(parse_frames("1-10x3").unwrap(), vec![1, 4, 7, 10]);
        assert_eq!(parse_frames("1-100x2").unwrap().len(), 50);
        assert_eq!(parse_frames("1,5,9").unwrap(), vec![1, 5, 9]);
        assert_eq!(parse_frames("7").unwrap(), vec![7]);
        assert_eq!(parse_frames("0").unwrap(), vec![0]);
        assert_eq!(parse_frames("3-3").unwrap(), vec![3]);
        assert_eq!(
            parse_frames("1-10,20,30-40x5").unwrap(),
            vec![1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 20, 30, 35, 40]
        );
        assert_eq!(parse_frames(" 9 , 2 - 4 X 2 ").unwrap(), vec![9, 2, 4]);
        // Order as written, repeats dropped.
        assert_eq!(parse_frames("5,1-6x2,5,2").unwrap(), vec![5, 1, 3, 2]);
        assert_eq!(parse_frames("2147483647").unwrap(), vec![MAX_FRAME]);
    }

    #[test]
    fn bad_specs() {
        for spec in [
            "", " ", ",", "1,", ",1", "1,,2", "a", "1-", "-1", "-3-5", "5-1", "1-5x0", "1-5x", "x2",
            "3x2", "1-5x2x3", "1.5", "1-2-3", "+1", "1e3", "2147483648", "0-2147483648",
            "0-99999999999", "１", "0-2000000",
        ] {
            match parse_frames(spec) {
                Err(Error::Invalid { message, .. }) => assert!(message.contains("--frames"), "{spec}: {message}"),
                other => panic!("{spec:?}: expected Invalid, got {other:?}"),
            }
        }
    }

    #[test]
    fn patterns() {
        let p = Path::new("renders/out.####.exr");
        assert_eq!(frame_path(p, 7).unwrap(), PathBuf::from("renders/out.0007.exr"));
        assert_eq!(frame_path(p, 12345).unwrap(), PathBuf::from("renders/out.12345.exr"));
        assert_eq!(frame_path(Path::new("f#.exr"), 3).unwrap(), PathBuf::from("f3.exr"));
        assert_eq!(frame_path(Path::new("plain.exr"), 3).unwrap(), PathBuf::from("plain.exr"));
        assert!(frame_path(Path::new("a##/b##.exr"), 3).is_err());
        assert_eq!(frame_placeholder(Path::new("x.###.exr")).unwrap(), Some((2, 3)));

        assert!(check_pattern("-o", Path::new("a.exr"), Some(1)).is_ok());
        assert!(check_pattern("-o", Path::new("a.exr"), None).is_ok());
        assert!(check_pattern("-o", Path::new("a.#.exr"), Some(5)).is_ok());
        assert!(check_pattern("-o", Path::new("a.exr"), Some(2)).is_err());
        assert!(check_pattern("-o", Path::new("a.##.exr"), None).is_err());
        assert!(check_pattern("-o", Path::new("a.#.#.exr"), Some(2)).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: std::env::var("STAA_PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(256),
            .. ProptestConfig::default()
        })]

        /// Against a brute-force reading of the grammar: every item expanded by
        /// filtering all frames up to the largest one.
        #[test]
        fn prop_matches_brute_force(items in prop::collection::vec((0u32..60, 0u32..60, 0u32..6, 0u8..3), 1..5)) {
            let mut spec = Vec::new();
            let mut want: Vec<u32> = Vec::new();
            let mut valid = true;
            for &(a, b, s, kind) in &items {
                match kind {
                    0 => { spec.push(a.to_string()); if !want.contains(&a) { want.push(a); } }
                    1 => {
                        spec.push(format!("{a}-{b}"));
                        if a > b { valid = false; }
                        for f in 0..60 { if f >= a && f <= b && !want.contains(&f) { want.push(f); } }
                    }
                    _ => {
                        spec.push(format!("{a}-{b}x{s}"));
                        if a > b || s == 0 { valid = false; }
                        else { for f in 0..60 { if f >= a && f <= b && (f - a) % s == 0 && !want.contains(&f) { want.push(f); } } }
                    }
                }
            }
            let spec = spec.join(",");
            match parse_frames(&spec) {
                Ok(got) => { prop_assert!(valid, "{} accepted", spec); prop_assert_eq!(got, want); }
                Err(_) => prop_assert!(!valid, "{} rejected", spec),
            }
        }

        /// Any padded name parses back to the frame.
        #[test]
        fn prop_pattern_round_trip(frame in 0u32..MAX_FRAME, pad in 1usize..9) {
            let p = PathBuf::from(format!("dir/shot.{}.exr", "#".repeat(pad)));
            let name = frame_path(&p, frame).unwrap().to_string_lossy().into_owned();
            let digits = &name["dir/shot.".len()..name.len() - 4];
            prop_assert!(digits.len() >= pad);
            prop_assert_eq!(digits.parse::<u32>().unwrap(), frame);
        }
    }
}
