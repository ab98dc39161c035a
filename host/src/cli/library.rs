//! `dexmulti library {build,show,from-clouds}`: the skill library file
//! (`docs/skill-library.md`).

use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use clap::Subcommand;
use dexmulti::canonical::Point3;
use dexmulti::config::CellConfig;
use dexmulti::perception::io::npy::parse_floats;
use dexmulti::recording::{Integrity, read_recording};
use dexmulti::skills::build::{BuildConfig, demonstration, library};
use dexmulti::skills::{Library, read_library, write_library};

use super::progress_bar;

/// Library tools.
#[derive(Debug, Subcommand)]
pub enum LibraryCommand {
    /// Segment demonstration recordings into skills and write the library of their task.
    Build {
        /// Recordings (.mcap) of one task.
        #[arg(required = true)]
        recordings: Vec<PathBuf>,
        /// Output library (.dexlib).
        #[arg(short, long)]
        output: PathBuf,
        /// Cell configuration (TOML) with `[skills]`, `[perception.contact]`, `[retrieval]`.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Print a library's task, demonstrations, objects and skills.
    Show {
        /// The library.
        library: PathBuf,
        /// One JSON object instead of the report.
        #[arg(long)]
        json: bool,
    },
    /// Build a library straight from canonical clouds (no skills): one D x N x 3 .npy array
    /// per object, one cloud per demonstration.
    FromClouds {
        /// Task name.
        #[arg(long)]
        task: String,
        /// `LABEL=FILE.npy`, in the instruction's order; every file has the same D.
        #[arg(long = "object", required = true, value_parser = super::retrieve::parse_labelled)]
        objects: Vec<(String, PathBuf)>,
        /// Output library (.dexlib).
        #[arg(short, long)]
        output: PathBuf,
        /// Cell configuration (for `[retrieval] yaw_observable_anisotropy`).
        #[arg(long)]
        config: Option<PathBuf>,
    },
}

/// Loads `--config` or the defaults.
pub fn load_config(path: Option<&Path>) -> anyhow::Result<CellConfig> {
    Ok(match path {
        Some(p) => CellConfig::load(p)?,
        None => CellConfig::default(),
    })
}

/// Run a library command.
pub fn run(cmd: LibraryCommand) -> anyhow::Result<()> {
    match cmd {
        LibraryCommand::Build {
            recordings,
            output,
            config,
        } => build(&recordings, &output, config.as_deref()),
        LibraryCommand::Show { library, json } => show(&library, json),
        LibraryCommand::FromClouds {
            task,
            objects,
            output,
            config,
        } => from_clouds(&task, &objects, &output, config.as_deref()),
    }
}

/// Refuses an output that is one of the inputs: the library would replace the file it
/// was built from.
fn refuse_output_among<'a>(
    output: &Path,
    inputs: impl IntoIterator<Item = &'a Path>,
) -> anyhow::Result<()> {
    use std::os::unix::fs::MetadataExt as _;
    let Ok(out) = std::fs::metadata(output) else {
        // No such file yet: it cannot be an input (an input that does not exist fails
        // when it is read).
        return Ok(());
    };
    for input in inputs {
        if let Ok(i) = std::fs::metadata(input)
            && (i.dev(), i.ino()) == (out.dev(), out.ino())
        {
            bail!(
                "the output {} is the input {}: writing the library would replace it",
                output.display(),
                input.display()
            );
        }
    }
    Ok(())
}

fn build(recordings: &[PathBuf], output: &Path, config: Option<&Path>) -> anyhow::Result<()> {
    refuse_output_among(output, recordings.iter().map(PathBuf::as_path))?;
    let cell = load_config(config)?;
    let cfg = BuildConfig {
        skills: cell.skills.clone(),
        contact: cell.perception.contact,
        yaw_observable_anisotropy: cell.retrieval.yaw_observable_anisotropy,
    };
    let bar = progress_bar(recordings.len() as u64, "segmenting");
    let mut read = Vec::with_capacity(recordings.len());
    for path in recordings {
        bar.set_message(path.display().to_string());
        let rec = read_recording(path)?;
        if rec.problem_count > 0 {
            bail!(
                "recording {}: {} messages do not decode (first: {}); see dexmulti inspect",
                path.display(),
                rec.problem_count,
                rec.problems.first().cloned().unwrap_or_default()
            );
        }
        if let Integrity::Truncated { offset, reason } = &rec.integrity {
            tracing::warn!(
                "recording {} is truncated at byte {offset} ({reason}); using its {} complete frames",
                path.display(),
                rec.frames.len()
            );
        }
        read.push((path, rec));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mut demos = Vec::with_capacity(read.len());
    for (path, rec) in &read {
        let name = path.file_stem().map_or_else(
            || path.display().to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        let (demo, seg) = demonstration(rec, &name, &path.display().to_string(), &cfg)?;
        let labels = rec
            .task
            .as_ref()
            .map(|t| t.objects.clone())
            .unwrap_or_default();
        let keys: Vec<String> = labels
            .iter()
            .zip(&seg.keyframes)
            .map(|(l, k)| format!("{l} at frame {k} ({:.1} s)", rec.frames[*k].time_s))
            .collect();
        crate::outln!("{name}: keyframes {}", keys.join(", "));
        demos.push((demo, rec));
    }
    let lib = library(demos)?;
    write_library(output, &lib)?;
    crate::outln!(
        "wrote {} with {} demonstrations of {} ({})",
        output.display(),
        lib.demonstrations.len(),
        lib.task,
        lib.objects.join(", ")
    );
    Ok(())
}

fn show(path: &Path, json: bool) -> anyhow::Result<()> {
    let lib = read_library(path)?;
    if json {
        crate::outln!("{}", serde_json::to_string_pretty(&summary_json(&lib))?);
        return Ok(());
    }
    crate::outln!("library {}", path.display());
    crate::outln!("task:     {}: \"{}\"", lib.task, lib.instruction);
    crate::outln!("objects:  {}", lib.objects.join(", "));
    crate::outln!(
        "hand:     {}; skills at {} Hz; {} demonstrations",
        lib.hand.as_deref().unwrap_or("unknown"),
        lib.control_rate_hz,
        lib.demonstrations.len()
    );
    for (i, d) in lib.demonstrations.iter().enumerate() {
        crate::outln!("  [{i}] {} ({})", d.name, d.source);
        for o in &d.objects {
            crate::outln!(
                "      {:12} {} points, anisotropy {:.2} (yaw {}), frame c = ({:.3}, {:.3}, {:.3}) m, yaw {:.1} deg",
                o.label,
                o.points.len(),
                o.anisotropy,
                if o.yaw_observable {
                    "observable"
                } else {
                    "unobservable"
                },
                o.frame.centroid[0],
                o.frame.centroid[1],
                o.frame.centroid[2],
                o.frame.yaw_rad.to_degrees()
            );
        }
        for s in &d.skills {
            crate::outln!(
                "      skill {:8} frames {}..{} (keyframe {}), {} steps, {:.1} s",
                s.object,
                s.start_frame,
                s.end_frame,
                s.keyframe,
                s.steps.len(),
                s.steps.len() as f64 / lib.control_rate_hz
            );
        }
    }
    Ok(())
}

fn summary_json(lib: &Library) -> serde_json::Value {
    serde_json::json!({
        "task": lib.task,
        "instruction": lib.instruction,
        "objects": lib.objects,
        "hand": lib.hand,
        "control_rate_hz": lib.control_rate_hz,
        "demonstrations": lib.demonstrations.iter().map(|d| serde_json::json!({
            "name": d.name,
            "source": d.source,
            "objects": d.objects.iter().map(|o| serde_json::json!({
                "label": o.label,
                "points": o.points.len(),
                "anisotropy": o.anisotropy,
                "yaw_observable": o.yaw_observable,
                "centroid_m": o.frame.centroid,
                "yaw_rad": o.frame.yaw_rad,
                "keyframe": o.keyframe,
            })).collect::<Vec<_>>(),
            "skills": d.skills.iter().map(|s| serde_json::json!({
                "object": s.object,
                "start_frame": s.start_frame,
                "keyframe": s.keyframe,
                "end_frame": s.end_frame,
                "steps": s.steps.len(),
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

/// The clouds of a D x N x 3 float array.
pub fn read_cloud_stack(path: &Path) -> anyhow::Result<Vec<Vec<Point3>>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let (shape, values) =
        parse_floats(&bytes).with_context(|| format!("reading {}", path.display()))?;
    let [d, n, 3] = shape[..] else {
        bail!(
            "{}: expected a D x N x 3 array (one cloud per demonstration), got shape {shape:?}",
            path.display()
        );
    };
    Ok((0..d)
        .map(|i| {
            (0..n)
                .map(|j| {
                    let at = (i * n + j) * 3;
                    [values[at], values[at + 1], values[at + 2]]
                })
                .collect()
        })
        .collect())
}

fn from_clouds(
    task: &str,
    objects: &[(String, PathBuf)],
    output: &Path,
    config: Option<&Path>,
) -> anyhow::Result<()> {
    refuse_output_among(output, objects.iter().map(|(_, p)| p.as_path()))?;
    let cell = load_config(config)?;
    let mut labels = Vec::with_capacity(objects.len());
    let mut clouds = Vec::with_capacity(objects.len());
    for (label, path) in objects {
        labels.push(label.clone());
        clouds.push(read_cloud_stack(path)?);
    }
    let lib = Library::from_canonical_clouds(
        task,
        labels,
        clouds,
        cell.retrieval.yaw_observable_anisotropy,
    )?;
    write_library(output, &lib)?;
    crate::outln!(
        "wrote {} with {} demonstrations of {} ({})",
        output.display(),
        lib.demonstrations.len(),
        lib.task,
        lib.objects.join(", ")
    );
    Ok(())
}
