//! The manifest of an output folder: which files recede wrote there, with their sizes and
//! hashes, and the check that a folder holds nothing else before `--force` replaces it.

use std::collections::BTreeMap;
use std::fs;
use std::io;
use std::path::Path;

use super::{OutputError, MANIFEST_FILE, STAGING_MARKER};

const MANIFEST_HEADER: &str = "recede output manifest 1";
/// The line of a manifest that gives the folder's own name.
const NAME_TAG: &str = "@name ";

/// The folder name a manifest was written for (to put a folder moved aside back).
pub(super) fn manifest_name(folder: &Path) -> Option<String> {
    let text = fs::read_to_string(folder.join(MANIFEST_FILE)).ok()?;
    let mut lines = text.lines();
    (lines.next()? == MANIFEST_HEADER).then_some(())?;
    lines.next()?.strip_prefix(NAME_TAG).map(str::to_string)
}

/// FNV-1a, 64 bits: enough to notice that a file changed since recede wrote it.
pub(super) fn fnv1a(bytes: &[u8]) -> u64 {
    fnv1a_update(FNV_OFFSET, bytes)
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

fn fnv1a_update(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The size and [`fnv1a`] hash of the file at `path`, read in pieces (a run's steps.csv
/// can be hundreds of megabytes).
fn hash_file(path: &Path) -> io::Result<(u64, u64)> {
    use std::io::Read;
    let mut file = fs::File::open(path)?;
    let mut buf = vec![0u8; 1 << 16];
    let (mut size, mut h) = (0u64, FNV_OFFSET);
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            return Ok((size, h));
        }
        size += n as u64;
        h = fnv1a_update(h, &buf[..n]);
    }
}

/// Every file under `dir` (relative paths with `/`), and every folder; symbolic links and
/// other non-regular entries are listed as files (they are never recede's).
fn walk(
    dir: &Path,
    prefix: &str,
    files: &mut Vec<String>,
    dirs: &mut Vec<String>,
) -> io::Result<()> {
    let mut entries: Vec<_> = fs::read_dir(dir)?.collect::<Result<_, _>>()?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let name = format!("{prefix}{}", e.file_name().to_string_lossy());
        let kind = e.file_type()?;
        if kind.is_dir() && !kind.is_symlink() {
            dirs.push(format!("{name}/"));
            walk(&e.path(), &format!("{name}/"), files, dirs)?;
        } else {
            files.push(name);
        }
    }
    Ok(())
}

/// The manifest text of the folder `dir`, to be placed as `name`: a line with the name,
/// then one line per file, `size hash path`.
pub(super) fn manifest_of(dir: &Path, name: &str) -> io::Result<String> {
    let (mut files, mut dirs) = (Vec::new(), Vec::new());
    walk(dir, "", &mut files, &mut dirs)?;
    let mut text = format!("{MANIFEST_HEADER}\n{NAME_TAG}{name}\n");
    for f in files {
        if f == MANIFEST_FILE || f == STAGING_MARKER {
            continue;
        }
        let (size, hash) = hash_file(&dir.join(&f))?;
        text.push_str(&format!("{size} {hash:016x} {f}\n"));
    }
    Ok(text)
}

fn parse_manifest(text: &str) -> Option<BTreeMap<String, (u64, u64)>> {
    let mut lines = text.lines();
    if lines.next()? != MANIFEST_HEADER {
        return None;
    }
    let mut out = BTreeMap::new();
    for line in lines {
        if line.starts_with('@') {
            continue;
        }
        let mut parts = line.splitn(3, ' ');
        let size = parts.next()?.parse().ok()?;
        let hash = u64::from_str_radix(parts.next()?, 16).ok()?;
        out.insert(parts.next()?.to_string(), (size, hash));
    }
    Some(out)
}

/// Checks that everything in the existing folder `path` is what recede wrote there.
pub(super) fn verify_replaceable(path: &Path) -> Result<(), OutputError> {
    let shown = path.display();
    let refuse = |why: String| {
        OutputError::Refused(format!(
            "--out: {shown} {why}; refusing to replace it, even with --force (which \
             never removes a file recede did not write)"
        ))
    };
    let (mut files, mut dirs) = (Vec::new(), Vec::new());
    walk(path, "", &mut files, &mut dirs).map_err(|e| OutputError::io(path, e))?;
    if files.is_empty() && dirs.is_empty() {
        return Ok(());
    }
    let manifest = match fs::read_to_string(path.join(MANIFEST_FILE)) {
        Ok(text) => parse_manifest(&text),
        Err(_) => {
            return Err(refuse(format!(
                "is not empty and is not a recede run folder (it has no {MANIFEST_FILE})"
            )))
        }
    };
    let Some(manifest) = manifest else {
        return Err(refuse(format!(
            "has a {MANIFEST_FILE} that recede cannot read"
        )));
    };
    let mut foreign: Vec<String> = Vec::new();
    let mut changed: Vec<String> = Vec::new();
    for f in &files {
        if f == MANIFEST_FILE {
            continue;
        }
        match manifest.get(f) {
            None => foreign.push(f.clone()),
            Some(&(size, hash)) => {
                let p = path.join(f);
                let same = fs::symlink_metadata(&p).is_ok_and(|m| m.is_file() && m.len() == size)
                    && hash_file(&p).is_ok_and(|(_, h)| h == hash);
                if !same {
                    changed.push(f.clone());
                }
            }
        }
    }
    for d in &dirs {
        if !manifest.keys().any(|k| k.starts_with(d.as_str())) {
            foreign.push(d.clone());
        }
    }
    let list = |v: &[String]| {
        let mut s = v.iter().take(5).cloned().collect::<Vec<_>>().join(", ");
        if v.len() > 5 {
            s.push_str(&format!(" and {} more", v.len() - 5));
        }
        s
    };
    if !foreign.is_empty() {
        return Err(refuse(format!(
            "holds files recede did not write ({}): move them out, or choose another folder",
            list(&foreign)
        )));
    }
    if !changed.is_empty() {
        return Err(refuse(format!(
            "holds files that changed since recede wrote them ({})",
            list(&changed)
        )));
    }
    Ok(())
}
