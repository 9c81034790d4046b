//! The output files of `staa render` and `staa merge`, checked before anything is
//! rendered or read: every path must be able to take a file (see
//! [`staa::output::Target`] for what a path may name: a new or existing file, a
//! symlink followed to one, a character device or FIFO written through), no output
//! may be an input (the scene file, an OBJ or texture it reads, a crop being
//! merged) or another output, compared as files (device and inode), not spellings.
//! Every error is [`Error::Invalid`] (exit 2) naming the option, or the scene line
//! of `[output] path`, and the path.
//!
//! Touches: the file system at the output paths (a probe file is created and
//! removed in each output folder) and the metadata of the inputs.

use staa::output::{check_name, file_id, FileId, Target};
use staa::scene::ValueOrigin;
use staa::{Error, Result};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// How an output's name came to be, for messages.
#[derive(Debug, Clone)]
pub(super) enum Origin {
    /// A command-line option (`-o`, `--preview`, ...).
    Flag(&'static str),
    /// The scene's `[output] path`.
    Scene(ValueOrigin),
    /// The name staa chose (`SCENE.exr`).
    Default,
}

impl Origin {
    /// An error about `path` coming from here.
    pub(super) fn error(&self, path: &Path, why: impl std::fmt::Display) -> Error {
        match self {
            Origin::Flag(flag) => Error::invalid(format!("{flag} {}: {why}", path.display())),
            // The value as written, quoted: it may be empty or end in `/`.
            Origin::Scene(o) if Path::new(&o.text) == path => o.error(format!("{:?}: {why}", o.text)),
            Origin::Scene(o) => o.error(format!("{:?} ({}): {why}", o.text, path.display())),
            Origin::Default => Error::invalid(format!("the output {} (the default name): {why}", path.display())),
        }
    }

    fn describe(&self, path: &Path) -> String {
        match self {
            Origin::Flag(flag) => format!("{flag} {}", path.display()),
            Origin::Scene(o) => format!("{} {}", o.key, path.display()),
            Origin::Default => format!("the output {}", path.display()),
        }
    }
}

/// One output of a frame: where its name came from, the path, the checked target.
#[derive(Debug, Clone)]
pub(super) struct Output {
    pub origin: Origin,
    pub path: PathBuf,
    pub target: Target,
}

impl Output {
    /// Resolves `path` as an output named by `origin`.
    pub(super) fn resolve(origin: &Origin, path: &Path) -> Result<Output> {
        if let Origin::Scene(o) = origin {
            // The name as written: resolving it against the scene's folder turns
            // "" into "folder/".
            check_name(Path::new(&o.text)).map_err(|e| origin.error(path, e))?;
        }
        let target = Target::resolve(path).map_err(|e| origin.error(path, e))?;
        Ok(Output { origin: origin.clone(), path: path.to_path_buf(), target })
    }

    fn describe(&self) -> String {
        self.origin.describe(&self.path)
    }
}

/// The files being read, by identity, with how to name each in messages.
#[derive(Debug, Default)]
pub(super) struct Inputs(HashMap<FileId, String>);

impl Inputs {
    /// `path`, named `what` ("the scene file", "the crop"), if it exists.
    pub(super) fn add(&mut self, path: &Path, what: &str) {
        if let Some(id) = file_id(path) {
            self.0.entry(id).or_insert_with(|| format!("{what} {}", path.display()));
        }
    }

    /// The OBJ meshes and textures a scene read (`Scene::inputs`).
    pub(super) fn add_scene(&mut self, files: &[PathBuf]) {
        for p in files {
            self.add(p, "read by the scene:");
        }
    }

    /// Refuses `out` when it is one of the inputs.
    pub(super) fn check(&self, out: &Output) -> Result<()> {
        match self.0.get(out.target.id()) {
            Some(input) => Err(out.origin.error(&out.path, format!("this would overwrite an input ({input})"))),
            None => Ok(()),
        }
    }
}

/// Checks a set of outputs (one frame's, or every frame's of a job) against each
/// other: two outputs that are one file are refused, except a character device or
/// FIFO, which takes them one after the other.
#[derive(Debug, Default)]
pub(super) struct Distinct(HashMap<FileId, String>);

impl Distinct {
    /// Adds `out`; `label` prefixes its description (`frame 3: `).
    pub(super) fn add(&mut self, out: &Output, label: &str) -> Result<()> {
        if out.target.is_stream() {
            return Ok(());
        }
        let me = format!("{label}{}", out.describe());
        match self.0.get(out.target.id()) {
            Some(other) => Err(out.origin.error(&out.path, format!("the same file as {other}; every output needs its own file"))),
            None => {
                self.0.insert(out.target.id().clone(), me);
                Ok(())
            }
        }
    }
}
