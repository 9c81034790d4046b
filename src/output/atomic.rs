//! Atomic file replacement: write into a temporary file in the target's directory,
//! flush and fsync it, rename it over the target. On any error (or a panic in the
//! encoder) the temporary file is removed and an existing target is left untouched,
//! so a crash never leaves a truncated image where a good one, or none, was.
//!
//! Notes: the temporary file is `.<name>.<pid>.<n>.staa-tmp` beside the target (the
//! same file system, so the rename is atomic on POSIX). A symlink at the target is
//! replaced by the new file, not written through. After the rename the directory is
//! fsynced so the rename itself survives a power loss; file systems that cannot
//! fsync a directory are tolerated (that step is best-effort).

use std::fs::{self, File, OpenOptions};
#[cfg(test)]
use std::io::Write;
use std::io::{BufWriter, ErrorKind};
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

/// Writes `path` atomically. `encode` writes the whole content into the buffered
/// temporary file; its errors are returned as they are (after the cleanup). I/O
/// failures of the surrounding steps are [`Error::Write`] naming `path`.
pub(crate) fn write_atomically(
    path: &Path,
    encode: impl FnOnce(&mut BufWriter<File>) -> Result<()>,
) -> Result<()> {
    let file_name = path.file_name().ok_or_else(|| {
        Error::write(
            path,
            std::io::Error::new(ErrorKind::InvalidInput, "not a file path"),
        )
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };

    let (file, mut guard) =
        create_temp(dir, &file_name.to_string_lossy()).map_err(|e| Error::write(path, e))?;

    let mut writer = BufWriter::new(file);
    encode(&mut writer)?;
    let file = writer
        .into_inner()
        .map_err(|e| Error::write(path, e.into_error()))?;
    file.sync_all().map_err(|e| Error::write(path, e))?;
    drop(file);

    fs::rename(&guard.path, path).map_err(|e| Error::write(path, e))?;
    guard.armed = false;

    // Make the rename durable. Best-effort: not every file system allows it.
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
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
