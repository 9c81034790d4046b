//! The `staa` command line: `staa render`, `staa merge`, `staa diff`, `staa bench`.
//!
//! Exit codes: 0 success; 2 bad input or usage (the message names the file and
//! line where there is one); 1 any other failure (write errors, interruption by
//! SIGINT/SIGTERM, internal errors). No output file is left behind on failure:
//! every file is written to a temporary name and renamed into place only when
//! complete.
//!
//! Layout: this file parses the command line and dispatches; each subcommand lives
//! in its own module under `src/cli/` with an `Args` struct (clap) and a
//! `run(&Args) -> Result<()>`. Adding a subcommand is a `mod` line, an enum variant
//! and a match arm.

mod bench;
mod diff;
pub mod frames;
mod merge;
mod progress;
mod render;

use staa::Result;
use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "staa", version, about = "Spatial-temporal antialiasing motion-blur renderer")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Parsed once per process: the size of the largest variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
enum Command {
    /// Render a scene file (a frame, a frame list, a crop window) to OpenEXR.
    Render(render::RenderArgs),
    /// Assemble crop EXRs (staa render --crop) into the full frame, bit for bit.
    Merge(merge::MergeArgs),
    /// Compare two EXR images over R, G, B: RMSE, PSNR, max absolute difference.
    Diff(diff::DiffArgs),
    /// Measure run time against error (and scaling, backends, the Fig. 5 ladder);
    /// writes OUT/BENCHMARKS.md, OUT/bench/*.png, *.csv, *.json.
    Bench(bench::BenchArgs),
}

impl Command {
    fn run(&self) -> Result<()> {
        match self {
            Command::Render(args) => render::run(args),
            Command::Merge(args) => merge::run(args),
            Command::Diff(args) => diff::run(args),
            Command::Bench(args) => bench::run(args),
        }
    }
}

/// Most worker threads `--threads` accepts (a thread pool of 10⁵ threads exhausts
/// the machine's memory before it renders anything).
pub const MAX_THREADS: usize = 1024;

/// Runs the command line; returns the process exit code.
pub fn main() -> u8 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    match cli.command.run() {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("staa: error: {e}");
            e.exit_code()
        }
    }
}
