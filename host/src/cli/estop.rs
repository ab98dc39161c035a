//! `dexmulti estop --config CELL.toml [--release]`: engage or release the e-stop input of
//! a running dexmulti-rt. Engaging puts the cell in its safe state at once (the arm
//! stops, the hand holds); the state latches until the host sends a setpoint with
//! CLEAR_FAULTS after the release (`dexmulti stream --clear-faults`). Any process may use
//! this while a host is attached: it does not take the host's role.

use std::path::PathBuf;

use clap::Args;
use dexmulti::config::CellConfig;
use rt_controller::runtime::shm::SharedLink;

/// `dexmulti estop`.
#[derive(Debug, Args)]
pub struct EstopArgs {
    /// Cell configuration (for the link path).
    #[arg(long)]
    pub config: PathBuf,
    /// Release the e-stop input instead of engaging it.
    #[arg(long)]
    pub release: bool,
}

/// Run `dexmulti estop`.
pub fn run(args: &EstopArgs) -> anyhow::Result<()> {
    let config = CellConfig::load(&args.config)?;
    let link = SharedLink::attach(&config.rt.link_path)?;
    link.region().set_estop(!args.release);
    if args.release {
        crate::outln!(
            "e-stop input released; the cell stays in its safe state until a setpoint clears it"
        );
    } else {
        crate::outln!("e-stop engaged: the arm stops and the hand holds");
    }
    Ok(())
}
