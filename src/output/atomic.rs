//! Atomic file replacement: write into a temporary file in the target's directory,
//! flush and fsync it, rename it over the target. On any error (or a panic in the
//! encoder) the temporary file is removed and an existing target is left untouched,
//! so a crash never leaves a truncated image where a good one, or none, was.
//!
//! Notes: the temporary file is `.<name>.<pid>.<n>.staa-tmp` beside the target (the
//! same file system, so the rename is atomic on POSIX). This layer takes the target
//! as a plain file path; what an output path really names (a symlink to follow, a
//! device to write through, a folder to refuse) is decided before, in `target.rs`.
//! Writing is split in two steps, [`StagedFile::write`] and [`StagedFile::commit`],
//! so that several outputs can all be written before any is renamed into place.
//! After the rename the directory is fsynced so the rename itself survives a power
//! loss; file systems that cannot fsync a directory are tolerated (that step is
//! best-effort).

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, ErrorKind, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::{Error, Result};

/// Suffix of the temporary files, so tests (and people) can recognise leftovers.
pub(crate) const TEMP_SUFFIX: &str = ".staa-tmp";

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// Removes the temporary file on drop unless the rename succeeded.
struct TempGuard {
    path: PathBuf,
    armed: bool,
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        if self.armed {
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// A writer the encoders accept: a buffered temporary file, or memory for an output
/// that is streamed to a device (OpenEXR needs `Seek` to write its offset table).
pub(crate) trait WriteSeek: Write + Seek {}
impl<T: Write + Seek + ?Sized> WriteSeek for T {}

/// A file written completely to a temporary name beside its target, flushed and
/// fsynced, but not yet renamed over it. Dropped without [`StagedFile::commit`],
/// the temporary is removed and the target is untouched.
pub(crate) struct StagedFile {
    guard: TempGuard,
    target: PathBuf,
    /// The path named in messages (what the user wrote).
    shown: PathBuf,
}

impl StagedFile {
    /// Writes the temporary for `target` (a file path; its folder must exist).
    /// `encode` writes the whole content; its errors are returned as they are
    /// (after the cleanup). I/O failures of the surrounding steps are
    /// [`Error::Write`] naming `shown`.
    pub(crate) fn write(
        target: &Path,
        shown: &Path,
        encode: impl FnOnce(&mut dyn WriteSeek) -> Result<()>,
    ) -> Result<StagedFile> {
        let file_name = target.file_name().ok_or_else(|| {
            Error::write(shown, std::io::Error::new(ErrorKind::InvalidInput, "not a file path"))
        })?;
        let dir = dir_of(target);
        let (file, guard) =
            create_temp(dir, &file_name.to_string_lossy()).map_err(|e| Error::write(shown, e))?;
        let mut writer = BufWriter::new(file);
        encode(&mut writer)?;
        let file = writer
            .into_inner()
            .map_err(|e| Error::write(shown, e.into_error()))?;
        file.sync_all().map_err(|e| Error::write(shown, e))?;
        drop(file);
        Ok(StagedFile { guard, target: target.to_path_buf(), shown: shown.to_path_buf() })
    }

    /// Renames the temporary over the target and makes the rename durable (the
    /// folder's fsync is best-effort: not every file system allows it).
    pub(crate) fn commit(mut self) -> Result<()> {
        fs::rename(&self.guard.path, &self.target).map_err(|e| Error::write(&self.shown, e))?;
        self.guard.armed = false;
        if let Ok(d) = File::open(dir_of(&self.target)) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

/// The folder a file path is in (`.` for a bare name).
fn dir_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Writes `path` atomically: [`StagedFile::write`], then [`StagedFile::commit`].
/// `path` is taken as a plain file path (a symlink there is replaced; see
/// `target.rs` for what staa's outputs do with links and devices).
#[cfg(test)]
pub(crate) fn write_atomically(
    path: &Path,
    encode: impl FnOnce(&mut dyn WriteSeek) -> Result<()>,
) -> Result<()> {
    StagedFile::write(path, path, encode)?.commit()
}

/// Probes whether a temporary file can be created in `dir` (permissions, a
/// read-only file system) by creating one and removing it at once.
pub(crate) fn probe_dir(dir: &Path) -> std::io::Result<()> {
    create_temp(dir, "probe").map(drop)
}

fn create_temp(dir: &Path, name: &str) -> std::io::Result<(File, TempGuard)> {
    let pid = std::process::id();
    let mut tries = 0;
    loop {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{name}.{pid}.{n}{TEMP_SUFFIX}"));
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => {
                return Ok((
                    f,
                    TempGuard {
                        path: tmp,
                        armed: true,
                    },
                ))
            }
            // A leftover of a killed process with a recycled pid: take the next n.
            Err(e) if e.kind() == ErrorKind::AlreadyExists && tries < 100 => tries += 1,
            Err(e) => return Err(e),
        }
    }
}

/// Writes raw bytes atomically.
#[cfg(test)]
pub(crate) fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomically(path, |w| {
        w.write_all(bytes).map_err(|e| Error::write(path, e))
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Names of leftover temporary files in `dir`.
    pub(crate) fn temp_leftovers(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.ends_with(TEMP_SUFFIX))
                    .collect()
            })
            .unwrap_or_default()
    }

    #[test]
    fn writes_and_replaces() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        write_bytes_atomically(&p, b"first").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"first");
        write_bytes_atomically(&p, b"second, longer").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"second, longer");
        assert!(temp_leftovers(dir.path()).is_empty());
    }

    #[test]
    fn encoder_error_keeps_old_file_and_removes_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        write_bytes_atomically(&p, b"good").unwrap();
        let r = write_atomically(&p, |w| {
            w.write_all(&[7u8; 100_000]).unwrap();
            Err(Error::Internal("encoder failed".into()))
        });
        assert!(matches!(r, Err(Error::Internal(_))));
        assert_eq!(fs::read(&p).unwrap(), b"good");
        assert!(
            temp_leftovers(dir.path()).is_empty(),
            "{:?}",
            temp_leftovers(dir.path())
        );
    }

    #[test]
    fn encoder_panic_removes_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        let r = std::panic::catch_unwind(|| {
            let _ = write_atomically(&p, |w| {
                w.write_all(b"partial").unwrap();
                panic!("encoder bug");
            });
        });
        assert!(r.is_err());
        assert!(!p.exists());
        assert!(temp_leftovers(dir.path()).is_empty());
    }

    #[test]
    fn missing_directory_is_a_write_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("no/such/dir/a.bin");
        match write_bytes_atomically(&p, b"x") {
            Err(Error::Write { path, source }) => {
                assert_eq!(path, p);
                assert_eq!(source.kind(), ErrorKind::NotFound);
            }
            other => panic!("expected Error::Write, got {other:?}"),
        }
    }

    #[test]
    fn rename_failure_removes_temp() {
        // The target is a non-empty directory: the temp file is written and
        // fsynced, then the rename fails. Works as root, unlike a read-only dir.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("taken");
        fs::create_dir(&p).unwrap();
        fs::write(p.join("inside"), b"x").unwrap();
        let r = write_bytes_atomically(&p, b"data");
        assert!(matches!(r, Err(Error::Write { .. })), "{r:?}");
        assert!(p.is_dir());
        assert!(temp_leftovers(dir.path()).is_empty());
    }

    #[test]
    fn relative_path_without_directory() {
        // `Path::parent` of "a.bin" is "", which must mean the current directory;
        // exercised with a path whose parent is given explicitly as "." instead of
        // changing the process's working directory under other tests.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(".").join("rel.bin");
        write_bytes_atomically(&p, b"ok").unwrap();
        assert_eq!(fs::read(dir.path().join("rel.bin")).unwrap(), b"ok");
    }

    #[test]
    fn not_a_file_path() {
        assert!(matches!(
            write_bytes_atomically(Path::new("/"), b"x"),
            Err(Error::Write { .. })
        ));
    }
}
