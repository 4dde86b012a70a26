//! The directory lock `DIR/.lock`: one facegear process per dataset directory.
//!
//! An OS file lock (std's `File::try_lock`: `flock` on Unix, `LockFileEx` on Windows) on
//! `DIR/.lock`, held while the [`DirLock`] lives. The kernel drops it when the process ends,
//! however it ends, so a killed run never leaves the directory locked; a second process is refused
//! without waiting. The file's content only names the holder (pid, then host) for that refusal.
//! The file itself stays: on release it is emptied, not deleted, so every process locks the same
//! file (deleting it would let a process that opened the old file and one that creates a new one
//! both succeed). A non-empty file found unlocked was left by a process that did not release it
//! (killed): that is reported as a replaced stale lock.
//!
//! The lock is as good as the file system's locks: local file systems and NFSv4 honour it across
//! processes (NFSv4 across hosts too); a file system without locks is an error naming the file.

use std::fs::{File, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;
use std::time::Duration;

use super::{DatasetError, LOCK_FILE};

/// An exclusive lock on a dataset directory, held while the value lives.
#[derive(Debug)]
pub struct DirLock {
    file: File,
    replaced_stale: Option<u32>,
}

/// The holder recorded in a lock file.
#[derive(Debug, PartialEq)]
struct Owner {
    pid: u32,
    host: Option<String>,
}

fn parse_owner(text: &str) -> Option<Owner> {
    let mut lines = text.lines().map(str::trim);
    let pid = lines.next()?.parse().ok()?;
    let host = lines.next().filter(|h| !h.is_empty()).map(str::to_owned);
    Some(Owner { pid, host })
}

/// This machine's host name ("" when it cannot be found).
fn host_name() -> String {
    #[cfg(unix)]
    {
        let mut buf = [0u8; 256];
        // SAFETY: the buffer is valid for `buf.len()` bytes; gethostname writes at most that.
        let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
        if rc == 0 {
            let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
            return String::from_utf8_lossy(&buf[..end]).trim().to_owned();
        }
        String::new()
    }
    #[cfg(not(unix))]
    {
        std::env::var("COMPUTERNAME").unwrap_or_default()
    }
}

/// The holder named in the lock file of a locked directory. The holder writes its name right
/// after taking the lock, so an empty file is read again a few times before giving up.
fn read_holder(path: &Path) -> Option<Owner> {
    for _ in 0..20 {
        if let Some(owner) = std::fs::read_to_string(path).ok().as_deref().and_then(parse_owner) {
            return Some(owner);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

impl DirLock {
    /// Locks `dir` (created if needed) by an OS lock on `dir/.lock`.
    ///
    /// Errors with [`DatasetError::Locked`] ("directory … is in use by facegear pid N") when
    /// another process (or another `DirLock` of this one) holds it. A lock file left by a killed
    /// holder is taken over and its pid reported by [`DirLock::replaced_stale`].
    pub fn acquire(dir: &Path) -> Result<DirLock, DatasetError> {
        std::fs::create_dir_all(dir).map_err(|e| DatasetError::io("create directory", dir, e))?;
        let path = dir.join(LOCK_FILE);
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| DatasetError::io("open lock file", &path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let owner = read_holder(&path);
                let here = host_name();
                let on_host = match owner.as_ref().and_then(|o| o.host.as_deref()) {
                    Some(h) if h != here => format!(" on host {h}"),
                    _ => String::new(),
                };
                return Err(DatasetError::Locked {
                    dir: dir.to_owned(),
                    lock: path,
                    pid: owner.map(|o| o.pid),
                    on_host,
                });
            }
            Err(TryLockError::Error(e)) => return Err(DatasetError::io("lock", path, e)),
        }
        let mut previous = String::new();
        // Unreadable (non-UTF-8) leftovers are simply overwritten.
        let _ = file.read_to_string(&mut previous);
        let replaced_stale = parse_owner(&previous).map(|o| o.pid);
        let content = format!("{}\n{}\n", std::process::id(), host_name());
        let write = |file: &mut File| -> std::io::Result<()> {
            file.set_len(0)?;
            file.seek(SeekFrom::Start(0))?;
            file.write_all(content.as_bytes())?;
            file.sync_data()
        };
        write(&mut file).map_err(|e| DatasetError::io("write lock file", &path, e))?;
        Ok(DirLock { file, replaced_stale })
    }

    /// The pid of the holder that was killed without releasing the lock, if any.
    pub fn replaced_stale(&self) -> Option<u32> {
        self.replaced_stale
    }
}

impl Drop for DirLock {
    /// Empties the lock file (a clean release), then closing the file drops the OS lock.
    fn drop(&mut self) {
        let _ = self.file.set_len(0);
        let _ = self.file.sync_data();
    }
}
