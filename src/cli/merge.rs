//! `staa merge CROP.exr... -o FULL.exr`: reads crop files written by
//! `staa render --crop`, assembles them with [`staa::output::merge_crops`] (same
//! display window and channels, no overlaps, no gaps) and writes the full frame
//! atomically. Reads the inputs, writes only the output.

use staa::output;
use staa::{Error, Result};
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Args)]
pub(super) struct MergeArgs {
    /// Crop EXRs of one frame (each knows its place: data window in display window).
    #[arg(required = true, value_name = "CROP.exr")]
    inputs: Vec<PathBuf>,
    /// The full-frame EXR to write.
    #[arg(short, long, value_name = "FULL.exr")]
    output: PathBuf,
    /// No message on success.
    #[arg(long, short)]
    quiet: bool,
}

pub(super) fn run(args: &MergeArgs) -> Result<()> {
    let start = Instant::now();
    if args.inputs.iter().any(|p| p == &args.output) {
        return Err(Error::invalid(format!(
            "-o {}: the output is also one of the inputs",
            args.output.display()
        )));
    }
    let mut parts = Vec::with_capacity(args.inputs.len());
    for path in &args.inputs {
        let im = output::read_exr(path)?;
        parts.push((path.clone(), im));
    }
    let merged = output::merge_crops(&parts)?;
    output::write_exr(&args.output, &merged)?;
    if !args.quiet {
        eprintln!(
            "staa: merged {} crops into {} ({}x{}) in {:.2} s",
            parts.len(),
            args.output.display(),
            merged.width,
            merged.height,
            start.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
