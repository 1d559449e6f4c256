//! An output folder (a run folder, a Monte Carlo folder) written all at once, through
//! [`recede_cli::atomic`]: everything goes into a hidden staging folder next to it, renamed
//! into place only when every file is written. A failure, bad input or an interruption
//! never leaves a folder under the final name, and `--force` replaces only a folder that
//! recede wrote (its manifest lists every file in it), once the new one is complete.

use std::path::{Path, PathBuf};

use recede_cli::atomic;

use super::error::CliError;

/// Where an output folder will go, checked before the work starts.
#[derive(Debug, Clone)]
pub struct Destination {
    inner: atomic::Destination,
}

impl Destination {
    /// Checks that `path` can receive an output folder (see [`atomic::Destination::check`]):
    /// a name the file system accepts, a parent that is a folder, and no existing entry unless
    /// `force` is given and it is an empty folder or one recede wrote. Bad input otherwise.
    pub fn check(path: &Path, force: bool) -> Result<Self, CliError> {
        Ok(Self {
            inner: atomic::Destination::check(path, force)?,
        })
    }

    /// Creates the hidden staging folder next to the destination.
    pub fn stage(&self) -> Result<Staged, CliError> {
        let inner = self.inner.stage()?;
        Ok(Staged {
            dir: inner.dir.clone(),
            inner,
        })
    }
}

/// A staging folder; dropped without [`Staged::commit`], it is removed with everything in it.
#[derive(Debug)]
pub struct Staged {
    /// The staging folder to write into.
    pub dir: PathBuf,
    inner: atomic::Staged,
}

impl Staged {
    /// Writes `bytes` to the file `name` in the staging folder.
    pub fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> Result<(), CliError> {
        Ok(self.inner.write(name, bytes)?)
    }

    /// Moves the staging folder to its final name (replacing the old folder when `--force`
    /// allowed it) and returns the final path.
    pub fn commit(self) -> Result<PathBuf, CliError> {
        Ok(self.inner.commit()?)
    }
}
