//! Reconstruction filters. Stub.
