//! Atomic output folders (reports, and through [`Staging::new_for`] any folder a command
//! writes, e.g. a run's): build in a temporary folder next to the target, then swap it in.
//!
//! [`Staging::new`] creates `<parent>/.<name>.staging-<pid>`; everything is written there;
//! [`Staging::commit`] renames an existing target to `<parent>/.<name>.old-<pid>`, renames
//! the staging folder to the target and removes the old one. An interrupted run therefore
//! leaves either the previous report or the new one — never a mixture — plus at most a
//! hidden staging folder, which is removed when dropped (an error return, a panic) and,
//! after a kill, by the next run (a staging folder whose process no longer exists).
//!
//! Only an empty folder or a previous report (a `README.md` starting with
//! [`REPORT_MARK`]) is ever replaced.

use std::path::{Path, PathBuf};

use crate::error::ReportError;

/// A report folder under construction.
#[derive(Debug)]
pub struct Staging {
    target: PathBuf,
    tmp: PathBuf,
    done: bool,
}

/// First characters of a report's `README.md`: a folder is only replaced if it is empty or
/// holds such a file (so `--out src` cannot delete a source folder).
pub const REPORT_MARK: &str = "# Design report";

fn hidden(parent: &Path, name: &str, tag: &str, pid: u32) -> PathBuf {
    parent.join(format!(".{name}.{tag}-{pid}"))
}

impl Staging {
    /// Start building the report folder `target` (its parent is created if needed).
    pub fn new(target: &Path) -> Result<Self, ReportError> {
        Self::new_for(target, "a report", |dir| {
            std::fs::read_to_string(dir.join(crate::layout::README))
                .is_ok_and(|t| t.starts_with(REPORT_MARK))
        })
    }

    /// Start building the folder `target`, which may replace an existing folder only if
    /// it is empty or `is_previous` says it holds a previous result of the same kind
    /// (`what`, for the message: e.g. "a run").
    pub fn new_for(
        target: &Path,
        what: &str,
        is_previous: impl Fn(&Path) -> bool,
    ) -> Result<Self, ReportError> {
        let name = target
            .file_name()
            .and_then(|n| n.to_str())
            .ok_or_else(|| ReportError::Output {
                path: target.to_path_buf(),
                reason: "not a usable folder name".into(),
            })?
            .to_string();
        if target.exists() && !target.is_dir() {
            return Err(ReportError::Output {
                path: target.to_path_buf(),
                reason: "exists and is not a folder".into(),
            });
        }
        let empty = std::fs::read_dir(target).is_ok_and(|mut d| d.next().is_none());
        if target.is_dir() && !empty && !is_previous(target) {
            return Err(ReportError::Output {
                path: target.to_path_buf(),
                reason: format!("exists and is not {what} (nor empty): refusing to replace it"),
            });
        }
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent)
            .map_err(|e| ReportError::io(&parent, "cannot create the folder", e))?;
        remove_stale(&parent, &name, target);
        let tmp = hidden(&parent, &name, "staging", std::process::id());
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)
                .map_err(|e| ReportError::io(&tmp, "cannot remove an old staging folder", e))?;
        }
        std::fs::create_dir(&tmp)
            .map_err(|e| ReportError::io(&tmp, "cannot create the staging folder", e))?;
        Ok(Staging {
            target: target.to_path_buf(),
            tmp,
            done: false,
        })
    }

    /// The folder to write into.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// The final folder.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Swap the finished folder in; returns the target path.
    pub fn commit(mut self) -> Result<PathBuf, ReportError> {
        let parent = self
            .tmp
            .parent()
            .expect("staging has a parent")
            .to_path_buf();
        let name = self
            .target
            .file_name()
            .and_then(|n| n.to_str())
            .expect("checked in new")
            .to_string();
        let old = hidden(&parent, &name, "old", std::process::id());
        if old.exists() {
            std::fs::remove_dir_all(&old)
                .map_err(|e| ReportError::io(&old, "cannot remove an old report copy", e))?;
        }
        let had_old = self.target.exists();
        if had_old {
            std::fs::rename(&self.target, &old).map_err(|e| {
                ReportError::io(&self.target, "cannot move the previous report aside", e)
            })?;
        }
        if let Err(e) = std::fs::rename(&self.tmp, &self.target) {
            if had_old {
                // Put the previous report back.
                let _ = std::fs::rename(&old, &self.target);
            }
            return Err(ReportError::io(
                &self.target,
                "cannot move the new report in place",
                e,
            ));
        }
        self.done = true;
        if had_old {
            std::fs::remove_dir_all(&old)
                .map_err(|e| ReportError::io(&old, "cannot remove the previous report", e))?;
        }
        Ok(self.target.clone())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

/// The entries of `parent` named `.<name>.<tag>-<pid>` whose process is no longer
/// running (Linux: `/proc/<pid>` tells; elsewhere none), with their tag: what a killed
/// process left behind. The one liveness test of the staging and temporary files.
fn stale_entries<'t>(
    parent: &Path,
    name: &str,
    tags: &'t [&'t str],
) -> Vec<(&'t str, std::fs::DirEntry)> {
    if !Path::new("/proc/self").exists() {
        return Vec::new();
    }
    let Ok(entries) = std::fs::read_dir(parent) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for e in entries.flatten() {
        let file = e.file_name();
        let Some(f) = file.to_str() else { continue };
        for &tag in tags {
            if let Some(pid) = f
                .strip_prefix(&format!(".{name}.{tag}-"))
                .and_then(|p| p.parse::<u32>().ok())
                && pid != std::process::id()
                && !Path::new(&format!("/proc/{pid}")).exists()
            {
                out.push((tag, e));
                break;
            }
        }
    }
    out
}

/// Clean up after a process that was killed ([`stale_entries`]): its
/// `.<name>.staging-<pid>` folder is removed; its `.<name>.old-<pid>` folder — the
/// previous report, moved aside just before the kill — is put back if the target is
/// missing, else removed.
fn remove_stale(parent: &Path, name: &str, target: &Path) {
    for (tag, e) in stale_entries(parent, name, &["staging", "old"]) {
        if tag == "old" && !target.exists() {
            let _ = std::fs::rename(e.path(), target);
        } else {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// Remove the hidden temporary files `.NAME.tmp-PID` beside `path` (NAME its file name)
/// that a process no longer running left behind (it was killed or interrupted before
/// its rename): what [`write_atomic`] and the recordings write first. Files of live
/// processes are left alone; without `/proc` nothing is removed.
pub fn remove_stale_temporaries(path: &Path) {
    let (Some(name), parent) = (path.file_name().and_then(|n| n.to_str()), path.parent()) else {
        return;
    };
    let parent = parent
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    for (_, e) in stale_entries(parent, name, &["tmp"]) {
        if e.file_type().is_ok_and(|t| t.is_file()) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Write `contents` to the file `path` whole or not at all: into a hidden temporary file
/// beside it (`.<name>.tmp-<pid>`), then renamed over it. An interrupted write leaves the
/// earlier file as it was; the temporary file is removed if the write fails.
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| std::io::Error::other("not a file name"))?;
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    remove_stale_temporaries(path);
    let tmp = hidden(parent, name, "tmp", std::process::id());
    let written = std::fs::write(&tmp, contents).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

#[cfg(test)]
mod write_atomic_tests {
    use super::*;

    #[test]
    fn replaces_whole_files_and_leaves_nothing_behind() {
        let dir = std::env::temp_dir().join(format!("excite-write-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("table.md");
        write_atomic(&f, b"first").unwrap();
        write_atomic(&f, b"second, longer").unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"second, longer");
        // A write that cannot rename (the target is a folder) keeps the folder and
        // leaves no temporary file.
        let sub = dir.join("sub");
        std::fs::create_dir(&sub).unwrap();
        std::fs::write(sub.join("x"), b"x").unwrap();
        assert!(write_atomic(&sub, b"y").is_err());
        assert_eq!(std::fs::read(sub.join("x")).unwrap(), b"x");
        let names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
