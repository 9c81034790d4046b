//! What an output path names on disk, decided before anything is rendered, and a
//! set of outputs written all-or-nothing.
//!
//! Why it exists: `staa render` writes up to four files per frame (EXR, preview,
//! heat map, stats) and `staa merge` one; a production user must never lose a file
//! that is not an output (a device node, a symlink, the scene itself) and never be
//! left with half of a frame's outputs. The rules, per kind of thing at the path:
//!
//! * **nothing yet**: a new regular file; its folder must exist and accept new files
//!   (probed by creating and removing a temporary there, once per folder and
//!   process: a job checks every frame's outputs before the first frame).
//! * **a regular file**: replaced atomically (temporary beside it, fsync, rename).
//! * **a symlink**: followed (every level) to the file it names, which is then
//!   replaced or created as above; the link itself stays. A dangling link names the
//!   file it would create.
//! * **a character device or FIFO** (`/dev/null`, `/dev/stdout` on a pipe, a named
//!   pipe): written through, never replaced (no temporary, no rename).
//! * **a folder, block device or socket**: refused.
//! * **a name that can only be a folder** (empty, ending in `/`, `.` or `..`): refused.
//!
//! Files are compared by what they are, not how they are spelled: an existing file
//! by device and inode (so `./x.exr`, `x.exr` and a link to it are one file), a new
//! one by its folder's canonical path and its name. The callers refuse an output
//! that is also an input or another output.
//!
//! [`OutputSet`] stages outputs: each regular file is written completely to its
//! temporary, each stream into memory; [`OutputSet::commit`] then writes the streams
//! through and renames every temporary into place. Any failure before the commit
//! leaves every target untouched and no temporary behind. (A rename that fails after
//! others succeeded cannot undo them; the checks before rendering make that rare.)
//!
//! Touches: the file system at the output paths and their folders only.

use std::collections::HashSet;
use std::ffi::OsStr;
use std::fs;
use std::io::{Cursor, ErrorKind, Write};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use super::atomic::{probe_dir, StagedFile, WriteSeek};
use crate::{Error, Result};

/// Which file a path names, for comparing files rather than spellings.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum FileId {
    /// An existing file: device and inode (after following symlinks).
    Inode { dev: u64, ino: u64 },
    /// A file that does not exist yet: the canonical path of its folder, joined
    /// with its name.
    New(PathBuf),
}

/// The [`FileId`] of an existing file (following symlinks), `None` if there is
/// nothing at `path`.
pub fn file_id(path: &Path) -> Option<FileId> {
    fs::metadata(path).ok().map(|m| FileId::Inode { dev: m.dev(), ino: m.ino() })
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Kind {
    /// A regular file (existing or new), replaced through a temporary.
    File,
    /// A character device or FIFO, written through.
    Stream,
}

/// An output path, checked: see the module documentation for the rules.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Target {
    /// The path as given (named in messages).
    shown: PathBuf,
    /// Where the bytes go: the file itself after following symlinks, or the
    /// device to open.
    path: PathBuf,
    kind: Kind,
    id: FileId,
}

/// Symlink levels followed by hand (for a dangling link), as Linux's `ELOOP` limit.
const MAX_LINKS: usize = 40;

fn refused(why: impl Into<String>) -> std::io::Error {
    std::io::Error::new(ErrorKind::InvalidInput, why.into())
}

/// Refuses names that can only mean a folder: empty, ending in `/`, or whose last
/// component is `.` or `..`. (`Path::file_name` would quietly read `sub/` as `sub`
/// and `sub/.` as `sub`.)
pub fn check_name(path: &Path) -> std::io::Result<()> {
    let bytes = path.as_os_str().as_bytes();
    if bytes.is_empty() {
        return Err(refused("the file name is empty"));
    }
    if bytes.ends_with(b"/") {
        return Err(refused("the name ends in `/`, so it names a folder, not a file"));
    }
    let last = bytes.rsplit(|&b| b == b'/').next().unwrap_or(bytes);
    if last == b"." || last == b".." {
        return Err(refused(format!("`{}` names a folder, not a file", String::from_utf8_lossy(last))));
    }
    Ok(())
}

/// The folder a file path is in (`.` for a bare name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

impl Target {
    /// Checks `path` as an output and decides how it will be written. The error
    /// says why not, without the path (callers name it and the option).
    pub fn resolve(path: &Path) -> std::io::Result<Target> {
        check_name(path)?;
        match fs::metadata(path) {
            // Exists (symlinks followed by the kernel, which also handles
            // /proc/self/fd links such as /dev/stdout).
            Ok(meta) => {
                let ft = meta.file_type();
                let id = FileId::Inode { dev: meta.dev(), ino: meta.ino() };
                if ft.is_file() {
                    let real = fs::canonicalize(path)?;
                    probe_folder(folder_of(&real))?;
                    Ok(Target { shown: path.to_path_buf(), path: real, kind: Kind::File, id })
                } else if ft.is_char_device() || ft.is_fifo() {
                    Ok(Target { shown: path.to_path_buf(), path: path.to_path_buf(), kind: Kind::Stream, id })
                } else if ft.is_dir() {
                    Err(refused("it is a folder"))
                } else if ft.is_block_device() {
                    Err(refused("it is a block device; staa writes regular files, character devices and FIFOs"))
                } else {
                    Err(refused("it is not a regular file, character device or FIFO"))
                }
            }
            Err(e) if e.kind() == ErrorKind::NotFound => {
                let new = follow_dangling(path)?;
                check_name(&new)?;
                let folder = folder_of(&new);
                match fs::metadata(folder) {
                    Ok(m) if m.is_dir() => {}
                    Ok(_) => return Err(refused(format!("{} is not a folder", folder.display()))),
                    Err(e) if e.kind() == ErrorKind::NotFound => {
                        return Err(std::io::Error::new(
                            ErrorKind::NotFound,
                            format!("the folder {} does not exist", folder.display()),
                        ))
                    }
                    Err(e) => return Err(e),
                }
                probe_folder(folder)?;
                let name = new.file_name().map(OsStr::to_os_string).unwrap_or_default();
                let id = FileId::New(fs::canonicalize(folder)?.join(name));
                Ok(Target { shown: path.to_path_buf(), path: new, kind: Kind::File, id })
            }
            Err(e) => Err(e),
        }
    }

    /// The path as given.
    pub fn shown(&self) -> &Path {
        &self.shown
    }

    /// Which file this is.
    pub fn id(&self) -> &FileId {
        &self.id
    }

    /// Whether the output is written through to a device or FIFO.
    pub fn is_stream(&self) -> bool {
        self.kind == Kind::Stream
    }
}

/// Probes `folder` once per process (a job checks every frame's outputs, up to a
/// million frames, mostly in one folder); failures are not remembered.
fn probe_folder(folder: &Path) -> std::io::Result<()> {
    static PROBED: Mutex<Option<HashSet<PathBuf>>> = Mutex::new(None);
    let key = fs::canonicalize(folder).unwrap_or_else(|_| folder.to_path_buf());
    let mut probed = PROBED.lock().unwrap_or_else(|p| p.into_inner());
    if probed.as_ref().is_some_and(|set| set.contains(&key)) {
        return Ok(());
    }
    probe_dir(folder).map_err(|e| {
        std::io::Error::new(e.kind(), format!("cannot create a file in the folder {}: {e}", folder.display()))
    })?;
    probed.get_or_insert_with(HashSet::new).insert(key);
    Ok(())
}

/// `path` when nothing is there; when a dangling symlink is there, the path it
/// finally names (relative links resolved against their own folder).
fn follow_dangling(path: &Path) -> std::io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = fs::read_link(&p)?;
                p = if link.is_absolute() { link } else { folder_of(&p).join(link) };
            }
            Ok(_) => return Ok(p),
            Err(e) if e.kind() == ErrorKind::NotFound => return Ok(p),
            Err(e) => return Err(e),
        }
    }
    Err(refused("too many levels of symbolic links"))
}

enum Staged {
    File(StagedFile),
    Stream { path: PathBuf, shown: PathBuf, bytes: Vec<u8> },
}

/// Outputs written all-or-nothing (see the module documentation).
#[derive(Default)]
pub struct OutputSet {
    staged: Vec<Staged>,
}

impl OutputSet {
    pub fn new() -> Self {
        OutputSet::default()
    }

    /// Writes one output to its temporary (a file) or into memory (a stream).
    /// `encode` writes the whole content; its errors come back as they are.
    pub(crate) fn stage(&mut self, target: &Target, encode: impl FnOnce(&mut dyn WriteSeek) -> Result<()>) -> Result<()> {
        let staged = match target.kind {
            Kind::File => Staged::File(StagedFile::write(&target.path, &target.shown, encode)?),
            Kind::Stream => {
                let mut cursor = Cursor::new(Vec::new());
                encode(&mut cursor)?;
                Staged::Stream { path: target.path.clone(), shown: target.shown.clone(), bytes: cursor.into_inner() }
            }
        };
        self.staged.push(staged);
        Ok(())
    }

    /// Stages a text file (stats JSON).
    pub fn stage_text(&mut self, target: &Target, text: &str) -> Result<()> {
        let shown = target.shown.clone();
        self.stage(target, |w| w.write_all(text.as_bytes()).map_err(|e| Error::write(&shown, e)))
    }

    /// Writes the streams through, then renames every file into place.
    pub fn commit(self) -> Result<()> {
        let (streams, files): (Vec<Staged>, Vec<Staged>) =
            self.staged.into_iter().partition(|s| matches!(s, Staged::Stream { .. }));
        for s in streams {
            if let Staged::Stream { path, shown, bytes } = s {
                let mut f = fs::OpenOptions::new().write(true).open(&path).map_err(|e| Error::write(&shown, e))?;
                f.write_all(&bytes).and_then(|_| f.flush()).map_err(|e| Error::write(&shown, e))?;
            }
        }
        for s in files {
            if let Staged::File(f) = s {
                f.commit()?;
            }
        }
        Ok(())
    }
}

/// Resolves `path` and writes one output through an [`OutputSet`]: the library's
/// single-file writers. A path that cannot be an output is an [`Error::Write`].
pub(crate) fn write_one(path: &Path, encode: impl FnOnce(&mut dyn WriteSeek) -> Result<()>) -> Result<()> {
    let target = Target::resolve(path).map_err(|e| Error::write(path, e))?;
    let mut set = OutputSet::new();
    set.stage(&target, encode)?;
    set.commit()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::atomic::tests::temp_leftovers;
    use std::os::unix::fs::symlink;

    fn reason(path: &Path) -> String {
        Target::resolve(path).expect_err("should be refused").to_string()
    }

    #[test]
    fn names_that_are_folders_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        assert!(reason(Path::new("")).contains("empty"));
        assert!(reason(&d.join("sub/")).contains("ends in `/`"));
        assert!(reason(Path::new("/")).contains("ends in `/`"));
        assert!(reason(&d.join(".")).contains("names a folder"));
        assert!(reason(&d.join("..")).contains("names a folder"));
        assert!(reason(Path::new(".")).contains("names a folder"));
        assert!(reason(d).contains("is a folder"));
        assert!(reason(&d.join("no/such/x.exr")).contains("does not exist"));
        fs::write(d.join("file"), b"x").unwrap();
        assert!(reason(&d.join("file/x.exr")).contains("Not a directory") || reason(&d.join("file/x.exr")).contains("not a folder"));
        assert!(temp_leftovers(d).is_empty());
    }

    #[test]
    fn files_links_and_devices() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // A new file and an existing one.
        let new = Target::resolve(&d.join("a.exr")).unwrap();
        assert!(!new.is_stream());
        assert_eq!(new.id(), &FileId::New(fs::canonicalize(d).unwrap().join("a.exr")));
        // Spelled differently, the same new file.
        let again = Target::resolve(&d.join(".").join("a.exr")).unwrap();
        assert_eq!(new.id(), again.id());
        fs::write(d.join("b.exr"), b"old").unwrap();
        let b = Target::resolve(&d.join("b.exr")).unwrap();
        assert_eq!(Some(b.id().clone()), file_id(&d.join("b.exr")));
        // A link is followed: the same file as its target, written there.
        symlink("b.exr", d.join("link.exr")).unwrap();
        let l = Target::resolve(&d.join("link.exr")).unwrap();
        assert_eq!(l.id(), b.id());
        let mut set = OutputSet::new();
        set.stage_text(&l, "new").unwrap();
        set.commit().unwrap();
        assert!(fs::symlink_metadata(d.join("link.exr")).unwrap().file_type().is_symlink());
        assert_eq!(fs::read(d.join("b.exr")).unwrap(), b"new");
        // A dangling link creates the file it names.
        symlink("sub/c.exr", d.join("dangling.exr")).unwrap();
        assert!(reason(&d.join("dangling.exr")).contains("does not exist"));
        fs::create_dir(d.join("sub")).unwrap();
        write_one(&d.join("dangling.exr"), |w| w.write_all(b"c").map_err(|e| Error::write(Path::new("x"), e))).unwrap();
        assert_eq!(fs::read(d.join("sub/c.exr")).unwrap(), b"c");
        assert!(fs::symlink_metadata(d.join("dangling.exr")).unwrap().file_type().is_symlink());
        // A link loop.
        symlink("loop2", d.join("loop1")).unwrap();
        symlink("loop1", d.join("loop2")).unwrap();
        assert!(Target::resolve(&d.join("loop1")).is_err());
        // /dev/null is written through and stays a device.
        let null = Target::resolve(Path::new("/dev/null")).unwrap();
        assert!(null.is_stream());
        write_one(Path::new("/dev/null"), |w| w.write_all(b"x").map_err(|e| Error::write(Path::new("x"), e))).unwrap();
        assert!(fs::metadata("/dev/null").unwrap().file_type().is_char_device());
        assert!(temp_leftovers(d).is_empty());
        assert!(temp_leftovers(Path::new("/dev")).is_empty());
    }

    #[test]
    fn nothing_is_committed_when_one_output_fails() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        fs::write(d.join("keep.exr"), b"old").unwrap();
        let a = Target::resolve(&d.join("keep.exr")).unwrap();
        let b = Target::resolve(&d.join("new.png")).unwrap();
        let mut set = OutputSet::new();
        set.stage_text(&a, "new").unwrap();
        let r = set.stage(&b, |_| Err(Error::Internal("encoder failed".into())));
        assert!(r.is_err());
        drop(set);
        assert_eq!(fs::read(d.join("keep.exr")).unwrap(), b"old");
        assert!(!d.join("new.png").exists());
        assert!(temp_leftovers(d).is_empty());
        // A stream that fails at the commit (/dev/full) leaves the files unrenamed.
        if Path::new("/dev/full").exists() {
            let full = Target::resolve(Path::new("/dev/full")).unwrap();
            let mut set = OutputSet::new();
            set.stage_text(&a, "new").unwrap();
            set.stage_text(&full, "x").unwrap();
            assert!(matches!(set.commit(), Err(Error::Write { .. })));
            assert_eq!(fs::read(d.join("keep.exr")).unwrap(), b"old");
            assert!(temp_leftovers(d).is_empty());
        }
    }
}
