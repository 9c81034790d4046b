//! Image output: multichannel OpenEXR, 8-bit PNG previews, and image comparison.
//!
//! Why it exists: the renderer produces float channels (`R,G,B,A,Z`, `motion.X`, ...)
//! that compositing tools must read, and the CLI and the tests compare renders
//! against references. This module owns every byte staa writes to an image file.
//!
//! What it may touch: the file system (only the output paths and temporary files
//! beside them; the inputs it is asked to read), the `exr` and `png` crates. It
//! knows nothing of scenes or rendering (except the image size limits of the scene
//! loader, which [`read_exr`] applies to what it reads); the renderer hands it an
//! [`Image`] of named `f32` channels.
//!
//! How the parts relate:
//!
//! * [`Image`] / [`Channel`] / [`AttrValue`] (in `image.rs`) — the in-memory image:
//!   named `f32` channels, row-major, row 0 at the top, plus header attributes.
//! * [`write_exr`] / [`read_exr`] (in `exr_file.rs`) — single-part scan-line OpenEXR,
//!   increasing line order, ZIP compression, dotted channel names in one layer.
//! * [`write_png_preview`] / [`write_heatmap_png`] (in `png_file.rs`) — 8-bit sRGB
//!   previews and colour-ramp maps (sample counts, differences).
//! * [`merge_crops`] (in `merge.rs`) — crops back into their full frame, bit for
//!   bit, with the checks that they belong together and tile it exactly.
//! * [`diff`] (in `diff.rs`) — RMSE / PSNR / max difference over R, G, B.
//! * [`cryptomatte`] — Cryptomatte building blocks: ID hashes, the manifest, header
//!   attributes, rank channel names and per-pixel ranking (not yet written by the
//!   renderer).
//! * `atomic.rs` — every file is written to a temporary file in the target's
//!   directory, fsynced and renamed over the target, so a crash or an error never
//!   leaves a truncated image behind.
//! * [`Target`] / [`OutputSet`] (in `target.rs`) — what an output path names (a
//!   file, a symlink to follow, a device or FIFO to write through, something to
//!   refuse), checked before rendering; files compared by device and inode; a
//!   frame's outputs staged and committed together, all or nothing.

mod atomic;
pub mod cryptomatte;
mod diff;
mod exr_file;
mod image;
mod merge;
mod png_file;
mod target;

pub use diff::{abs_diff_map, diff, DiffStats};
pub use exr_file::{read_exr, write_exr};
pub use image::{AttrValue, Channel, Image, Window};
pub use merge::{merge_crops, RENDER_SECONDS};
pub use png_file::{
    heatmap_colour, linear_to_srgb, linear_to_srgb8, write_heatmap_png, write_png_preview,
};
pub use target::{check_name, file_id, FileId, OutputSet, Target};
