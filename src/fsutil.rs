//! The one owner of atomic writes: every file shbake writes goes through here, so nothing is
//! overwritten or half-written.

use crate::error::{Error, Result};
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Runs `write` on a temporary sibling of `path` (same folder, so the rename is atomic), then
/// renames it over `path`. On failure the temporary file is removed and `path` is untouched.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&Path) -> std::result::Result<(), String>,
) -> Result<()> {
    let name = path
        .file_name()
        .ok_or_else(|| Error::output(path, "not a file path"))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.tmp", std::process::id()));
    let tmp: PathBuf = path.with_file_name(tmp_name);
    let result = write(&tmp).and_then(|()| std::fs::rename(&tmp, path).map_err(|e| e.to_string()));
    if let Err(message) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::output(path, message));
    }
    Ok(())
}

/// [`write_atomically`] for bytes already in memory.
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomically(path, |tmp| {
        std::fs::write(tmp, bytes).map_err(|e| e.to_string())
    })
}

/// Writes every file to a temporary file in its folder, then renames them all into place. On
/// error the temporary files, files already renamed into new places, and folders created are
/// removed.
pub fn commit(files: &[(PathBuf, Vec<u8>)]) -> Result<()> {
    struct Staged {
        temps: Vec<PathBuf>,
        created_files: Vec<PathBuf>,
        created_dirs: Vec<PathBuf>,
        done: bool,
    }
    impl Drop for Staged {
        fn drop(&mut self) {
            if self.done {
                return;
            }
            for t in self.temps.iter().chain(&self.created_files) {
                let _ = std::fs::remove_file(t);
            }
            for d in self.created_dirs.iter().rev() {
                let _ = std::fs::remove_dir(d);
            }
        }
    }
    let mut staged = Staged {
        temps: Vec::new(),
        created_files: Vec::new(),
        created_dirs: Vec::new(),
        done: false,
    };
    let mut temps = Vec::with_capacity(files.len());
    for (n, (path, bytes)) in files.iter().enumerate() {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        // Create missing folders (image copies into subfolders), remembering them for cleanup.
        let mut missing = Vec::new();
        let mut d = dir.as_path();
        while !d.as_os_str().is_empty() && !d.exists() {
            missing.push(d.to_path_buf());
            d = match d.parent() {
                Some(p) => p,
                None => break,
            };
        }
        for m in missing.into_iter().rev() {
            std::fs::create_dir(&m).map_err(|e| Error::output(&m, e.to_string()))?;
            staged.created_dirs.push(m);
        }
        let name = path
            .file_name()
            .ok_or_else(|| Error::output(path, "not a file name"))?;
        let temp = dir.join(format!(
            ".{}.shbake-{}-{n}.tmp",
            name.to_string_lossy(),
            std::process::id()
        ));
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temp)
            .map_err(|e| {
                // Name the file the user asked for; the temporary name is a detail.
                Error::output(
                    path,
                    format!("cannot create a temporary file in {}: {e}", dir.display()),
                )
            })?;
        staged.temps.push(temp.clone());
        f.write_all(bytes)
            .and_then(|()| f.sync_all())
            .map_err(|e| Error::output(path, e.to_string()))?;
        temps.push(temp);
    }
    for ((path, _), temp) in files.iter().zip(&temps) {
        let existed = path.exists();
        std::fs::rename(temp, path).map_err(|e| Error::output(path, e.to_string()))?;
        staged.temps.retain(|t| t != temp);
        if !existed {
            staged.created_files.push(path.clone());
        }
    }
    staged.done = true;
    Ok(())
}
