//! The host's end of the link: attach to dexmulti-rt's region, send setpoints, read
//! states.
//!
//! One host at a time owns the setpoint producer and the state consumer; a host that
//! died is replaced by the next one to attach (checked with `kill(pid, 0)`).

use std::path::Path;
use std::prelude::rust_2024::*;

use super::rt_thread::monotonic_ns;
use super::shm::{LinkError, SharedLink, process_alive};
use crate::messages::{RtState, Setpoint};

/// A host attached to the link.
#[derive(Debug)]
pub struct HostLink {
    link: SharedLink,
    pid: u32,
}

impl HostLink {
    /// Attach to the link at `path` and take the host role.
    pub fn attach(path: &Path) -> Result<Self, LinkError> {
        let link = SharedLink::attach(path)?;
        let pid = std::process::id();
        link.region()
            .claim_host(pid, process_alive)
            .map_err(|error| LinkError::Region {
                path: path.to_path_buf(),
                error,
            })?;
        link.region().host_heartbeat(monotonic_ns());
        Ok(Self { link, pid })
    }

    /// Send a setpoint (stamped with the host time if its stamp is 0). A full ring hands
    /// it back: keep your newest and retry next cycle.
    // Handing the setpoint back (not dropping it) is the point, as in embassy's try_send.
    #[allow(clippy::result_large_err)]
    pub fn send(&self, mut setpoint: Setpoint) -> Result<(), Setpoint> {
        if setpoint.host_time_ns == 0 {
            setpoint.host_time_ns = monotonic_ns();
        }
        self.link.region().host_heartbeat(monotonic_ns());
        self.link.region().setpoints.try_push(setpoint)
    }

    /// The newest state, if any arrived (older ones are discarded). Errors when a ring
    /// of the link is corrupted.
    pub fn newest_state(&self) -> Result<Option<RtState>, LinkError> {
        self.check_rings()?;
        Ok(self.link.region().states.pop_newest().map(|(s, _)| s))
    }

    /// Every state waiting, oldest first, into `out`. Errors when a ring of the link is
    /// corrupted.
    pub fn drain_states(&self, out: &mut Vec<RtState>) -> Result<(), LinkError> {
        self.check_rings()?;
        while let Some(s) = self.link.region().states.try_pop() {
            out.push(s);
        }
        Ok(())
    }

    /// Errors when the setpoint or the state ring is corrupted (see
    /// [`crate::link::ring`]): nothing would move through it again.
    pub fn check_rings(&self) -> Result<(), LinkError> {
        let region = self.link.region();
        for (ring, corrupt) in [
            ("setpoint", region.setpoints.is_corrupt()),
            ("state", region.states.is_corrupt()),
        ] {
            if corrupt {
                return Err(LinkError::CorruptRing {
                    path: self.link.path().to_path_buf(),
                    ring,
                });
            }
        }
        Ok(())
    }

    /// Age of dexmulti-rt's heartbeat (ns).
    pub fn rt_heartbeat_age_ns(&self) -> u64 {
        monotonic_ns().saturating_sub(self.link.region().last_rt_heartbeat())
    }

    /// Engage or release the e-stop input.
    pub fn set_estop(&self, engaged: bool) {
        self.link.region().set_estop(engaged);
    }

    /// The mapped region.
    pub fn region(&self) -> &crate::link::LinkRegion {
        self.link.region()
    }
}

impl Drop for HostLink {
    fn drop(&mut self) {
        self.link.region().release_host(self.pid);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use std::os::unix::fs::FileExt as _;

    use super::*;
    use crate::link::region::LinkRegion;

    /// A state ring whose counters were overwritten (head far past tail, as from random
    /// bytes in the shared file) is a typed error, and reads nothing: draining it used
    /// to push states until memory ran out.
    #[test]
    fn a_corrupted_ring_is_an_error_not_an_endless_drain() {
        let path = std::env::temp_dir().join(format!(
            "dexmulti-host-link-corrupt-{}.link",
            std::process::id()
        ));
        let rt = SharedLink::create(&path, 1).unwrap();
        rt.region().rt_heartbeat(monotonic_ns());
        let host = HostLink::attach(&path).unwrap();
        let mut states = Vec::new();
        host.drain_states(&mut states).unwrap();
        assert_eq!(host.newest_state().unwrap(), None);
        // The state ring's head is its first field.
        let head_at = core::mem::offset_of!(LinkRegion, states) as u64;
        let file = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        file.write_at(&(u64::MAX / 3).to_le_bytes(), head_at)
            .unwrap();
        let err = host.drain_states(&mut states).unwrap_err();
        assert!(
            matches!(err, LinkError::CorruptRing { ring: "state", .. }),
            "{err}"
        );
        assert!(err.to_string().contains("restart dexmulti-rt"), "{err}");
        assert!(states.is_empty());
        assert!(host.newest_state().is_err());
        drop(host);
        drop(rt);
    }
}
