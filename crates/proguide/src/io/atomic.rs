//! Atomic file writes (docs/choices.md): write to a temporary file in the same
//! folder, flush and sync it, then rename it over the destination.
//!
//! * Temporary names are `.pg-<16 hex digits>.tmp` ([`temp_name`]): unique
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
pub fn temp_name() -> String {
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
pub fn temp_path_for(dest: &Path) -> PathBuf {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_names_are_unique_and_short() {
        let names: std::collections::HashSet<String> = (0..10_000).map(|_| temp_name()).collect();
        assert_eq!(names.len(), 10_000);
        assert!(names.iter().all(|n| n.len() == 24 && n.starts_with(".pg-")));
    }
}
