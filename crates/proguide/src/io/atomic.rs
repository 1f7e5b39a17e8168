//! Atomic file writes (docs/choices.md): write to a temporary file in the same
//! folder, flush and sync it, then rename it over the destination.
//!
//! * Temporary names are `.pg-<16 hex digits>.tmp` (`temp_name`): unique
//!   per write (process id, a process-wide counter and the time), and short,
//!   so any valid destination name works whatever its length.
//! * A destination that exists and is not a regular file (`/dev/null`,
//!   `/dev/stdout`, a named pipe) is written to directly: renaming over it
//!   would replace the device or pipe with a regular file.
//! * A destination that is a symbolic link is resolved first, so the link
//!   is kept and its target replaced atomically.
//! * [`check_output`] checks an output path before a command does any work.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A fresh temporary file name `.pg-<16 hex digits>.tmp`, unique per call
/// within the process and (through the process id and the time) across
/// processes. Use it for any file that is written and then renamed into
/// place (in the destination's folder, so the rename is atomic).
pub(crate) fn temp_name() -> String {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    // SplitMix64 of the three, so names differ in every digit.
    let mut x =
        (std::process::id() as u64).rotate_left(40) ^ nanos ^ n.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^= x >> 31;
    format!(".pg-{x:016x}.tmp")
}

/// The folder a destination lives in (`.` for a bare file name).
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A fresh temporary path in the same folder as `dest` (see [`temp_name`]).
pub(crate) fn temp_path_for(dest: &Path) -> PathBuf {
    folder_of(dest).join(temp_name())
}

/// Where an output goes: a regular file (written atomically) or an existing
/// special file (written directly).
enum Target {
    Atomic(PathBuf),
    Direct,
}

fn target(path: &Path) -> Result<Target> {
    if path.file_name().is_none() {
        return Err(Error::invalid(
            "output path",
            format!("{} has no file name", path.display()),
        ));
    }
    match std::fs::symlink_metadata(path) {
        Err(_) => Ok(Target::Atomic(path.to_path_buf())),
        Ok(m) if m.file_type().is_symlink() => match std::fs::metadata(path) {
            Ok(t) if t.is_file() => {
                let real = std::fs::canonicalize(path).map_err(|e| Error::io(path, e))?;
                Ok(Target::Atomic(real))
            }
            Ok(t) if t.is_dir() => Err(Error::parse(
                path,
                "output",
                "is a folder, expected a file name",
            )),
            Ok(_) => Ok(Target::Direct),
            // A dangling link: create the file it points to.
            Err(_) => Ok(Target::Atomic(path.to_path_buf())),
        },
        Ok(m) if m.is_dir() => Err(Error::parse(
            path,
            "output",
            "is a folder, expected a file name",
        )),
        Ok(m) if m.is_file() => Ok(Target::Atomic(path.to_path_buf())),
        Ok(_) => Ok(Target::Direct),
    }
}

/// Check, before any work is done, that `path` can be written: its folder
/// exists and accepts new files, and it is not a folder itself. An existing
/// special file (`/dev/null`) is accepted as it is.
pub fn check_output(path: &Path) -> Result<()> {
    let dest = match target(path)? {
        Target::Direct => return Ok(()),
        Target::Atomic(p) => p,
    };
    let dir = folder_of(&dest);
    match std::fs::metadata(&dir) {
        Err(e) => {
            return Err(Error::parse(
                path,
                "output",
                format!(
                    "its folder {} does not exist or cannot be read ({e})",
                    dir.display()
                ),
            ))
        }
        Ok(m) if !m.is_dir() => {
            return Err(Error::parse(
                path,
                "output",
                format!("{} is not a folder", dir.display()),
            ))
        }
        Ok(_) => {}
    }
    // A probe file proves the folder accepts new files (permissions,
    // read-only file systems) before minutes of work are spent.
    let probe = dir.join(temp_name());
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(Error::parse(
            path,
            "output",
            format!("cannot create files in {} ({e})", dir.display()),
        )),
    }
}

/// Write `bytes` to `path` atomically: a crash never leaves a half-written
/// file. An existing special file (`/dev/null`, a pipe) is written directly.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dest = match target(path)? {
        Target::Direct => {
            return std::fs::OpenOptions::new()
                .write(true)
                .open(path)
                .and_then(|mut f| f.write_all(bytes).and_then(|()| f.flush()))
                .map_err(|e| Error::io(path, e));
        }
        Target::Atomic(p) => p,
    };
    // create_new: a name that exists (a leftover, another writer) is never
    // reused; try a few fresh names.
    let mut attempt = 0;
    let (tmp, mut f) = loop {
        let tmp = temp_path_for(&dest);
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
        {
            Ok(f) => break (tmp, f),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempt < 8 => {
                attempt += 1;
            }
            Err(e) => return Err(Error::io(path, e)),
        }
    };
    let result = (|| {
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, &dest)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// An output written through a staging path beside it, for writers that want a path rather than
/// bytes (an image encoder, a folder of results): write to [`Staged::path`], then
/// [`Staged::commit`] moves it into place in one rename. Dropped without a commit (an error, a
/// panic), the staging file or folder is removed, so a failed write leaves nothing behind and the
/// destination as it was.
#[derive(Debug)]
pub struct Staged {
    stage: PathBuf,
    dest: PathBuf,
    folder: bool,
    done: bool,
}

impl Staged {
    /// A staging file name beside `dest`, ending in `.ext` when given (encoders that pick the
    /// format from the extension). Nothing is created until the caller writes it.
    pub fn file(dest: &Path, ext: Option<&str>) -> Result<Staged> {
        if dest.file_name().is_none() {
            return Err(Error::invalid(
                "output path",
                format!("{} has no file name", dest.display()),
            ));
        }
        let name = match ext {
            Some(e) => format!("{}.{e}", temp_name()),
            None => temp_name(),
        };
        Ok(Staged {
            stage: folder_of(dest).join(name),
            dest: dest.to_path_buf(),
            folder: false,
            done: false,
        })
    }

    /// A fresh, empty staging folder beside `dest` (created). `dest` must be a folder or not
    /// exist; its parent folder is created if needed.
    pub fn folder(dest: &Path) -> Result<Staged> {
        if dest.exists() && !dest.is_dir() {
            return Err(Error::io(
                dest,
                std::io::Error::other("exists and is not a folder"),
            ));
        }
        let parent = folder_of(dest);
        std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        let stage = temp_path_for(dest);
        std::fs::create_dir(&stage).map_err(|e| {
            Error::io(
                dest,
                std::io::Error::new(
                    e.kind(),
                    format!("cannot create a staging folder beside it: {e}"),
                ),
            )
        })?;
        Ok(Staged {
            stage,
            dest: dest.to_path_buf(),
            folder: true,
            done: false,
        })
    }

    /// Where to write.
    pub fn path(&self) -> &Path {
        &self.stage
    }

    /// Where the output goes on [`Staged::commit`].
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Move the staged output into place. A file replaces `dest` in one rename. A folder
    /// replaces `dest` as a unit: an existing `dest` is renamed aside, the staging folder takes
    /// its name, then the old one is removed (a reader never sees old and new files mixed). On
    /// an error nothing has changed at `dest`, the staging output is removed, and the error
    /// names `dest`.
    pub fn commit(mut self) -> Result<()> {
        self.done = true;
        let fail = |this: &Staged, what: &str, e: std::io::Error| {
            this.remove_stage();
            Error::io(
                &this.dest,
                std::io::Error::new(e.kind(), format!("{what}: {e}")),
            )
        };
        if !self.folder {
            return std::fs::rename(&self.stage, &self.dest)
                .map_err(|e| fail(&self, "cannot write the file", e));
        }
        let old = temp_path_for(&self.dest);
        let had_old = self.dest.exists();
        if had_old {
            if let Err(e) = std::fs::rename(&self.dest, &old) {
                return Err(fail(
                    &self,
                    "cannot replace the folder (nothing was written)",
                    e,
                ));
            }
        }
        if let Err(e) = std::fs::rename(&self.stage, &self.dest) {
            if had_old {
                let _ = std::fs::rename(&old, &self.dest);
            }
            return Err(fail(&self, "cannot write the folder", e));
        }
        if had_old {
            let _ = std::fs::remove_dir_all(&old);
        }
        Ok(())
    }

    fn remove_stage(&self) {
        if self.folder {
            let _ = std::fs::remove_dir_all(&self.stage);
        } else {
            let _ = std::fs::remove_file(&self.stage);
        }
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.done {
            self.remove_stage();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_names_are_unique_and_short() {
        let names: std::collections::HashSet<String> = (0..10_000).map(|_| temp_name()).collect();
        assert_eq!(names.len(), 10_000);
        assert!(names.iter().all(|n| n.len() == 24 && n.starts_with(".pg-")));
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("pg-staged-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn leftovers(d: &Path) -> Vec<String> {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(".pg-"))
            .collect()
    }

    #[test]
    fn staged_folder_replaces_as_a_unit_or_leaves_nothing() {
        let d = scratch("folder");
        let dest = d.join("out");
        std::fs::create_dir(&dest).unwrap();
        std::fs::write(dest.join("old.txt"), "old").unwrap();
        // Dropped without a commit: the staging folder goes, the old folder stays.
        let s = Staged::folder(&dest).unwrap();
        std::fs::write(s.path().join("new.txt"), "new").unwrap();
        drop(s);
        assert!(dest.join("old.txt").exists());
        assert!(leftovers(&d).is_empty(), "{:?}", leftovers(&d));
        // Committed: only the new files remain.
        let s = Staged::folder(&dest).unwrap();
        std::fs::write(s.path().join("new.txt"), "new").unwrap();
        s.commit().unwrap();
        assert!(!dest.join("old.txt").exists());
        assert_eq!(
            std::fs::read_to_string(dest.join("new.txt")).unwrap(),
            "new"
        );
        assert!(leftovers(&d).is_empty());
        // A file where the folder should go: one error naming it, nothing created.
        let f = d.join("file");
        std::fs::write(&f, "x").unwrap();
        let e = Staged::folder(&f).unwrap_err().to_string();
        assert!(e.contains("file: exists and is not a folder"), "{e}");
        assert!(leftovers(&d).is_empty());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn staged_file_keeps_its_extension_and_cleans_up() {
        let d = scratch("file");
        let dest = d.join("a.png");
        let s = Staged::file(&dest, Some("png")).unwrap();
        assert!(s.path().to_string_lossy().ends_with(".tmp.png"));
        std::fs::write(s.path(), "data").unwrap();
        drop(s);
        assert!(!dest.exists() && leftovers(&d).is_empty());
        let s = Staged::file(&dest, Some("png")).unwrap();
        std::fs::write(s.path(), "data").unwrap();
        s.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&dest).unwrap(), "data");
        // Committing what was never written: an error naming the destination.
        let s = Staged::file(&d.join("b.png"), None).unwrap();
        let e = s.commit().unwrap_err().to_string();
        assert!(e.contains("b.png: cannot write the file"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
