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
mod outputs;
mod progress;
mod render;

use staa::{Error, Result};
use clap::{Parser, Subcommand};
use std::io::Write;
use std::path::Path;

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

/// Writes a line on stderr. A failure to write it is ignored: stderr is where it
/// would be reported (`eprintln!` would panic instead).
/// Control characters in it (from a file name or a scene's name) are escaped, as
/// in every error message.
pub(crate) fn note(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{}", staa::error::printable_text(line));
    let _ = err.flush();
}

/// Writes `text` on stdout, where a command's result goes (`staa diff`): a failure
/// (a full disk, a closed pipe) is an [`Error::Write`], exit 1.
pub(crate) fn print_stdout(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|e| Error::write(Path::new("standard output"), e))
}

/// Runs the command line; returns the process exit code.
///
/// Output to stdout and stderr never panics: messages on stderr ignore write
/// errors, results on stdout that cannot be written fail with exit 1. A panic
/// (a bug) is an internal error: exit 1, like every other failure that is not the
/// user's input.
pub fn main() -> u8 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version go to stdout: failing to print them is a failure.
            let printed = e.print();
            return if e.use_stderr() {
                2
            } else if printed.is_err() {
                1
            } else {
                0
            };
        }
    };
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| cli.command.run())) {
        Ok(Ok(())) => 0,
        Ok(Err(e)) => {
            note(&format!("staa: error: {e}"));
            e.exit_code()
        }
        Err(_) => {
            note("staa: error: internal error (a panic, reported above)");
            1
        }
    }
}
