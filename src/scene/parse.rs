//! The TOML scene format (documented in `scenes/README.md`). Stub.
