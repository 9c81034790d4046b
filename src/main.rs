//! The `staa` binary: the command line ([`cli`]: `staa render`, `merge`, `diff`,
//! `bench`) and the benchmark harness behind `staa bench` ([`bench`]: git calls,
//! `/proc` reading, criterion files, plots), over the renderer library `staa`.
//! Neither is part of the library, which is the renderer only.

#![forbid(unsafe_op_in_unsafe_fn)]
#![deny(unsafe_code)]

mod bench;
mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(cli::main())
}
