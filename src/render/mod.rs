//! Rendering. Stub.
