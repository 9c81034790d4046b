//! `staa merge CROP.exr... -o FULL.exr`: reads crop files written by
//! `staa render --crop`, assembles them with [`staa::output::merge_crops`] (same
//! display window and channels, same scene fingerprint, no overlaps, no gaps) and
//! writes the full frame atomically. The output is checked before any input is read
//! (it can take a file; it is none of the inputs, compared as files). Reads the
//! inputs, writes only the output (and messages on stderr).

use super::outputs::{Inputs, Origin, Output};
use staa::output::{self, OutputSet};
use staa::Result;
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
    let out = Output::resolve(&Origin::Flag("-o"), &args.output)?;
    let mut inputs = Inputs::default();
    for p in &args.inputs {
        inputs.add(p, "the crop");
    }
    inputs.check(&out)?;
    let mut parts = Vec::with_capacity(args.inputs.len());
    for path in &args.inputs {
        let im = output::read_exr(path)?;
        parts.push((path.clone(), im));
    }
    let merged = output::merge_crops(&parts)?;
    let (width, height) = (merged.width, merged.height);
    let mut set = OutputSet::new();
    set.stage_exr(&out.target, merged)?;
    set.commit()?;
    if !args.quiet {
        super::note(&format!(
            "staa: merged {} crops into {} ({}x{}) in {:.2} s",
            parts.len(),
            args.output.display(),
            width,
            height,
            start.elapsed().as_secs_f64()
        ));
    }
    Ok(())
}
