//! `staa diff A.exr B.exr [--json]`: RMSE, PSNR and the largest difference over
//! R, G, B (see [`staa::output::diff`]). Reads two files, writes only to stdout
//! (a failure to write there is an error, exit 1).

use staa::output;
use staa::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub(super) struct DiffArgs {
    a: PathBuf,
    b: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

pub(super) fn run(args: &DiffArgs) -> Result<()> {
    let a = output::read_exr(&args.a)?;
    let b = output::read_exr(&args.b)?;
    let d = output::diff(&a, &b)?;
    if args.json {
        let json = serde_json::json!({ "rmse": d.rmse, "psnr": if d.psnr.is_finite() { serde_json::json!(d.psnr) } else { serde_json::json!("inf") }, "max_abs": d.max_abs, "pixels": d.pixels });
        super::print_stdout(&format!("{}\n", serde_json::to_string_pretty(&json).unwrap_or_default()))
    } else {
        super::print_stdout(&format!(
            "rmse {:.6e}  psnr {:.2} dB  max_abs {:.6e}  ({} pixels)\n",
            d.rmse, d.psnr, d.max_abs, d.pixels
        ))
    }
}
