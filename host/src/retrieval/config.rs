//! Retrieval parameters: the `[retrieval]` table of a cell TOML file.

use serde::{Deserialize, Serialize};

/// Retrieval parameters (DESIGN.md step 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RetrievalConfig {
    /// Size of the discrete yaw set Θ = {2πk/N} searched for an object whose yaw is
    /// unobservable. Default 72 (5° steps): the reference workload of
    /// `shared/anchors/perception_anchor.py`; finer than the PCA yaw noise of a 512-point cloud.
    pub yaw_hypotheses: usize,
    /// Anisotropy `(λ1 − λ2)/(λ1 + λ2)` of a cloud's horizontal footprint from which its PCA
    /// yaw counts as observable: one hypothesis at the PCA yaw instead of the search over Θ,
    /// and the flag stored with each keyframe cloud in the library. Default 0.30, the
    /// "on" level of the estimator's hysteresis (method reference §2.5).
    pub yaw_observable_anisotropy: f64,
    /// Most candidates (demonstration, yaw) of the distance-field estimate re-scored with
    /// the exact Chamfer distance. Default 16: on the anchor workload the exact best is the
    /// estimate's first, and the estimate's spread among the best 50 candidates is ~1 %.
    pub rerank_candidates: usize,
    /// A candidate is re-scored while its estimate is at most this fraction above the best
    /// exact score so far. Default 0.15: estimates of close matches run 1-4 % above their
    /// exact scores, so a better candidate is not missed by a margin of several spreads.
    pub rerank_tolerance: f64,
    /// Radius and height bin of the distance fields (m). Default 0.004: a tenth of a
    /// typical object size, about half the point spacing of a 512-point object cloud.
    pub field_cell_m: f64,
    /// Distance cap of the fields (m): farther points count this distance. Default 0.015:
    /// beyond it a candidate is poor whatever the exact value; a larger cap costs time.
    pub field_cap_m: f64,
    /// Largest distance of a cloud's point from the cloud's centroid (m). Retrieval
    /// compares object-sized clouds; a stray far point (a cloud that was not denoised)
    /// would size the distance fields by its distance. Default 1.0.
    pub max_cloud_radius_m: f64,
    /// Trust the skewness sign rule of the PCA axis: for an observable object whose two
    /// clouds both had their sign fixed by it, try only the PCA yaw difference. Default
    /// false: both θ and θ + π are tried and the Chamfer distance decides. A camera sees
    /// one side of an object, and the side it sees moves the footprint's skewness (a tall
    /// face seen edge-on is a spike at one end), so the rule can pick opposite signs for
    /// the same object seen from two placements; one extra hypothesis per demonstration
    /// costs microseconds, a flipped grasp costs the task.
    pub trust_pca_sign: bool,
}

impl Default for RetrievalConfig {
    fn default() -> Self {
        Self {
            yaw_hypotheses: 72,
            yaw_observable_anisotropy: 0.30,
            rerank_candidates: 16,
            rerank_tolerance: 0.15,
            field_cell_m: 0.004,
            field_cap_m: 0.015,
            max_cloud_radius_m: 1.0,
            trust_pca_sign: false,
        }
    }
}

impl RetrievalConfig {
    /// Checks every range; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        if !(1..=3600).contains(&self.yaw_hypotheses) {
            return Err(format!(
                "retrieval.yaw_hypotheses must be in 1..=3600, got {}",
                self.yaw_hypotheses
            ));
        }
        let a = self.yaw_observable_anisotropy;
        if !(a.is_finite() && (0.0..=1.0).contains(&a)) {
            return Err(format!(
                "retrieval.yaw_observable_anisotropy must be in [0, 1], got {a}"
            ));
        }
        if self.rerank_candidates == 0 {
            return Err("retrieval.rerank_candidates must be at least 1".into());
        }
        let t = self.rerank_tolerance;
        if !(t.is_finite() && (0.0..=10.0).contains(&t)) {
            return Err(format!(
                "retrieval.rerank_tolerance must be in [0, 10], got {t}"
            ));
        }
        for (name, v, lo, hi) in [
            ("field_cell_m", self.field_cell_m, 1e-4, 0.1),
            ("field_cap_m", self.field_cap_m, 1e-4, 0.5),
            ("max_cloud_radius_m", self.max_cloud_radius_m, 0.01, 10.0),
        ] {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(format!(
                    "retrieval.{name} must be in [{lo}, {hi}] m, got {v}"
                ));
            }
        }
        // The largest field a cloud within the radius can need (radius bins out to the
        // radius plus the cap, height bins over twice that, every angular bin), so that
        // no accepted cloud allocates more than MAX_FIELD_CELLS values.
        let (r, cap, cell) = (self.max_cloud_radius_m, self.field_cap_m, self.field_cell_m);
        let bins = super::field::Binning::new(self.yaw_hypotheses, cell, cap).bins();
        let cells = ((r + cap) / cell + 1.0) * (2.0 * (r + cap) / cell + 1.0) * bins as f64;
        if cells > MAX_FIELD_CELLS {
            return Err(format!(
                "retrieval.field_cell_m = {cell} m, max_cloud_radius_m = {r} m and \
                 {} yaw hypotheses need distance fields of up to {cells:.3e} cells, more \
                 than {MAX_FIELD_CELLS:e}: coarser cells, a smaller radius or fewer yaws",
                self.yaw_hypotheses
            ));
        }
        Ok(())
    }
}

/// Most values of one distance field the configuration may call for (8 bytes each while
/// it is built: 2 GiB).
const MAX_FIELD_CELLS: f64 = (1u64 << 28) as f64;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_ranges_are_checked() {
        assert_eq!(RetrievalConfig::default().validate(), Ok(()));
        let bad = [
            RetrievalConfig {
                yaw_hypotheses: 0,
                ..Default::default()
            },
            RetrievalConfig {
                yaw_observable_anisotropy: f64::NAN,
                ..Default::default()
            },
            RetrievalConfig {
                rerank_candidates: 0,
                ..Default::default()
            },
            RetrievalConfig {
                rerank_tolerance: -1.0,
                ..Default::default()
            },
            RetrievalConfig {
                field_cell_m: 0.0,
                ..Default::default()
            },
            RetrievalConfig {
                field_cap_m: 2.0,
                ..Default::default()
            },
            RetrievalConfig {
                max_cloud_radius_m: 0.0,
                ..Default::default()
            },
            // Each in range, but fields of 1.4e10 cells together.
            RetrievalConfig {
                field_cell_m: 1e-4,
                ..Default::default()
            },
        ];
        for b in bad {
            assert!(b.validate().is_err(), "{b:?}");
        }
        // The finest yaw set at the default radius and cells is refused by its size, and
        // accepted for objects within 30 cm.
        let fine = RetrievalConfig {
            yaw_hypotheses: 3600,
            ..Default::default()
        };
        assert!(fine.validate().unwrap_err().contains("cells"));
        let small = RetrievalConfig {
            max_cloud_radius_m: 0.3,
            ..fine
        };
        assert_eq!(small.validate(), Ok(()));
    }
}
