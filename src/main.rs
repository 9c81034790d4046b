use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(staa::cli::main())
}
