//! The retrieval index of a skill library and its search.
//!
//! Built once per library: for every demonstration and object, the canonical cloud with its
//! exact nearest-neighbour grid, its cylindrical distance field (queried by `R_z(−θ)`) and
//! the bins of its points (to query the observed clouds' fields by `R_z(+θ)`). A search:
//!
//! 1. centres each observed cloud on its centroid and builds its grid and field;
//! 2. estimates the Chamfer distance of every (demonstration, hypothesis) from the fields;
//! 3. re-scores the best candidates with the exact Chamfer distance and returns the exact
//!    best, its yaws, and the margin to the best other demonstration.

use super::chamfer::{IndexedCloud, chamfer_exact};
use super::field::{Binning, CylField, Layout, PointBins};
use super::{
    DemoScore, ObservedCloud, Retrieval, RetrievalConfig, RetrievalError, YawMode, YawSet,
};
use crate::canonical::{HorizontalPca, Point3, horizontal_pca, wrap_angle};

/// One canonical cloud, prepared.
#[derive(Debug, Clone)]
struct Canonical {
    cloud: IndexedCloud,
    field: CylField,
    bins: PointBins,
    pca: HorizontalPca,
}

/// One observed cloud, prepared (centred on its centroid).
#[derive(Debug)]
pub(super) struct Observed {
    centroid: Point3,
    cloud: IndexedCloud,
    field: CylField,
    bins: PointBins,
    pca: HorizontalPca,
}

/// Hypotheses of one (demonstration, object) or (demonstration) in shared mode.
#[derive(Debug, Clone)]
pub(super) enum Hyps {
    /// θ_k = 2πk/K, all K.
    Grid,
    /// Explicit yaws (rad).
    List(Vec<f64>),
}

/// The prepared library.
#[derive(Debug, Clone)]
pub struct RetrievalIndex {
    objects: Vec<String>,
    config: RetrievalConfig,
    binning: Binning,
    /// `[demonstration][object]`.
    demos: Vec<Vec<Canonical>>,
}

/// A cloud retrieval can take: non-empty, finite, and within `limit_m` of its centroid.
fn check_cloud(
    points: &[Point3],
    limit_m: f64,
    what: impl Fn() -> String,
) -> Result<(), RetrievalError> {
    if points.is_empty() {
        return Err(RetrievalError::EmptyCloud { what: what() });
    }
    if let Some(index) = points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(RetrievalError::NonFinite {
            what: what(),
            index,
        });
    }
    // Scaled before summing, so that no finite cloud overflows the centroid.
    let n = points.len() as f64;
    let c = points.iter().fold([0.0; 3], |c, p| {
        [c[0] + p[0] / n, c[1] + p[1] / n, c[2] + p[2] / n]
    });
    // `hypot` does not overflow where the squares would.
    let (index, distance_m) = points
        .iter()
        .map(|p| (p[0] - c[0]).hypot(p[1] - c[1]).hypot(p[2] - c[2]))
        .enumerate()
        .fold(
            (0, 0.0),
            |best, (i, d)| if d > best.1 { (i, d) } else { best },
        );
    // The points are finite, so every distance is a number (infinite at most).
    if distance_m > limit_m {
        return Err(RetrievalError::CloudTooLarge {
            what: what(),
            index,
            distance_m,
            limit_m,
        });
    }
    Ok(())
}

impl RetrievalIndex {
    /// Prepares `demos[d][o]`, the canonical cloud of object `objects[o]` in demonstration
    /// `d` (metres, canonical frame).
    pub fn new(
        objects: Vec<String>,
        demos: Vec<Vec<Vec<Point3>>>,
        config: &RetrievalConfig,
    ) -> Result<Self, RetrievalError> {
        config.validate().map_err(RetrievalError::Config)?;
        if objects.is_empty() {
            return Err(RetrievalError::NoObjects);
        }
        if demos.is_empty() {
            return Err(RetrievalError::NoDemonstrations);
        }
        let binning = Binning::new(
            config.yaw_hypotheses,
            config.field_cell_m,
            config.field_cap_m,
        );
        let mut prepared = Vec::with_capacity(demos.len());
        for (d, clouds) in demos.into_iter().enumerate() {
            if clouds.len() != objects.len() {
                return Err(RetrievalError::ObjectCount {
                    demo: d,
                    expected: objects.len(),
                    got: clouds.len(),
                });
            }
            let mut row = Vec::with_capacity(clouds.len());
            for (o, points) in clouds.into_iter().enumerate() {
                let what = || {
                    format!(
                        "canonical cloud of object {:?} in demonstration {d}",
                        objects[o]
                    )
                };
                check_cloud(&points, config.max_cloud_radius_m, what)?;
                let pca = horizontal_pca(&points).map_err(|error| RetrievalError::Cloud {
                    what: what(),
                    error,
                })?;
                row.push(Canonical {
                    field: CylField::build(&points, &binning, Layout::QueryRotatedByMinusTheta),
                    bins: binning.bin_points(&points),
                    cloud: IndexedCloud::new(points),
                    pca,
                });
            }
            prepared.push(row);
        }
        Ok(Self {
            objects,
            config: config.clone(),
            binning,
            demos: prepared,
        })
    }

    /// Prepares a skill library's canonical clouds.
    pub fn from_library(
        library: &crate::skills::Library,
        config: &RetrievalConfig,
    ) -> Result<Self, RetrievalError> {
        Self::new(library.objects.clone(), library.canonical_clouds(), config)
    }

    /// Object labels, in the library's order.
    pub fn objects(&self) -> &[String] {
        &self.objects
    }

    /// Number of demonstrations.
    pub fn demonstrations(&self) -> usize {
        self.demos.len()
    }

    /// Memory held by the distance fields (bytes).
    pub fn field_bytes(&self) -> usize {
        self.demos
            .iter()
            .flatten()
            .map(|c| c.field.size_bytes())
            .sum()
    }

    /// The grid hypotheses θ_k (rad).
    fn grid_yaw(&self, k: usize) -> f64 {
        std::f64::consts::TAU * k as f64 / self.binning.yaws as f64
    }

    fn prepare(&self, observed: &[ObservedCloud<'_>]) -> Result<Vec<Observed>, RetrievalError> {
        for o in observed {
            if !self.objects.iter().any(|l| l == o.label) {
                return Err(RetrievalError::UnknownObject {
                    label: o.label.to_string(),
                    known: self.objects.clone(),
                });
            }
        }
        let mut out = Vec::with_capacity(self.objects.len());
        for label in &self.objects {
            let mut matching = observed.iter().filter(|o| o.label == label);
            let Some(obs) = matching.next() else {
                return Err(RetrievalError::MissingObject {
                    label: label.clone(),
                });
            };
            if matching.next().is_some() {
                return Err(RetrievalError::DuplicateObject {
                    label: label.clone(),
                });
            }
            let what = || format!("observed cloud of object {label:?}");
            check_cloud(obs.points, self.config.max_cloud_radius_m, what)?;
            let pca = horizontal_pca(obs.points).map_err(|error| RetrievalError::Cloud {
                what: what(),
                error,
            })?;
            let c = pca.centroid;
            let centred: Vec<Point3> = obs
                .points
                .iter()
                .map(|p| [p[0] - c[0], p[1] - c[1], p[2] - c[2]])
                .collect();
            out.push(Observed {
                centroid: c,
                field: CylField::build(&centred, &self.binning, Layout::QueryRotatedByPlusTheta),
                bins: self.binning.bin_points(&centred),
                cloud: IndexedCloud::new(centred),
                pca,
            });
        }
        Ok(out)
    }

    /// Hypotheses of object `o` of demonstration `d` for a yaw set.
    fn hyps(&self, set: YawSet, obs: &Observed, d: usize, o: usize) -> Hyps {
        match set {
            YawSet::Grid => Hyps::Grid,
            YawSet::Fixed { yaw_rad } => Hyps::List(vec![yaw_rad]),
            YawSet::Pca => {
                let canon = &self.demos[d][o].pca;
                let theta = wrap_angle(obs.pca.yaw_rad - canon.yaw_rad);
                // A sign that the skewness rule did not fix is ambiguous by π, and a fixed
                // one is trusted only when configured (see `trust_pca_sign`).
                if self.config.trust_pca_sign && obs.pca.sign_from_skew && canon.sign_from_skew {
                    Hyps::List(vec![theta])
                } else {
                    Hyps::List(vec![theta, wrap_angle(theta + std::f64::consts::PI)])
                }
            }
        }
    }

    /// Estimated Chamfer distances (m²) of object `o` in demonstration `d` under `hyps`.
    fn estimate(&self, obs: &Observed, d: usize, o: usize, hyps: &Hyps) -> Vec<f64> {
        let canon = &self.demos[d][o];
        let n_obs = obs.cloud.points.len() as f64;
        let n_can = canon.cloud.points.len() as f64;
        match hyps {
            Hyps::Grid => {
                let k = self.binning.yaws;
                let mut one = vec![0u64; k];
                let mut two = vec![0u64; k];
                canon
                    .field
                    .accumulate_grid(&obs.bins, &self.binning, &mut one);
                obs.field
                    .accumulate_grid(&canon.bins, &self.binning, &mut two);
                one.iter()
                    .zip(&two)
                    .map(|(a, b)| canon.field.to_m2(*a) / n_obs + obs.field.to_m2(*b) / n_can)
                    .collect()
            }
            Hyps::List(yaws) => yaws
                .iter()
                .map(|&y| {
                    let m = self.binning.bins();
                    let shift = ((y / self.binning.bin_rad()).round() as i64).rem_euclid(m as i64);
                    let shift = shift as usize;
                    let a = canon.field.sum_shifted(&obs.bins, &self.binning, shift);
                    let b = obs.field.sum_shifted(&canon.bins, &self.binning, shift);
                    canon.field.to_m2(a) / n_obs + obs.field.to_m2(b) / n_can
                })
                .collect(),
        }
    }

    fn yaw_of(&self, hyps: &Hyps, i: usize) -> f64 {
        match hyps {
            Hyps::Grid => self.grid_yaw(i),
            Hyps::List(v) => v.get(i).copied().unwrap_or(0.0),
        }
    }

    fn exact(&self, obs: &[Observed], d: usize, o: usize, yaw: f64, give_up: f64) -> f64 {
        chamfer_exact(&obs[o].cloud, &self.demos[d][o].cloud, yaw, give_up)
    }

    /// Retrieves the best demonstration for the observed clouds (one per library object,
    /// any order, base frame or any frame: each is centred on its own centroid).
    pub fn retrieve(
        &self,
        observed: &[ObservedCloud<'_>],
        mode: &YawMode,
    ) -> Result<Retrieval, RetrievalError> {
        self.search(observed, mode, false)
    }

    /// As [`Self::retrieve`], but every hypothesis of every demonstration is scored with the
    /// exact Chamfer distance (slow; the reference the fast search is tested against).
    pub fn retrieve_exhaustive(
        &self,
        observed: &[ObservedCloud<'_>],
        mode: &YawMode,
    ) -> Result<Retrieval, RetrievalError> {
        self.search(observed, mode, true)
    }

    fn search(
        &self,
        observed: &[ObservedCloud<'_>],
        mode: &YawMode,
        exhaustive: bool,
    ) -> Result<Retrieval, RetrievalError> {
        let started = std::time::Instant::now();
        let obs = self.prepare(observed)?;
        let prepare_s = started.elapsed().as_secs_f64();
        let n_obj = self.objects.len();
        let threshold = self.config.yaw_observable_anisotropy;
        let auto = |o: &Observed| {
            if o.pca.anisotropy >= threshold {
                YawSet::Pca
            } else {
                YawSet::Grid
            }
        };
        let shared = match mode {
            YawMode::Shared(set) => Some(*set),
            YawMode::PerObject(sets) if sets.len() != n_obj => {
                return Err(RetrievalError::YawSetCount {
                    expected: n_obj,
                    got: sets.len(),
                });
            }
            _ => None,
        };
        let sets: Vec<YawSet> = match mode {
            YawMode::Auto => obs.iter().map(auto).collect(),
            YawMode::PerObject(sets) => sets.clone(),
            YawMode::Shared(set) => vec![*set; n_obj],
        };
        let search = super::search::Search {
            index: self,
            obs: &obs,
            rerank: self.config.rerank_candidates,
            tolerance: self.config.rerank_tolerance,
            exhaustive,
        };
        let mut result = match shared {
            Some(set) => {
                // The most anisotropic observed object decides PCA hypotheses for all.
                let reference = (0..n_obj)
                    .max_by(|&a, &b| obs[a].pca.anisotropy.total_cmp(&obs[b].pca.anisotropy))
                    .unwrap_or(0);
                search.shared(|d| self.hyps(set, &obs[reference], d, reference))
            }
            None => search.per_object(|d, o| self.hyps(sets[o], &obs[o], d, o)),
        };
        result.centroids = obs.iter().map(|o| o.centroid).collect();
        result.observed_anisotropy = obs.iter().map(|o| o.pca.anisotropy).collect();
        result.timing.prepare_s = prepare_s;
        Ok(result)
    }

    pub(super) fn estimate_for(&self, obs: &[Observed], d: usize, o: usize, h: &Hyps) -> Vec<f64> {
        self.estimate(&obs[o], d, o, h)
    }

    /// Exact Chamfer distance, or a value `>= give_up` once it is known to be at least that.
    pub(super) fn exact_for(
        &self,
        obs: &[Observed],
        d: usize,
        o: usize,
        yaw: f64,
        give_up: f64,
    ) -> f64 {
        self.exact(obs, d, o, yaw, give_up)
    }

    pub(super) fn yaw_for(&self, h: &Hyps, i: usize) -> f64 {
        self.yaw_of(h, i)
    }

    pub(super) fn hyp_count(&self, h: &Hyps) -> usize {
        match h {
            Hyps::Grid => self.binning.yaws,
            Hyps::List(v) => v.len(),
        }
    }
}

/// A demonstration's best score, for the result table.
pub(super) fn demo_score(score_m2: f64, exact: bool, object_yaw_rad: Vec<f64>) -> DemoScore {
    DemoScore {
        score_m2,
        exact,
        object_yaw_rad: object_yaw_rad.into_iter().map(wrap_angle).collect(),
    }
}
