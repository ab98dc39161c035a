//! `cargo bench -p dexmulti --bench perception`: the perception kernels against their
//! references on the same inputs (`../shared/anchors/data`), single-threaded.
//!
//! Times are wall-clock medians of repeated runs after warm-up (and the minimum, less
//! sensitive to other processes on a shared machine). The Open3D / fpsample / NumPy
//! reference is measured in the same run by `perception_reference.py` when a Python with
//! open3d and fpsample is found (`DEXMULTI_REF_PYTHON`, else `<workspace>/.venv-bench`);
//! otherwise the figures of `perception_anchor.json` are used, and the printout says so.
//! Every row is then timed again in turns with ours (the script's `--serve` mode), so that
//! the machine's slow spells fall on both sides of a ratio alike; the times the reference
//! took alone, before our runs, are printed at the end. Ratios are reference time / our
//! time: the medians' ratio, and beside it the minima's, from the runs in turns. The
//! identity of SOR, ROR, DBSCAN and FPS with Open3D is checked on the anchor
//! intermediates and, with the live reference, on harder inputs.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::print_stdout
)]

#[path = "common/reference_python.rs"]
mod reference_python;

use std::collections::BTreeMap;
use std::io::{BufRead as _, BufReader, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use dexmulti::kinematics::{GeometrySet, HandPointCloud, Transform, models};
use dexmulti::perception::Point3;
use dexmulti::perception::camera::{CameraConfig, CameraModel, Extrinsics, Intrinsics};
use dexmulti::perception::config::PerceptionConfig;
use dexmulti::perception::contact::ContactMap;
use dexmulti::perception::crop::select;
use dexmulti::perception::dbscan::{Dbscan, largest_cluster};
use dexmulti::perception::fps::FarthestPointSampler;
use dexmulti::perception::io::npy;
use dexmulti::perception::pipeline::{DenoisePipeline, STAGES};
use dexmulti::perception::render::{RenderShape, Rendering, SceneObject, render_into};
use dexmulti::perception::render_noise::DepthNoise;
use dexmulti::perception::ror::RadiusOutlierFilter;
use dexmulti::perception::sor::StatisticalOutlierFilter;
use dexmulti::rng::Rng;

/// Median (the upper middle value) and minimum of non-empty times.
fn median_min(mut t: Vec<f64>) -> (f64, f64) {
    t.sort_by(f64::total_cmp);
    (t[t.len() / 2], t[0])
}

/// Median and minimum wall time (ms) of `reps` runs after 3 warm-up runs.
fn time(reps: usize, mut f: impl FnMut()) -> (f64, f64) {
    for _ in 0..3 {
        f();
    }
    median_min(
        (0..reps)
            .map(|_| {
                let s = Instant::now();
                f();
                s.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    )
}

/// Machine-wide busy fraction (all cores) since the previous call, from /proc/stat.
struct Load(Option<(u64, u64)>);
impl Load {
    fn sample() -> Option<(u64, u64)> {
        let s = std::fs::read_to_string("/proc/stat").ok()?;
        let v: Vec<u64> = s
            .lines()
            .next()?
            .split_whitespace()
            .skip(1)
            .filter_map(|x| x.parse().ok())
            .collect();
        let idle = v.get(3)? + v.get(4).copied().unwrap_or(0);
        Some((v.iter().sum(), idle))
    }
    fn busy_cores(&mut self, cores: f64) -> Option<f64> {
        let now = Self::sample()?;
        let prev = self.0.replace(now)?;
        let (dt, di) = (now.0.checked_sub(prev.0)?, now.1.checked_sub(prev.1)?);
        (dt > 0).then(|| (dt - di) as f64 / dt as f64 * cores)
    }
}

fn points(dir: &Path, name: &str) -> Result<Vec<Point3>> {
    let p = dir.join(format!("{name}.npy"));
    npy::parse_points(&std::fs::read(&p).with_context(|| format!("reading {}", p.display()))?)
        .with_context(|| format!("parsing {}", p.display()))
}

fn integers(path: &Path) -> Result<Vec<i64>> {
    npy::parse_integers(
        &std::fs::read(path).with_context(|| format!("reading {}", path.display()))?,
    )
    .with_context(|| format!("parsing {}", path.display()))
}

/// Reference timings (ms): live from the Python reference, else from the anchor JSON.
struct Reference {
    times: BTreeMap<String, f64>,
    live: bool,
    out_dir: PathBuf,
    note: String,
}

fn python() -> Option<PathBuf> {
    reference_python::reference_python("DEXMULTI_REF_PYTHON")
}

fn reference_script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/perception_reference.py")
}

fn reference(data: &Path, out_dir: &Path) -> Reference {
    let script = reference_script();
    if let Some(py) = python() {
        println!(
            "running the reference ({} {}) ...",
            py.display(),
            script.display()
        );
        match Command::new(&py)
            .arg(&script)
            .arg(data)
            .arg(out_dir)
            .output()
        {
            Ok(o) if o.status.success() => {
                let times = String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .filter_map(|l| {
                        let mut t = l.split_whitespace();
                        (t.next() == Some("time")).then_some(())?;
                        Some((t.next()?.to_string(), t.next()?.parse().ok()?))
                    })
                    .collect();
                return Reference {
                    times,
                    live: true,
                    out_dir: out_dir.to_path_buf(),
                    note: "measured now by perception_reference.py (Open3D single-threaded)".into(),
                };
            }
            Ok(o) => println!(
                "reference failed ({}): {}",
                o.status,
                String::from_utf8_lossy(&o.stderr)
                    .lines()
                    .last()
                    .unwrap_or("")
            ),
            Err(e) => println!("reference could not start: {e}"),
        }
    }
    // Fallback: the anchor's single-threaded figures, mapped to the same row names.
    let mut times = BTreeMap::new();
    let json = data.join("../perception_anchor.json");
    if let Ok(text) = std::fs::read_to_string(&json)
        && let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
        && let Some(rows) = v["modes"]["single"]["rows"].as_array()
    {
        for r in rows {
            let (Some(name), Some(ms)) = (r["name"].as_str(), r["median_ms"].as_f64()) else {
                continue;
            };
            let mapped = match name {
                "pipeA.TOTAL" => Some("open3d.pipeline_A".to_string()),
                "pipeB.TOTAL" => Some("open3d.pipeline_B".to_string()),
                n if n.starts_with("pipe") => {
                    let (o, stage) = (&n[4..5], &n[6..]);
                    match stage {
                        "statistical_outlier" => Some(format!("open3d.sor_{o}")),
                        "radius_outlier" => Some(format!("open3d.ror_{o}")),
                        _ => None,
                    }
                }
                n if n.starts_with("open3d.dbscan_") => Some(n.to_string()),
                n if n.starts_with("fps.open3d_") => Some(format!("open3d.fps_{}", &n[11..])),
                n if n.starts_with("fpsample.") => Some(n.to_string()),
                _ => None,
            };
            if let Some(m) = mapped {
                times.insert(m, ms);
            }
        }
    }
    Reference {
        times,
        live: false,
        out_dir: out_dir.to_path_buf(),
        note: "NOT measured now (no Python with open3d and fpsample found, or the run failed: see above); figures from perception_anchor.json (single mode), taken on another machine, so these ratios are not same-run ratios".into(),
    }
}

/// Our pipeline's median over its minimum above which the printout says that our runs were
/// slowed: by other load in a slow spell (docs/perception.md, round 21), or by a CPU whose
/// clock moves between runs (round 22).
const SPELL_SPREAD: f64 = 1.15;

/// One row: our median and minimum, the reference's median, the ratio of the medians and,
/// when the reference took turns with ours, the ratio of the minima.
fn ratio_line(name: &str, ours: (f64, f64), reference: Option<(f64, Option<f64>)>, target: &str) {
    let (med, min) = ours;
    match reference {
        Some((r, r_min)) => println!(
            "{name:<34} {med:9.3} {min:9.3} {r:10.3} {:8.1}x {:>9}  {target}",
            r / med,
            r_min.map_or("-".into(), |m| format!("{:.1}x", m / min))
        ),
        None => println!(
            "{name:<34} {med:9.3} {min:9.3} {:>10} {:>9} {:>9}  {target}",
            "-", "-", "-"
        ),
    }
}

fn identical(name: &str, ours: &[i64], theirs: &[i64]) {
    let diff =
        ours.iter().zip(theirs).filter(|(a, b)| a != b).count() + ours.len().abs_diff(theirs.len());
    println!(
        "  {name:<46} {}",
        if diff == 0 {
            format!("identical ({} values)", ours.len())
        } else {
            format!("DIFFERENT in {diff} of {} values", theirs.len())
        }
    );
}

/// The pipeline on `raw` `reps` times: (median, min) in ms, and each stage's minimum.
fn time_pipeline(
    cfg: &PerceptionConfig,
    raw: &[Point3],
    reps: usize,
) -> Result<((f64, f64), String)> {
    let mut pipe = DenoisePipeline::new(cfg)?;
    let mut stage_min = [f64::INFINITY; 7];
    let t = time(reps, || {
        let rep = pipe.run(raw, None).unwrap().report;
        for (m, d) in stage_min.iter_mut().zip(rep.time) {
            *m = m.min(d.as_secs_f64() * 1e3);
        }
    });
    let stages: Vec<String> = STAGES
        .iter()
        .zip(stage_min)
        .map(|(s, m)| format!("{s} {m:.3}"))
        .collect();
    Ok((t, stages.join(", ")))
}

/// Timed jobs per object: pipeline, SOR, ROR, DBSCAN, FPS of the clean cloud, FPS 8192.
const JOBS_PER_OBJECT: usize = 6;

/// One object's anchor clouds, and the statistical filter's output (ROR's input).
struct Object {
    name: &'static str,
    raw: Vec<Point3>,
    ds: Vec<Point3>,
    dbin: Vec<Point3>,
    clean: Vec<Point3>,
    after_sor: Vec<Point3>,
}

impl Object {
    fn load(data: &Path, name: &'static str) -> Result<Self> {
        let ds = points(data, &format!("obj{name}_ds8192"))?;
        let after_sor = select(&ds, &StatisticalOutlierFilter::default().run(&ds, 20, 2.0)?);
        Ok(Self {
            name,
            raw: points(data, &format!("obj{name}_raw"))?,
            ds,
            dbin: points(data, &format!("obj{name}_dbscan_in"))?,
            clean: points(data, &format!("obj{name}_clean"))?,
            after_sor,
        })
    }
}

/// The state each object's timed jobs own.
struct Filters {
    pipe: DenoisePipeline,
    sor: StatisticalOutlierFilter,
    ror: RadiusOutlierFilter,
    db: Dbscan,
    fps: FarthestPointSampler,
    fps8: FarthestPointSampler,
}

impl Filters {
    fn new(cfg: &PerceptionConfig) -> Result<Self> {
        Ok(Self {
            pipe: DenoisePipeline::new(cfg)?,
            sor: StatisticalOutlierFilter::default(),
            ror: RadiusOutlierFilter::default(),
            db: Dbscan::default(),
            fps: FarthestPointSampler::default(),
            fps8: FarthestPointSampler::default(),
        })
    }
}

/// One timed row: our job, and the reference row it is compared with (the name the
/// reference prints), if any.
struct Job<'a> {
    run: Box<dyn FnMut() + 'a>,
    reference: Option<String>,
}

impl<'a> Job<'a> {
    fn new(reference: Option<String>, run: impl FnMut() + 'a) -> Self {
        Self {
            run: Box::new(run),
            reference,
        }
    }
}

/// A row's median and minimum (ms): ours, and the reference's when it took turns with ours.
struct Timed {
    ours: (f64, f64),
    reference: Option<(f64, f64)>,
}

/// Median and minimum wall time (ms) of `blocks × BLOCK` runs of each job, and of its
/// reference row's runs in between. The jobs take turns block by block: each block is the
/// reference row's runs (about `REF_BLOCK_MS` of them, at least one) when a reference
/// server runs, then one untimed run of ours (caches and branch predictors warm again
/// after the other jobs) and `BLOCK` timed ones; the median is the upper middle value.
///
/// Why turns: the machine's two cores are shared, and a burst of another process's work
/// that covered one row whole (41 runs in a row, under 0.1 s) moved its median by
/// 20-50 %; spread over every row's blocks, a burst that covers fewer than half of a
/// row's blocks keeps its median among the undisturbed runs' times. Why the reference in
/// the same turns: the machine also has slow spells (1.4-1.5× on both sides) from tens of
/// milliseconds to minutes long, and a reference timed alone, before our runs, often
/// met other spells than ours: ratios then reported the spells, not the code. (Each run
/// taking its turn alone measured every kernel cold, 10-50 % slower even in its minimum:
/// not how the reference is timed.)
fn in_turns(
    jobs: &mut [Job<'_>],
    blocks: usize,
    mut server: Option<ReferenceServer>,
    alone: &BTreeMap<String, f64>,
) -> Vec<Timed> {
    const BLOCK: usize = 20;
    const REF_BLOCK_MS: f64 = 20.0;
    let mut ours = vec![Vec::with_capacity(blocks * BLOCK); jobs.len()];
    let mut theirs = vec![Vec::new(); jobs.len()];
    for _ in 0..blocks {
        for ((job, ours), theirs) in jobs.iter_mut().zip(&mut ours).zip(&mut theirs) {
            if let (Some(s), Some(name)) = (&mut server, &job.reference) {
                // NaN (no alone time) casts to 0, and so to one run.
                let reps = alone
                    .get(name)
                    .map_or(1, |&ms| ((REF_BLOCK_MS / ms).ceil() as usize).clamp(1, 10));
                match s.times(name, 0, reps) {
                    Ok(t) => theirs.extend(t),
                    Err(e) => {
                        println!("the reference server failed ({e:#}): reference rows alone");
                        server = None;
                    }
                }
            }
            (job.run)();
            for _ in 0..BLOCK {
                let s = Instant::now();
                (job.run)();
                ours.push(s.elapsed().as_secs_f64() * 1e3);
            }
        }
    }
    let complete = server.is_some();
    ours.into_iter()
        .zip(theirs)
        .map(|(o, t)| Timed {
            ours: median_min(o),
            reference: (complete && !t.is_empty()).then(|| median_min(t)),
        })
        .collect()
}

/// The reference's `--serve` mode: its rows timed on request, between our own runs (the
/// protocol is in `perception_reference.py`).
struct ReferenceServer {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
}

impl ReferenceServer {
    /// Starts the server and waits until it has loaded its libraries and inputs.
    fn start(py: &Path, script: &Path, data: &Path, out_dir: &Path) -> Result<Self> {
        let mut child = Command::new(py)
            .arg(script)
            .arg("--serve")
            .arg(data)
            .arg(out_dir)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .with_context(|| format!("starting {} --serve", script.display()))?;
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            bail!("the server's pipes were not opened");
        };
        let mut server = Self {
            child,
            stdin,
            stdout: BufReader::new(stdout),
        };
        let ready = server.answer()?;
        if ready.trim() != "ready" {
            bail!("the server answered {ready:?} instead of \"ready\"");
        }
        Ok(server)
    }

    fn answer(&mut self) -> Result<String> {
        let mut line = String::new();
        if self.stdout.read_line(&mut line)? == 0 {
            bail!("the server closed its output");
        }
        Ok(line)
    }

    /// Row `name`: `warm` untimed runs, then the times (ms) of `timed` runs.
    fn times(&mut self, name: &str, warm: usize, timed: usize) -> Result<Vec<f64>> {
        writeln!(self.stdin, "time {name} {warm} {timed}")?;
        self.stdin.flush()?;
        let line = self.answer()?;
        let mut words = line.split_whitespace();
        if words.next() != Some("times") {
            bail!("the server answered {:?}", line.trim());
        }
        let t = words
            .map(str::parse)
            .collect::<Result<Vec<f64>, _>>()
            .with_context(|| format!("parsing {:?}", line.trim()))?;
        if t.len() != timed {
            bail!("asked for {timed} times, got {}", t.len());
        }
        Ok(t)
    }
}

impl Drop for ReferenceServer {
    fn drop(&mut self) {
        writeln!(self.stdin, "quit").ok();
        self.child.wait().ok();
    }
}

/// Quick A/B modes for one kernel alone on both objects (no reference, no other rows):
/// `DEXMULTI_BENCH_SOR_ONLY`, `_DBSCAN_ONLY`, `_FPS_ONLY`, `_CONTACT_ONLY` or
/// `_PIPELINE_ONLY` (the whole pipeline with its stage minima) `=<repetitions>`. Returns
/// whether one ran.
fn quick_mode(data: &Path) -> Result<bool> {
    let reps = |stage: &str| {
        std::env::var(format!("DEXMULTI_BENCH_{stage}_ONLY"))
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
    };
    if let Some(reps) = reps("CONTACT") {
        let object = points(data, "objA_fps512")?;
        let hand = grasping_hand()?;
        let mut cm = ContactMap::default();
        cm.estimate_normals(&object, 30)?;
        let (med, min) = time(reps, || {
            cm.compute(&object, &hand, 1.0, 10.0).unwrap();
        });
        println!("contact map: median {med:.3} ms, min {min:.3} ms");
        return Ok(true);
    }
    if let Some(reps) = reps("PIPELINE") {
        let cfg = PerceptionConfig::default();
        for o in ["A", "B"] {
            let raw = points(data, &format!("obj{o}_raw"))?;
            let ((med, min), stages) = time_pipeline(&cfg, &raw, reps)?;
            println!("pipeline {o}: median {med:.3} ms, min {min:.3} ms; stage minima {stages}");
        }
        return Ok(true);
    }
    let (stage, input, reps) = match (reps("SOR"), reps("DBSCAN"), reps("FPS")) {
        (Some(r), _, _) => ("SOR", "ds8192", r),
        (_, Some(r), _) => ("DBSCAN", "dbscan_in", r),
        (_, _, Some(r)) => ("FPS", "clean", r),
        _ => return Ok(false),
    };
    let mut sor = StatisticalOutlierFilter::default();
    let mut db = Dbscan::default();
    let mut fps = FarthestPointSampler::default();
    for o in ["A", "B"] {
        let cloud = points(data, &format!("obj{o}_{input}"))?;
        let (med, min) = time(reps, || match stage {
            "SOR" => drop(sor.run(&cloud, 20, 2.0).unwrap()),
            "DBSCAN" => drop(db.run(&cloud, 0.01, 10).unwrap()),
            _ => drop(fps.sample(&cloud, 512, 0).unwrap()),
        });
        print!("{stage} {o}: median {med:.3} ms, min {min:.3} ms");
        if stage == "FPS" {
            // Its build alone (Morton order, leaves, boxes): one pick needs nothing else.
            let (bmed, bmin) = time(reps, || drop(fps.sample(&cloud, 1, 0).unwrap()));
            print!(" (of which building: median {bmed:.3} ms, min {bmin:.3} ms)");
        }
        println!();
    }
    Ok(true)
}

fn main() -> Result<()> {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/anchors/data");
    if !data.join("objA_raw.npy").is_file() {
        println!(
            "SKIP: {} not found (shared anchors not mounted)",
            data.display()
        );
        return Ok(());
    }
    if quick_mode(&data)? {
        return Ok(());
    }
    let out_dir = std::env::temp_dir().join(format!("dexmulti-bench-{}", std::process::id()));
    std::fs::create_dir_all(&out_dir)?;

    // The contact scene is written first so that the reference can time it too.
    let object = points(&data, "objA_fps512")?;
    let hand = grasping_hand()?;
    std::fs::write(
        out_dir.join("contact_object.npy"),
        npy::encode_points(&object, npy::FloatType::F64),
    )?;
    std::fs::write(
        out_dir.join("contact_hand.npy"),
        npy::encode_points(&hand, npy::FloatType::F64),
    )?;

    let reference = reference(&data, &out_dir);
    let r = |k: &str| reference.times.get(k).copied();
    let cores = std::thread::available_parallelism().map_or(1.0, |n| n.get() as f64);
    let cfg = PerceptionConfig::default();
    // 10 blocks of 20 runs a row, the rows taking turns block by block (see `in_turns`).
    const BLOCKS: usize = 10;

    // The reference's rows again, in turns with ours, when its server starts.
    let server = match (reference.live, python()) {
        (true, Some(py)) => ReferenceServer::start(&py, &reference_script(), &data, &out_dir)
            .map_err(|e| println!("the reference server did not start ({e:#})"))
            .ok(),
        _ => None,
    };
    println!("\nreference: {}", reference.note);
    if server.is_some() {
        println!(
            "reference rows timed in turns with ours (perception_reference.py --serve); \
             timed alone before ours, they are listed at the end"
        );
    }
    println!(
        "all times in ms, single thread; ratio = reference median / our median; min ratio = \
         reference minimum / our minimum (in turns only: the minima are the runs least \
         disturbed by other load)\n"
    );
    println!(
        "{:<34} {:>9} {:>9} {:>10} {:>9} {:>9}  target",
        "row", "median", "min", "reference", "ratio", "min ratio"
    );
    let objects = ["A", "B"]
        .into_iter()
        .map(|o| Object::load(&data, o))
        .collect::<Result<Vec<_>>>()?;
    // The contact scene's normals, for the map's job.
    let mut cm = ContactMap::default();
    cm.estimate_normals(&object, 30)?;
    let mut cm_normals = ContactMap::default();
    // The fastest fpsample variant of each object (timed alone), which FPS 8192 -> 512
    // is compared with.
    let fastest = |o: &str| {
        [
            "fps",
            "fps_npdu",
            "bucket_kdtree",
            "bucket_kdline_h5",
            "bucket_kdline_h7",
        ]
        .into_iter()
        .filter_map(|v| r(&format!("fpsample.{v}_{o}")).map(|t| (t, v)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, v)| v)
    };

    // Every timed row is one job; the jobs take turns (see `in_turns`).
    let mut load = Load(Load::sample());
    let mut stage_min = [[f64::INFINITY; STAGES.len()]; 2];
    let mut filters: Vec<Filters> = objects
        .iter()
        .map(|_| Filters::new(&cfg))
        .collect::<Result<_>>()?;
    let mut jobs: Vec<Job<'_>> = Vec::new();
    for ((ob, f), sm) in objects.iter().zip(&mut filters).zip(&mut stage_min) {
        let o = ob.name;
        let Filters {
            pipe,
            sor,
            ror,
            db,
            fps,
            fps8,
        } = f;
        jobs.push(Job::new(Some(format!("open3d.pipeline_{o}")), move || {
            let rep = pipe.run(&ob.raw, None).unwrap().report;
            for (m, d) in sm.iter_mut().zip(rep.time) {
                *m = m.min(d.as_secs_f64() * 1e3);
            }
        }));
        jobs.push(Job::new(Some(format!("open3d.sor_{o}")), move || {
            sor.run(&ob.ds, 20, 2.0).unwrap();
        }));
        jobs.push(Job::new(Some(format!("open3d.ror_{o}")), move || {
            ror.run(&ob.after_sor, 0.01, 16).unwrap();
        }));
        jobs.push(Job::new(Some(format!("open3d.dbscan_{o}")), move || {
            db.run(&ob.dbin, 0.01, 10).unwrap();
        }));
        jobs.push(Job::new(Some(format!("open3d.fps_{o}")), move || {
            fps.sample(&ob.clean, 512, 0).unwrap();
        }));
        let fastest_name = fastest(o).map(|v| format!("fpsample.{v}_{o}"));
        jobs.push(Job::new(fastest_name, move || {
            fps8.sample(&ob.ds, 512, 0).unwrap();
        }));
    }
    // NumPy's contact map (with Open3D's normals) is compared with our normals + map.
    jobs.push(Job::new(Some("numpy.contact_map".into()), || {
        cm_normals.estimate_normals(&object, 30).unwrap();
    }));
    jobs.push(Job::new(None, || {
        cm.compute(&object, &hand, 1.0, 10.0).unwrap();
    }));
    let paired = server.is_some();
    let times = in_turns(&mut jobs, BLOCKS, server, &reference.times);
    let names: Vec<Option<String>> = jobs.iter().map(|j| j.reference.clone()).collect();
    drop(jobs);
    assert_eq!(times.len(), 2 * JOBS_PER_OBJECT + 2, "one time per job");
    // Job `i`'s reference: in turns with ours if it ran so, else alone (or the anchor's).
    // With the reference's minimum when it took turns.
    let ref_of = |i: usize| match times[i].reference {
        Some((med, min)) => Some((med, Some(min))),
        None => names[i].as_deref().and_then(r).map(|med| (med, None)),
    };

    let mut identity = Vec::new();
    for ((ob, j), sm) in objects
        .iter()
        .zip((0..).step_by(JOBS_PER_OBJECT))
        .zip(stage_min)
    {
        let o = ob.name;
        let (ds, dbin, clean) = (&ob.ds, &ob.dbin, &ob.clean);
        let row = |i: usize| times[j + i].ours;
        ratio_line(
            &format!("pipeline {o} (masked cloud -> 512)"),
            row(0),
            ref_of(j),
            "<= 2 ms, >= 40x",
        );
        if let Some((med, min)) = times[j].reference {
            println!(
                "    Open3D's pipeline in turns with ours: median {med:.3}, min {min:.3}; alone, before ours: median {}",
                r(&format!("open3d.pipeline_{o}")).map_or("-".into(), |a| format!("{a:.3}"))
            );
            // How far each side's median sits above its minimum: for ours 1.03-1.15 in the
            // runs of round 21 that met 40x, 1.37-1.63 in the three that did not; 1.12-1.47
            // on round 22's machine, whose clock moved between runs by up to 1.3x.
            let (ours_med, ours_min) = row(0);
            let spread = ours_med / ours_min;
            println!(
                "    median / minimum: ours {spread:.2}, Open3D's {:.2}{}",
                med / min,
                if spread > SPELL_SPREAD {
                    "; our runs were slowed (other load, or the CPU clock moving between runs)"
                } else {
                    ""
                }
            );
        }
        let stages: Vec<String> = STAGES
            .iter()
            .zip(sm)
            .map(|(s, m)| format!("{s} {m:.3}"))
            .collect();
        println!(
            "    stage minima inside the pipeline: {}",
            stages.join(", ")
        );
        ratio_line(
            &format!("  SOR {o} (8192 points)"),
            row(1),
            ref_of(j + 1),
            ">= 10x",
        );
        let mut sor = StatisticalOutlierFilter::default();
        let sor_kept = sor.run(ds, 20, 2.0)?;
        let after_sor = &ob.after_sor;
        ratio_line(&format!("  ROR {o}"), row(2), ref_of(j + 2), ">= 10x");
        let mut ror = RadiusOutlierFilter::default();
        let ror_kept = ror.run(after_sor, 0.01, 16)?;
        let mut db = Dbscan::default();
        ratio_line(&format!("  DBSCAN {o}"), row(3), ref_of(j + 3), ">= 10x");
        let mut fps = FarthestPointSampler::default();
        ratio_line(
            &format!("  FPS {o} ({} -> 512)", clean.len()),
            row(4),
            ref_of(j + 4),
            ">= 10x",
        );
        // Without a live reference, the anchor's variants decide the fastest.
        let fastest = fastest(o);
        ratio_line(
            &format!("  FPS {o} 8192 -> 512 vs fpsample"),
            row(5),
            ref_of(j + 5),
            &format!(">= 2x (fastest: {})", fastest.unwrap_or("-")),
        );

        // Identity with Open3D on the anchor intermediates.
        let lab = db.run(dbin, 0.01, 10)?;
        let keep = largest_cluster(&lab).unwrap_or(0);
        let cluster: Vec<Point3> = dbin
            .iter()
            .zip(&lab)
            .filter(|(_, l)| **l == keep)
            .map(|(p, _)| *p)
            .collect();
        let mut fidx = fps.sample(&cluster, 512, 0)?;
        fidx.sort_unstable();
        identity.push((
            o,
            select(after_sor, &ror_kept) == *dbin,
            lab,
            cluster == *clean,
            select(&cluster, &fidx) == points(&data, &format!("obj{o}_fps512"))?,
        ));
        if reference.live {
            let rd = &reference.out_dir;
            let sk = integers(&rd.join(format!("ref_obj{o}_sor_kept.npy")))?;
            let rk = integers(&rd.join(format!("ref_obj{o}_ror_kept.npy")))?;
            let dl = integers(&rd.join(format!("ref_obj{o}_ds_dbscan_labels.npy")))?;
            let fi = integers(&rd.join(format!("ref_obj{o}_ds_fps_indices.npy")))?;
            let ours_dl: Vec<i64> = db
                .run(ds, 0.01, 10)?
                .iter()
                .map(|&l| i64::from(l))
                .collect();
            let mut ours_fi: Vec<i64> = fps.sample(ds, 512, 0)?.iter().map(|&i| i as i64).collect();
            ours_fi.sort_unstable();
            identity_live(
                o,
                &sor_kept,
                &ror_kept,
                &ours_dl,
                &ours_fi,
                (&sk, &rk, &dl, &fi),
            );
        }
    }

    let c0 = 2 * JOBS_PER_OBJECT;
    let (normals, map) = (times[c0].ours, times[c0 + 1].ours);
    let both = (normals.0 + map.0, normals.1 + map.1);
    println!();
    ratio_line(
        &format!("contact map (512 x {} hand points)", hand.len()),
        map,
        None,
        "<= 0.5 ms",
    );
    ratio_line("  normals (PCA, k = 30)", normals, None, "");
    ratio_line("  normals + map vs NumPy/Open3D", both, ref_of(c0), "");
    let ours_c = cm.values().to_vec();
    if reference.live {
        let rc = npy::parse_floats(&std::fs::read(out_dir.join("ref_contact.npy"))?)?.1;
        let max = ours_c
            .iter()
            .zip(&rc)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!("  contact values vs NumPy with Open3D normals: max |dC| = {max:.2e}");
    }

    // Renderer.
    let (fps_clean, fps_noisy) = renderer_fps()?;
    println!(
        "\nrenderer 640x480, table + box + ball + can: {fps_clean:.0} fps noiseless, {fps_noisy:.0} fps with noise and masks (single thread)"
    );

    println!("\nidentity with Open3D (anchor intermediates from perception_anchor.py):");
    for (o, ror_ok, lab, clean_ok, fps_ok) in identity {
        let theirs = integers(&data.join(format!("obj{o}_dbscan_labels.npy")))?;
        println!(
            "  object {o}: SOR+ROR output {}",
            if ror_ok { "identical" } else { "DIFFERENT" }
        );
        identical(
            &format!("object {o}: DBSCAN labels"),
            &lab.iter().map(|&l| i64::from(l)).collect::<Vec<_>>(),
            &theirs,
        );
        println!(
            "  object {o}: largest cluster {}, FPS 512 from 0 {}",
            if clean_ok { "identical" } else { "DIFFERENT" },
            if fps_ok { "identical" } else { "DIFFERENT" }
        );
    }
    if paired {
        // The rows taken in turns with ours, as the reference timed them alone first.
        let alone: Vec<String> = names
            .iter()
            .flatten()
            .filter_map(|n| r(n).map(|t| format!("{n} {t:.3}")))
            .collect();
        println!(
            "\nreference rows timed alone, before ours (median ms): {}",
            alone.join(", ")
        );
    }
    if let Some(b) = load.busy_cores(cores) {
        println!(
            "\nmachine load during our measurements: {b:.2} of {cores} cores busy (this process uses 1)"
        );
    }
    std::fs::remove_dir_all(&out_dir).ok();
    Ok(())
}

fn identity_live(
    o: &str,
    sor: &[usize],
    ror: &[usize],
    dbl: &[i64],
    fps: &[i64],
    theirs: (&[i64], &[i64], &[i64], &[i64]),
) {
    let to = |v: &[usize]| v.iter().map(|&i| i as i64).collect::<Vec<_>>();
    println!("  live Open3D, object {o}:");
    identical("SOR kept indices (8192 input)", &to(sor), theirs.0);
    identical("ROR kept indices (SOR output)", &to(ror), theirs.1);
    identical(
        "DBSCAN labels on the 8192 cloud (noise, blobs)",
        dbl,
        theirs.2,
    );
    identical("FPS 8192 -> 512 indices from 0", fps, theirs.3);
}

/// The Allegro hand (own model, collision shapes, 48 points a link) in a grasp beside
/// object A.
fn grasping_hand() -> Result<Vec<Point3>> {
    let (m, t) = models::allegro_right_tree()?;
    let mut hand = HandPointCloud::sample(&m, &t, GeometrySet::Collision, 48, 7, None)?;
    let mut poses = t.pose_buffer();
    let mut q = [0.6; 16];
    for i in [0, 4, 8] {
        q[i] = 0.0;
    }
    q[12] = 1.2;
    t.forward(&q, &mut poses)?;
    let place = Transform::from_xyz_rpy([0.5, 0.09, 0.06], [std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
    for p in &mut poses {
        *p = place.compose(p);
    }
    let pts = hand.update(&poses)?.to_vec();
    if pts.len() < 900 {
        bail!("hand cloud too small: {}", pts.len());
    }
    Ok(pts)
}

fn renderer_fps() -> Result<(f64, f64)> {
    let cam = CameraModel::new(CameraConfig {
        name: "bench".into(),
        intrinsics: Intrinsics {
            width_px: 640,
            height_px: 480,
            fx_px: 615.0,
            fy_px: 615.0,
            cx_px: 319.5,
            cy_px: 239.5,
            depth_scale_m_per_unit: 0.001,
            distortion: None,
        },
        extrinsics: Extrinsics::look_at([1.1, 0.0, 0.6], [0.5, 0.0, 0.05], [0.0, 0.0, 1.0])?,
    })?;
    let scene = vec![
        SceneObject::new(None, RenderShape::Plane { half: None }, Transform::IDENTITY),
        SceneObject::new(
            Some("box"),
            RenderShape::Box {
                half: [0.04, 0.025, 0.06],
            },
            Transform::from_xyz_rpy([0.5, 0.0, 0.06], [0.0, 0.0, 0.5]),
        ),
        SceneObject::new(
            Some("ball"),
            RenderShape::Sphere { radius: 0.04 },
            Transform::from_translation([0.55, 0.15, 0.04]),
        ),
        SceneObject::new(
            Some("can"),
            RenderShape::Cylinder {
                radius: 0.03,
                half_length: 0.06,
            },
            Transform::from_translation([0.45, -0.15, 0.06]),
        ),
    ];
    let mut out = Rendering::default();
    let clean = time(21, || render_into(&cam, &scene, &mut out));
    let noise = DepthNoise::default();
    let mut rng = Rng::seed_from_u64(1);
    let noisy = time(21, || {
        render_into(&cam, &scene, &mut out);
        noise.apply(&mut out, &mut rng);
        std::hint::black_box(out.to_view(&cam, 0).unwrap());
    });
    Ok((1e3 / clean.0, 1e3 / noisy.0))
}
