//! The link region in a shared-memory file (`/dev/shm/...` by default), mapped with
//! `mmap(MAP_SHARED)`.
//!
//! `dexmulti-rt` creates the file ([`SharedLink::create`]) and removes it when it exits
//! cleanly; hosts attach to it ([`SharedLink::attach`]). A host that dies leaves the
//! mapping intact, so the next host attaches to the same rings without restarting
//! dexmulti-rt. The pages are faulted in at creation (the region is zeroed through the
//! mapping), so the real-time loop never page-faults on the link.
#![allow(unsafe_code)]

use std::fs::File;
use std::io;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::prelude::rust_2024::*;

use crate::link::{AttachError, LinkRegion};

/// Why the link could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// File system or mapping failure.
    #[error("link {path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// OS error.
        error: io::Error,
    },
    /// No link file.
    #[error("no link at {path}: is dexmulti-rt running with this cell config?")]
    Missing {
        /// The file.
        path: PathBuf,
    },
    /// A ring's counters are corrupted (written by something other than its two ends).
    #[error(
        "link {path}: the {ring} ring is corrupted (its counters say more messages wait than it holds); restart dexmulti-rt"
    )]
    CorruptRing {
        /// The file.
        path: PathBuf,
        /// Which ring (`setpoint` or `state`).
        ring: &'static str,
    },
    /// The region is not usable.
    #[error("link {path}: {error}")]
    Region {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        error: AttachError,
    },
}

/// A mapped link region.
#[derive(Debug)]
pub struct SharedLink {
    ptr: *mut u8,
    len: usize,
    path: PathBuf,
    owner: bool,
}

// SAFETY: the mapping is shared memory accessed only through atomics and the SPSC rings;
// the pointer stays valid until drop.
unsafe impl Send for SharedLink {}
// SAFETY: as above; `region()` hands out shared references only.
unsafe impl Sync for SharedLink {}

fn map(file: &File, len: usize, path: &Path) -> Result<*mut u8, LinkError> {
    // SAFETY: mapping a regular file we hold open, with a length it has (checked by the
    // callers); the result is checked against MAP_FAILED.
    let ptr = unsafe {
        libc::mmap(
            std::ptr::null_mut(),
            len,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_SHARED,
            file.as_raw_fd(),
            0,
        )
    };
    if ptr == libc::MAP_FAILED {
        return Err(LinkError::Io {
            path: path.to_path_buf(),
            error: io::Error::last_os_error(),
        });
    }
    Ok(ptr.cast())
}

impl SharedLink {
    /// RT side: create (or re-create) the region at `path`.
    pub fn create(path: &Path, generation: u64) -> Result<Self, LinkError> {
        use std::os::unix::fs::OpenOptionsExt;
        let io_err = |error| LinkError::Io {
            path: path.to_path_buf(),
            error,
        };
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .open(path)
            .map_err(io_err)?;
        let len = LinkRegion::SIZE;
        file.set_len(len as u64).map_err(io_err)?;
        let ptr = map(&file, len, path)?;
        let link = Self {
            ptr,
            len,
            path: path.to_path_buf(),
            owner: true,
        };
        // SAFETY: ptr is a fresh read-write mapping of `len` bytes owned by `link`.
        unsafe { LinkRegion::init(ptr, len, std::process::id(), generation) }.map_err(|error| {
            LinkError::Region {
                path: path.to_path_buf(),
                error,
            }
        })?;
        Ok(link)
    }

    /// Host side: attach to the region dexmulti-rt created at `path`.
    pub fn attach(path: &Path) -> Result<Self, LinkError> {
        let file = match std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
        {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                return Err(LinkError::Missing {
                    path: path.to_path_buf(),
                });
            }
            Err(error) => {
                return Err(LinkError::Io {
                    path: path.to_path_buf(),
                    error,
                });
            }
        };
        let size = file
            .metadata()
            .map_err(|error| LinkError::Io {
                path: path.to_path_buf(),
                error,
            })?
            .len();
        let len = usize::try_from(size).unwrap_or(0);
        if len < LinkRegion::SIZE {
            return Err(LinkError::Region {
                path: path.to_path_buf(),
                error: AttachError::TooSmall {
                    len,
                    needed: LinkRegion::SIZE,
                },
            });
        }
        let ptr = map(&file, LinkRegion::SIZE, path)?;
        let link = Self {
            ptr,
            len: LinkRegion::SIZE,
            path: path.to_path_buf(),
            owner: false,
        };
        // SAFETY: ptr maps SIZE bytes for the lifetime of `link`.
        unsafe { LinkRegion::attach(ptr, LinkRegion::SIZE) }.map_err(|error| {
            LinkError::Region {
                path: path.to_path_buf(),
                error,
            }
        })?;
        Ok(link)
    }

    /// The region.
    pub fn region(&self) -> &LinkRegion {
        // SAFETY: the mapping was checked at create/attach and lives as long as `self`.
        unsafe { &*(self.ptr as *const LinkRegion) }
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for SharedLink {
    fn drop(&mut self) {
        // SAFETY: unmapping exactly what `map` mapped; no references outlive `self`.
        unsafe { libc::munmap(self.ptr.cast(), self.len) };
        if self.owner {
            std::fs::remove_file(&self.path).ok();
        }
    }
}

/// Whether process `pid` exists (for host takeover after a crash).
pub fn process_alive(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    // SAFETY: kill with signal 0 only checks for existence and permission.
    let ret = unsafe { libc::kill(pid, 0) };
    ret == 0 || io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::messages::Setpoint;

    #[test]
    fn create_attach_exchange_and_cleanup() {
        let path =
            std::env::temp_dir().join(format!("dexmulti-shm-test-{}.link", std::process::id()));
        let missing = SharedLink::attach(&path).unwrap_err();
        assert!(matches!(missing, LinkError::Missing { .. }), "{missing}");
        let rt = SharedLink::create(&path, 3).unwrap();
        let host = SharedLink::attach(&path).unwrap();
        assert_eq!(host.region().generation(), 3);
        host.region()
            .setpoints
            .try_push(Setpoint {
                seq: 9,
                ..Setpoint::default()
            })
            .unwrap();
        assert_eq!(rt.region().setpoints.try_pop().unwrap().seq, 9);
        drop(host);
        drop(rt);
        assert!(!path.exists(), "the owner removes the file");
        std::fs::write(&path, b"garbage").unwrap();
        let bad = SharedLink::attach(&path).unwrap_err();
        assert!(bad.to_string().contains("need"), "{bad}");
        std::fs::remove_file(&path).ok();
        assert!(process_alive(std::process::id()));
    }
}
