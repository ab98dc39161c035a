//! `dexmulti inspect FILE`: duration, channels, rates, gaps and the task of a recording.
//! A truncated or unclosed recording is reported, not an error.

use std::path::PathBuf;

use clap::Args;
use dexmulti::recording::inspect::inspect;
use dexmulti::recording::read_recording;

/// `dexmulti inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The recording (.mcap).
    pub file: PathBuf,
    /// Print one JSON object instead of the report.
    #[arg(long)]
    pub json: bool,
}

/// Run `dexmulti inspect`.
pub fn run(args: &InspectArgs) -> anyhow::Result<()> {
    let recording = read_recording(&args.file)?;
    let report = inspect(&recording);
    if args.json {
        crate::outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        crate::out!("{}", report.render(&args.file.display().to_string()));
    }
    Ok(())
}
