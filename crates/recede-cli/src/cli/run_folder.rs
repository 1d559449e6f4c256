//! A run folder written all at once: everything goes into a hidden sibling folder, which is
//! renamed into place only when every file is written. A failure or bad input never leaves a
//! folder under the final name (and a folder replaced with `--force` is kept until the new
//! one is complete).

use std::fs;
use std::path::{Path, PathBuf};

use super::error::CliError;

/// The file every run folder has; `--force` only replaces folders that hold it (or are
/// empty), so that a mistyped `--out` cannot delete unrelated files.
pub const MARKER_FILE: &str = "summary.json";

/// Where a run folder will go, checked before the run starts.
#[derive(Debug, Clone)]
pub struct Destination {
    /// The final folder.
    pub path: PathBuf,
    parent: PathBuf,
    name: String,
    replace: bool,
}

impl Destination {
    /// Checks that `path` can receive a run folder: it must name a folder, and must not exist
    /// unless `force` is given and it is an empty folder or an earlier run folder.
    pub fn check(path: &Path, force: bool) -> Result<Self, CliError> {
        let name = match path.file_name().and_then(|n| n.to_str()) {
            Some(n) if !n.is_empty() => n.to_string(),
            _ => {
                return Err(CliError::bad_input(format!(
                    "--out: {:?} does not name a folder to create (give e.g. runs/my-run)",
                    path.display().to_string()
                )))
            }
        };
        let parent = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if parent.exists() && !parent.is_dir() {
            return Err(CliError::bad_input(format!(
                "--out: {} is not a folder, so {} cannot be created in it",
                parent.display(),
                path.display()
            )));
        }
        let mut replace = false;
        if let Ok(meta) = fs::symlink_metadata(path) {
            if !meta.is_dir() {
                return Err(CliError::bad_input(format!(
                    "--out: {} exists and is not a folder",
                    path.display()
                )));
            }
            if !force {
                return Err(CliError::bad_input(format!(
                    "--out: the run folder {} already exists; pass --force to replace it, \
                     or choose another folder with --out",
                    path.display()
                )));
            }
            let empty = fs::read_dir(path)
                .map(|mut d| d.next().is_none())
                .unwrap_or(false);
            if !empty && !path.join(MARKER_FILE).is_file() {
                return Err(CliError::bad_input(format!(
                    "--out: {} is not empty and is not a recede run folder (it has no {}); \
                     refusing to replace it, even with --force",
                    path.display(),
                    MARKER_FILE
                )));
            }
            replace = true;
        }
        Ok(Self {
            path: path.to_path_buf(),
            parent,
            name,
            replace,
        })
    }

    /// Creates the hidden staging folder next to the destination.
    pub fn stage(&self) -> Result<Staged, CliError> {
        let mut created = Vec::new();
        let mut missing = Vec::new();
        let mut p = self.parent.as_path();
        while !p.as_os_str().is_empty() && !p.exists() {
            missing.push(p.to_path_buf());
            match p.parent() {
                Some(q) => p = q,
                None => break,
            }
        }
        for dir in missing.into_iter().rev() {
            if let Err(e) = fs::create_dir(&dir) {
                remove_created(&created);
                return Err(CliError::write(&dir, e));
            }
            created.push(dir);
        }
        let dir = self
            .parent
            .join(format!(".{}.partial-{}", self.name, std::process::id()));
        if dir.exists() {
            // Left by an earlier process with the same id that was killed.
            let _ = fs::remove_dir_all(&dir);
        }
        if let Err(e) = fs::create_dir(&dir) {
            remove_created(&created);
            return Err(CliError::write(&dir, e));
        }
        Ok(Staged {
            dir,
            destination: self.clone(),
            created_parents: created,
            done: false,
        })
    }
}

fn remove_created(created: &[PathBuf]) {
    for dir in created.iter().rev() {
        let _ = fs::remove_dir(dir);
    }
}

/// A staging folder; dropped without [`Staged::commit`], it is removed with everything in it.
#[derive(Debug)]
pub struct Staged {
    /// The staging folder to write into.
    pub dir: PathBuf,
    destination: Destination,
    created_parents: Vec<PathBuf>,
    done: bool,
}

impl Staged {
    /// Writes `bytes` to the file `name` in the staging folder.
    pub fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> Result<(), CliError> {
        let path = self.dir.join(name);
        fs::write(&path, bytes).map_err(|e| CliError::write(&path, e))
    }

    /// Moves the staging folder to its final name (replacing the old run folder when
    /// `--force` allowed it) and returns the final path.
    pub fn commit(mut self) -> Result<PathBuf, CliError> {
        let dest = self.destination.path.clone();
        let old = if self.destination.replace && dest.exists() {
            let old = self.destination.parent.join(format!(
                ".{}.old-{}",
                self.destination.name,
                std::process::id()
            ));
            let _ = fs::remove_dir_all(&old);
            fs::rename(&dest, &old).map_err(|e| {
                CliError::failure(format!("cannot move {} aside: {e}", dest.display()))
            })?;
            Some(old)
        } else {
            None
        };
        if let Err(e) = fs::rename(&self.dir, &dest) {
            if let Some(old) = &old {
                let _ = fs::rename(old, &dest);
            }
            return Err(CliError::failure(format!(
                "cannot move {} to {}: {e}",
                self.dir.display(),
                dest.display()
            )));
        }
        self.done = true;
        if let Some(old) = old {
            let _ = fs::remove_dir_all(old);
        }
        Ok(dest)
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_dir_all(&self.dir);
            remove_created(&self.created_parents);
        }
    }
}
