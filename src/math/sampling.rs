//! Deterministic sampling. Stub.
