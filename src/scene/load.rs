//! Loading a parsed scene into render space. Stub.

use super::Scene;
use crate::Result;
use std::path::Path;

/// Reads, parses and loads the scene file at `path`, applying `--set key=value`
/// overrides (dotted keys into the scene document) before validation.
pub fn load_scene(_path: &Path, _overrides: &[(String, String)]) -> Result<Scene> {
    todo!("helper C")
}
