//! The `staa` command line. Stub.
pub fn main() -> u8 { 0 }
