//! `dexmulti retrieve LIB --cloud LABEL=FILE ...`: the demonstration that best matches the
//! observed objects, and their yaws relative to its canonical frames.
//!
//! Each observed cloud (`.npy`, `.ply`, `.pcd`, metres) is centred on its centroid. By
//! default each object gets one hypothesis at its PCA yaw when its footprint anisotropy
//! reaches `[retrieval] yaw_observable_anisotropy`, otherwise the search over the
//! configured yaw set; `--yaws N` searches N yaws for every object, `--shared-yaw` uses
//! one yaw for all objects (the anchor benchmark's objective).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context as _, bail};
use clap::Args;
use dexmulti::canonical::{Point3, wrap_angle};
use dexmulti::perception::io::read_cloud;
use dexmulti::retrieval::{ObservedCloud, RetrievalIndex, YawMode, YawSet};
use dexmulti::skills::read_library;

use super::library::load_config;

/// `dexmulti retrieve`.
#[derive(Debug, Args)]
pub struct RetrieveArgs {
    /// The skill library (.dexlib).
    pub library: PathBuf,
    /// `LABEL=FILE`: an observed cloud of each library object.
    #[arg(long = "cloud", required = true, value_parser = parse_labelled)]
    pub clouds: Vec<(String, PathBuf)>,
    /// Search this many yaws (2πk/N) for every object instead of the default choice.
    #[arg(long)]
    pub yaws: Option<usize>,
    /// One yaw shared by all objects.
    #[arg(long)]
    pub shared_yaw: bool,
    /// Score every hypothesis exactly (slow; for checking the fast search).
    #[arg(long)]
    pub exhaustive: bool,
    /// Cell configuration (`[retrieval]`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `LABEL=PATH`.
pub fn parse_labelled(s: &str) -> Result<(String, PathBuf), String> {
    match s.split_once('=') {
        Some((l, p)) if !l.is_empty() && !p.is_empty() => Ok((l.to_string(), PathBuf::from(p))),
        _ => Err(format!("expected LABEL=FILE, got {s:?}")),
    }
}

fn read(path: &Path) -> anyhow::Result<Vec<Point3>> {
    read_cloud(path).with_context(|| format!("reading observed cloud {}", path.display()))
}

/// Run `dexmulti retrieve`.
pub fn run(args: &RetrieveArgs) -> anyhow::Result<()> {
    let mut cell = load_config(args.config.as_deref())?;
    if let Some(n) = args.yaws {
        cell.retrieval.yaw_hypotheses = n;
    }
    let lib = read_library(&args.library)?;
    let clouds: Vec<(String, Vec<Point3>)> = args
        .clouds
        .iter()
        .map(|(l, p)| Ok((l.clone(), read(p)?)))
        .collect::<anyhow::Result<_>>()?;
    let started = Instant::now();
    let index = RetrievalIndex::from_library(&lib, &cell.retrieval)
        .with_context(|| format!("preparing {}", args.library.display()))?;
    let index_ms = started.elapsed().as_secs_f64() * 1e3;
    let observed: Vec<ObservedCloud<'_>> = clouds
        .iter()
        .map(|(label, points)| ObservedCloud { label, points })
        .collect();
    let mode = match (args.shared_yaw, args.yaws) {
        (true, _) => YawMode::Shared(YawSet::Grid),
        (false, Some(_)) => YawMode::PerObject(vec![YawSet::Grid; lib.objects.len()]),
        (false, None) => YawMode::Auto,
    };
    let started = Instant::now();
    let r = if args.exhaustive {
        index.retrieve_exhaustive(&observed, &mode)?
    } else {
        index.retrieve(&observed, &mode)?
    };
    let search_ms = started.elapsed().as_secs_f64() * 1e3;
    let Some(demo) = lib.demonstrations.get(r.demo) else {
        bail!(
            "retrieval returned demonstration {} of {}",
            r.demo,
            lib.demonstrations.len()
        );
    };
    let margin = r.runner_up_margin.is_finite().then_some(r.runner_up_margin);
    if args.json {
        let objects: Vec<serde_json::Value> = lib
            .objects
            .iter()
            .enumerate()
            .map(|(o, label)| {
                serde_json::json!({
                    "label": label,
                    "yaw_rad": r.object_yaw_rad.get(o),
                    "centroid_m": r.centroids.get(o),
                    "anisotropy": r.observed_anisotropy.get(o),
                })
            })
            .collect();
        let out = serde_json::json!({
            "demo": r.demo,
            "demo_name": demo.name,
            "yaw_rad": r.yaw_rad,
            "yaw_deg": r.yaw_rad.to_degrees(),
            "score": r.score,
            "runner_up": r.runner_up,
            "runner_up_margin": margin,
            "search_ms": search_ms,
            "index_ms": index_ms,
            "hypotheses": r.hypotheses,
            "exact_evaluations": r.exact_evaluations,
            "yaw_convention": "yaw_rad is θ with R_z(-θ)·(P_obs - centroid) ≈ P_canon",
            "objects": objects,
        });
        crate::outln!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    crate::outln!(
        "demonstration {} ({}): score {:.4e} m^2",
        r.demo,
        demo.name,
        r.score
    );
    for (o, label) in lib.objects.iter().enumerate() {
        let yaw = r.object_yaw_rad.get(o).copied().unwrap_or(0.0);
        let c = r.centroids.get(o).copied().unwrap_or([0.0; 3]);
        crate::outln!(
            "  {label:12} yaw {:+.1} deg relative to the demonstration's canonical frame; centroid ({:.3}, {:.3}, {:.3}) m",
            wrap_angle(yaw).to_degrees(),
            c[0],
            c[1],
            c[2]
        );
    }
    match (r.runner_up, margin) {
        (Some(d), Some(m)) => crate::outln!(
            "runner-up: demonstration {d} ({}), {:+.4e} m^2 ({:+.1} %)",
            lib.demonstrations.get(d).map_or("?", |x| x.name.as_str()),
            m,
            100.0 * m / r.score.max(f64::MIN_POSITIVE)
        ),
        _ => crate::outln!("runner-up: none (one demonstration)"),
    }
    crate::outln!(
        "searched {} hypotheses, {} exact Chamfer distances, in {search_ms:.2} ms (library index {index_ms:.0} ms)",
        r.hypotheses,
        r.exact_evaluations
    );
    Ok(())
}
