//! The directory lock `DIR/.lock`: one facegear process per dataset directory.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::{DatasetError, LOCK_FILE};

/// An exclusive lock on a dataset directory, held while the value lives.
///
/// The lock file holds three lines: the owner's pid, its host name and its process start time
/// (clock ticks since boot, `/proc/<pid>/stat` field 22), so that a reused pid is not taken for
/// the owner. A lock whose owner is dead (no `/proc/<pid>`, a zombie, or another start time) is
/// stale and replaced; a lock from another host is never taken as stale.
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
    content: String,
    replaced_stale: Option<u32>,
}

/// The owner recorded in a lock file.
#[derive(Debug, PartialEq)]
struct Owner {
    pid: u32,
    host: Option<String>,
    start: Option<u64>,
}

fn parse_owner(text: &str) -> Option<Owner> {
    let mut lines = text.lines().map(str::trim);
    let pid = lines.next()?.parse().ok()?;
    let host = lines.next().filter(|h| !h.is_empty()).map(str::to_owned);
    let start = lines.next().and_then(|s| s.parse().ok());
    Some(Owner { pid, host, start })
}

fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_owned())
        .unwrap_or_default()
}

/// State letter and start time of process `pid`, from `/proc/<pid>/stat`; `None` if there is
/// no such process.
fn process_state(pid: &str) -> Option<(char, Option<u64>)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces) start with field 3, the state.
    let rest = &stat[stat.rfind(')')? + 1..];
    let mut fields = rest.split_whitespace();
    let state = fields.next()?.chars().next()?;
    let start = fields.nth(18).and_then(|s| s.parse().ok());
    Some((state, start))
}

/// Whether the recorded owner is a live process other than this one.
fn owner_is_alive(owner: &Owner) -> bool {
    if owner.host.as_deref().is_some_and(|h| h != host_name()) {
        return true; // cannot check another host's processes
    }
    let me = std::process::id();
    let my_start = process_state("self").and_then(|(_, s)| s);
    if owner.pid == me && (owner.start.is_none() || owner.start == my_start) {
        return false; // our own leftover
    }
    match process_state(&owner.pid.to_string()) {
        None => false,
        Some(('Z' | 'X', _)) => false,
        Some((_, start)) => match (owner.start, start) {
            (Some(recorded), Some(actual)) => recorded == actual,
            _ => true,
        },
    }
}

/// Creates `path` holding `content` only if it does not exist: write a temp file, then
/// hard-link it into place (atomic, and the lock is never seen half written); falls back to
/// `O_EXCL` creation where hard links are not supported.
fn create_exclusive(path: &Path, content: &str) -> std::io::Result<()> {
    let temp = path.with_file_name(format!("{LOCK_FILE}.{}.tmp", std::process::id()));
    std::fs::write(&temp, content)?;
    let linked = std::fs::hard_link(&temp, path);
    let _ = std::fs::remove_file(&temp);
    match linked {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(e),
        Err(_) => {
            let mut file = std::fs::OpenOptions::new().write(true).create_new(true).open(path)?;
            file.write_all(content.as_bytes())?;
            file.sync_all()
        }
    }
}

impl DirLock {
    /// Locks `dir` (created if needed) by creating `dir/.lock`.
    ///
    /// Errors with [`DatasetError::Locked`] ("directory is in use by facegear pid N") when a
    /// live process holds it; replaces a stale lock and says so in [`DirLock::replaced_stale`].
    pub fn acquire(dir: &Path) -> Result<DirLock, DatasetError> {
        std::fs::create_dir_all(dir).map_err(|e| DatasetError::io("create directory", dir, e))?;
        let path = dir.join(LOCK_FILE);
        let start = process_state("self").and_then(|(_, s)| s);
        let content = format!(
            "{}\n{}\n{}\n",
            std::process::id(),
            host_name(),
            start.map(|s| s.to_string()).unwrap_or_default()
        );
        let mut replaced_stale = None;
        for _ in 0..4 {
            match create_exclusive(&path, &content) {
                Ok(()) => return Ok(DirLock { path, content, replaced_stale }),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(DatasetError::io("create lock file", path, e)),
            }
            let text = match std::fs::read_to_string(&path) {
                Ok(text) => text,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => return Err(DatasetError::io("read lock file", path, e)),
            };
            let owner = parse_owner(&text).ok_or_else(|| DatasetError::BadLock {
                lock: path.clone(),
                what: format!("content {:?} does not start with a pid", text.trim()),
            })?;
            if owner_is_alive(&owner) {
                let on_host = match &owner.host {
                    Some(h) if *h != host_name() => format!(" on host {h}"),
                    _ => String::new(),
                };
                return Err(DatasetError::Locked {
                    dir: dir.to_owned(),
                    lock: path,
                    pid: owner.pid,
                    on_host,
                });
            }
            // Stale: remove it unless someone replaced it meanwhile, then try again.
            if std::fs::read_to_string(&path).ok().as_deref() == Some(text.as_str()) {
                match std::fs::remove_file(&path) {
                    Ok(()) => {}
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(e) => return Err(DatasetError::io("delete stale lock file", path, e)),
                }
                replaced_stale = Some(owner.pid);
            }
        }
        Err(DatasetError::BadLock {
            lock: path,
            what: "it kept changing while being acquired".into(),
        })
    }

    /// The pid of the dead owner whose stale lock was replaced, if any.
    pub fn replaced_stale(&self) -> Option<u32> {
        self.replaced_stale
    }

    /// The lock file.
    #[allow(dead_code)]
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        // Only remove the lock if it is still ours.
        if std::fs::read_to_string(&self.path).ok().as_deref() == Some(self.content.as_str()) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}
