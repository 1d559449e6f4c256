//! Every output recede writes goes through here: files are written under a temporary name
//! and renamed into place ([`write_files`]), and whole output folders (a run folder, a
//! Monte Carlo folder) are built in a hidden staging folder and renamed into place at the
//! end ([`Destination`], [`Staged`]).
//!
//! - A finished output folder holds a manifest, [`MANIFEST_FILE`], that lists every file
//!   recede wrote into it with its size and a hash. `--force` replaces only a folder whose
//!   manifest matches what is on disk: a folder without a manifest, with a file the
//!   manifest does not list (a user's `notes.txt`, `analysis/`) or with a listed file that
//!   changed, is refused, so recede never removes a file it did not write.
//! - Temporary and staging names are short (at most [`MAX_TEMP_NAME`] bytes whatever the
//!   final name), so a long `--out` name cannot push them past the file system's limit.
//! - The staging folders of this process are listed in a registry: [`remove_unfinished`]
//!   (called on SIGINT / SIGTERM) removes them. A staging folder left by a process that no
//!   longer runs (killed with SIGKILL, a power cut) is removed by the next output to the
//!   same parent folder, and only when it carries recede's staging marker; an old folder
//!   that such a process had moved aside to replace it goes back under its name (its
//!   manifest records it) when nothing took its place, and is removed otherwise.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

mod manifest;

use manifest::{fnv1a, manifest_name, manifest_of, verify_replaceable};

/// The manifest of a finished output folder: which files recede wrote there.
pub const MANIFEST_FILE: &str = ".recede-manifest";
/// The marker of a staging folder, holding the id of the process that made it.
pub const STAGING_MARKER: &str = ".recede-staging";
/// The longest temporary or staging name this module makes, in bytes.
pub const MAX_TEMP_NAME: usize = 80;
/// The longest file name most file systems accept, in bytes.
pub const MAX_NAME: usize = 255;
/// The longest path accepted, in bytes (Linux's PATH_MAX less room for the file names).
pub const MAX_PATH: usize = 3800;

/// Why an output could not be placed or written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The destination cannot receive the output (bad input: exit 2).
    #[error("{0}")]
    Refused(String),
    /// Writing failed (exit 1).
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The path that failed.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
    /// Moving a finished folder into place failed (exit 1).
    #[error("{0}")]
    Move(String),
}

impl OutputError {
    fn io(path: &Path, source: io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// `name` shortened for use inside a temporary name: at most 40 bytes of it (on a
/// character boundary, dots and separators replaced) and a hash of the whole.
fn short_name(name: &str) -> String {
    let mut cut = name.len().min(40);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    let head: String = name[..cut]
        .chars()
        .map(|c| if c == '.' || c.is_control() { '_' } else { c })
        .collect();
    format!("{head}~{:08x}", fnv1a(name.as_bytes()) as u32)
}

/// Writes each `(name, bytes)` into `dir` (created if missing) under a temporary name, then
/// renames them into place in order; on an error the temporary files are removed. Returns
/// the final paths. `name` may hold `/` for a file in a subfolder.
pub fn write_files<B: AsRef<[u8]>>(
    dir: &Path,
    files: &[(&str, B)],
) -> Result<Vec<PathBuf>, OutputError> {
    interrupted()?;
    fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, e))?;
    let mut pending: Vec<(PathBuf, PathBuf)> = Vec::with_capacity(files.len());
    let cleanup = |pending: &[(PathBuf, PathBuf)]| {
        for (tmp, _) in pending {
            let _ = fs::remove_file(tmp);
        }
    };
    for (name, bytes) in files {
        if let Err(e) = interrupted() {
            cleanup(&pending);
            return Err(e);
        }
        let dest = dir.join(name);
        let parent = dest.parent().unwrap_or(dir).to_path_buf();
        if let Err(e) = fs::create_dir_all(&parent) {
            cleanup(&pending);
            return Err(OutputError::io(&parent, e));
        }
        let leaf = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let tmp = parent.join(format!(".{}.tmp-{}", short_name(&leaf), std::process::id()));
        if let Err(e) = fs::write(&tmp, bytes) {
            let _ = fs::remove_file(&tmp);
            cleanup(&pending);
            return Err(OutputError::io(&tmp, e));
        }
        pending.push((tmp, dest));
    }
    let mut written = Vec::with_capacity(pending.len());
    for (i, (tmp, dest)) in pending.iter().enumerate() {
        if let Err(e) = fs::rename(tmp, dest) {
            cleanup(&pending[i..]);
            return Err(OutputError::io(dest, e));
        }
        written.push(dest.clone());
    }
    Ok(written)
}

// ---------------------------------------------------------------------------------------
// The registry of this process's unfinished outputs, for the signal handler.

#[derive(Debug, Default)]
struct Unfinished {
    /// Staging folders, and the parent folders created for them (innermost last).
    staging: Vec<(PathBuf, Vec<PathBuf>)>,
    /// Replaced folders moved aside, to remove.
    aside: Vec<PathBuf>,
}

/// Set by [`remove_unfinished`]: from then on nothing more is written.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// An error once the process is being interrupted, so that a writer does not re-create a
/// folder the signal handler has just removed.
fn interrupted() -> Result<(), OutputError> {
    if INTERRUPTED.load(Ordering::SeqCst) {
        Err(OutputError::Move("interrupted".to_string()))
    } else {
        Ok(())
    }
}

static UNFINISHED: Mutex<Unfinished> = Mutex::new(Unfinished {
    staging: Vec::new(),
    aside: Vec::new(),
});

fn registry() -> std::sync::MutexGuard<'static, Unfinished> {
    UNFINISHED.lock().unwrap_or_else(|e| e.into_inner())
}

/// Removes every staging folder of this process (and the parent folders created for
/// them), and any replaced folder moved aside; returns how many folders it removed. For a
/// signal handler: it waits for a folder being moved into place to finish moving, and
/// leaves the registry locked (the process is about to exit), so nothing is moved after.
pub fn remove_unfinished() -> usize {
    INTERRUPTED.store(true, Ordering::SeqCst);
    let mut reg = registry();
    let mut n = 0;
    // Twice: a writer that checked the flag just before it was set may re-create a folder
    // or a file in between (each write is a single call, far shorter than the pause).
    for pass in 0..2 {
        for (dir, _) in &reg.staging {
            if fs::remove_dir_all(dir).is_ok() && pass == 0 {
                n += 1;
            }
        }
        if pass == 0 {
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }
    for (_, parents) in reg.staging.drain(..) {
        remove_created(&parents);
    }
    for dir in reg.aside.drain(..) {
        let _ = fs::remove_dir_all(&dir);
    }
    std::mem::forget(reg);
    n
}

fn remove_created(created: &[PathBuf]) {
    for dir in created.iter().rev() {
        let _ = fs::remove_dir(dir);
    }
}

// ---------------------------------------------------------------------------------------
// Output folders.

/// Where an output folder will go, checked before any work starts.
#[derive(Debug, Clone)]
pub struct Destination {
    /// The final folder.
    pub path: PathBuf,
    parent: PathBuf,
    name: String,
    replace: bool,
}

fn too_long(what: &str, shown: &Path, len: usize, max: usize) -> OutputError {
    OutputError::Refused(format!(
        "--out: {what} of {} is {len} bytes long, more than the {max} a file system accepts; \
         choose a shorter --out",
        shown.display()
    ))
}

impl Destination {
    /// Checks that `path` can receive an output folder: it must name a folder no longer than
    /// the file system allows, its parent must be a folder (or not exist yet), and it must not
    /// exist unless `force` is given and it is empty or a folder recede wrote (its manifest
    /// matches every file in it).
    pub fn check(path: &Path, force: bool) -> Result<Self, OutputError> {
        let name = match path.file_name().and_then(|n| n.to_str()) {
            Some(n) if !n.is_empty() => n.to_string(),
            _ => {
                return Err(OutputError::Refused(format!(
                    "--out: {:?} does not name a folder to create (give e.g. runs/my-run)",
                    path.display().to_string()
                )))
            }
        };
        for c in path.components() {
            let len = c.as_os_str().len();
            if len > MAX_NAME {
                return Err(too_long("a name", path, len, MAX_NAME));
            }
        }
        let absolute = std::env::current_dir()
            .map(|d| d.join(path))
            .unwrap_or_else(|_| path.to_path_buf());
        let len = absolute.as_os_str().len();
        if len > MAX_PATH {
            return Err(too_long("the full path", path, len, MAX_PATH));
        }
        let parent = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        // The nearest existing ancestor must be a folder.
        let mut p = parent.as_path();
        loop {
            if let Ok(meta) = fs::metadata(p) {
                if !meta.is_dir() {
                    return Err(OutputError::Refused(format!(
                        "--out: {} is not a folder, so {} cannot be created in it",
                        p.display(),
                        path.display()
                    )));
                }
                break;
            }
            match p.parent() {
                Some(q) if !q.as_os_str().is_empty() => p = q,
                _ => break,
            }
        }
        let mut replace = false;
        if let Ok(meta) = fs::symlink_metadata(path) {
            if !meta.is_dir() {
                return Err(OutputError::Refused(format!(
                    "--out: {} exists and is not a folder",
                    path.display()
                )));
            }
            if !force {
                return Err(OutputError::Refused(format!(
                    "--out: the folder {} already exists; pass --force to replace it, \
                     or choose another folder with --out",
                    path.display()
                )));
            }
            verify_replaceable(path)?;
            replace = true;
        }
        Ok(Self {
            path: path.to_path_buf(),
            parent,
            name,
            replace,
        })
    }

    /// Creates the hidden staging folder next to the destination (and any missing parent
    /// folder), after removing stale staging folders of dead processes there.
    pub fn stage(&self) -> Result<Staged, OutputError> {
        let mut missing = Vec::new();
        let mut p = self.parent.as_path();
        while !p.as_os_str().is_empty() && !p.exists() {
            missing.push(p.to_path_buf());
            match p.parent() {
                Some(q) => p = q,
                None => break,
            }
        }
        remove_stale(&self.parent);
        let dir = self.parent.join(format!(
            ".{}.partial-{}",
            short_name(&self.name),
            std::process::id()
        ));
        let mut reg = registry();
        let mut created = Vec::new();
        for d in missing.into_iter().rev() {
            if let Err(e) = fs::create_dir(&d) {
                remove_created(&created);
                return Err(OutputError::io(&d, e));
            }
            created.push(d);
        }
        if dir.exists() {
            // Left by an earlier process with the same id.
            let _ = fs::remove_dir_all(&dir);
        }
        let made = fs::create_dir(&dir).and_then(|()| {
            fs::write(
                dir.join(STAGING_MARKER),
                format!("{}\n{}\n", std::process::id(), self.name),
            )
        });
        if let Err(e) = made {
            let _ = fs::remove_dir_all(&dir);
            remove_created(&created);
            return Err(OutputError::io(&dir, e));
        }
        reg.staging.push((dir.clone(), created.clone()));
        drop(reg);
        Ok(Staged {
            dir,
            destination: self.clone(),
            created_parents: created,
            done: false,
        })
    }
}

/// Whether the process `pid` is running (Linux: it has a /proc entry; elsewhere it is
/// assumed to run, so nothing is removed).
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

/// Removes `.*.partial-PID` folders in `parent` whose process is gone and that carry the
/// staging marker naming that same process. A `.*.old-PID` folder of a gone process (an
/// output being replaced when the process was killed) goes back under its name when nothing
/// took its place, and is removed when its manifest shows it is all recede's.
fn remove_stale(parent: &Path) {
    let Ok(entries) = fs::read_dir(parent) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = name
            .strip_prefix('.')
            .and_then(|n| n.rsplit_once(".old-"))
            .and_then(|(_, pid)| pid.parse::<u32>().ok())
        {
            if pid != std::process::id() && !process_alive(pid) {
                restore_or_remove(parent, &e.path());
            }
            continue;
        }
        let Some(pid) = name
            .strip_prefix('.')
            .and_then(|n| n.rsplit_once(".partial-"))
            .and_then(|(_, pid)| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid == std::process::id() || process_alive(pid) {
            continue;
        }
        let marker = fs::read_to_string(e.path().join(STAGING_MARKER)).unwrap_or_default();
        if marker.lines().next() == Some(pid.to_string().as_str()) {
            let _ = fs::remove_dir_all(e.path());
        }
    }
}

fn restore_or_remove(parent: &Path, old: &Path) {
    let Some(name) = manifest_name(old) else {
        return;
    };
    let home = parent.join(&name);
    if Path::new(&name).components().count() != 1 || name.starts_with('.') {
        return;
    }
    if fs::symlink_metadata(&home).is_err() {
        let _ = fs::rename(old, &home);
    } else if verify_replaceable(old).is_ok() {
        let _ = fs::remove_dir_all(old);
    }
}

/// A staging folder; dropped without [`Staged::commit`], it is removed with everything in
/// it.
#[derive(Debug)]
pub struct Staged {
    /// The staging folder to write into.
    pub dir: PathBuf,
    destination: Destination,
    created_parents: Vec<PathBuf>,
    done: bool,
}

impl Staged {
    /// Writes `bytes` to the file `name` (which may hold `/`) in the staging folder.
    pub fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> Result<(), OutputError> {
        interrupted()?;
        let path = self.dir.join(name);
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(|e| OutputError::io(parent, e))?;
        }
        fs::write(&path, bytes).map_err(|e| OutputError::io(&path, e))
    }

    /// Writes the manifest and moves the staging folder to its final name, replacing the old
    /// folder when `--force` allowed it (checked again now); returns the final path.
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        let manifest = manifest_of(&self.dir, &self.destination.name)
            .map_err(|e| OutputError::io(&self.dir, e))?;
        self.write(MANIFEST_FILE, manifest)?;
        let marker = self.dir.join(STAGING_MARKER);
        fs::remove_file(&marker).map_err(|e| OutputError::io(&marker, e))?;
        let dest = self.destination.path.clone();
        // The registry stays locked while folders move, so a signal handler waits for the
        // move to finish instead of seeing it half done.
        let mut reg = registry();
        let old = if dest.exists() {
            if !self.destination.replace {
                return Err(OutputError::Refused(format!(
                    "--out: {} appeared while recede was running; the output is not moved there",
                    dest.display()
                )));
            }
            verify_replaceable(&dest)?;
            let old = self.destination.parent.join(format!(
                ".{}.old-{}",
                short_name(&self.destination.name),
                std::process::id()
            ));
            fs::rename(&dest, &old).map_err(|e| {
                OutputError::Move(format!("cannot move {} aside: {e}", dest.display()))
            })?;
            Some(old)
        } else {
            None
        };
        if let Err(e) = fs::rename(&self.dir, &dest) {
            if let Some(old) = &old {
                let _ = fs::rename(old, &dest);
            }
            return Err(OutputError::Move(format!(
                "cannot move {} to {}: {e}",
                self.dir.display(),
                dest.display()
            )));
        }
        self.done = true;
        reg.staging.retain(|(d, _)| d != &self.dir);
        if let Some(old) = &old {
            reg.aside.push(old.clone());
        }
        drop(reg);
        if let Some(old) = old {
            let _ = fs::remove_dir_all(&old);
            registry().aside.retain(|d| d != &old);
        }
        Ok(dest)
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.done {
            let mut reg = registry();
            let _ = fs::remove_dir_all(&self.dir);
            remove_created(&self.created_parents);
            reg.staging.retain(|(d, _)| d != &self.dir);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("recede-atomic-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn temporary_names_stay_short() {
        let long = "x".repeat(255);
        assert!(short_name(&long).len() + ".partial-4294967295".len() < MAX_TEMP_NAME);
        let multibyte = "é".repeat(100);
        assert!(short_name(&multibyte).len() <= 50);
        assert_ne!(short_name(&"a".repeat(50)), short_name(&"a".repeat(51)));
    }

    #[test]
    fn manifests_round_trip_and_notice_changes() {
        let dir = scratch("manifest");
        let out = dir.join("out");
        let dest = Destination::check(&out, false).unwrap();
        let staged = dest.stage().unwrap();
        staged.write("a.csv", "1\n").unwrap();
        staged.write("sub/b.json", "{}\n").unwrap();
        staged.commit().unwrap();
        assert!(verify_replaceable(&out).is_ok());
        fs::write(out.join("a.csv"), "2\n").unwrap();
        let e = verify_replaceable(&out).unwrap_err().to_string();
        assert!(e.contains("changed") && e.contains("a.csv"), "{e}");
        fs::write(out.join("a.csv"), "1\n").unwrap();
        fs::create_dir(out.join("analysis")).unwrap();
        let e = verify_replaceable(&out).unwrap_err().to_string();
        assert!(
            e.contains("did not write") && e.contains("analysis/"),
            "{e}"
        );
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn stale_staging_folders_of_dead_processes_go() {
        let dir = scratch("stale");
        // No process has id 4294967295 on Linux (ids stay below 2^22).
        let stale = dir.join(".run~00000000.partial-4294967295");
        fs::create_dir(&stale).unwrap();
        fs::write(stale.join(STAGING_MARKER), "4294967295\nrun\n").unwrap();
        let unmarked = dir.join(".mine.partial-4294967294");
        fs::create_dir(&unmarked).unwrap();
        // A folder moved aside by a killed `--force`: put back when nothing replaced it.
        let out = dir.join("run");
        let staged = Destination::check(&out, false).unwrap().stage().unwrap();
        staged.write("a.csv", "1\n").unwrap();
        staged.commit().unwrap();
        let aside = dir.join(".run~00000000.old-4294967295");
        fs::rename(&out, &aside).unwrap();
        remove_stale(&dir);
        assert!(!stale.exists() || !cfg!(target_os = "linux"));
        assert!(
            unmarked.exists(),
            "a folder without the marker is not recede's"
        );
        if cfg!(target_os = "linux") {
            assert!(!aside.exists() && out.join("a.csv").is_file());
            // And removed when the new folder is in place.
            fs::create_dir(&aside).unwrap();
            fs::copy(out.join(MANIFEST_FILE), aside.join(MANIFEST_FILE)).unwrap();
            fs::copy(out.join("a.csv"), aside.join("a.csv")).unwrap();
            remove_stale(&dir);
            assert!(!aside.exists());
        }
        let _ = fs::remove_dir_all(&dir);
    }
}
