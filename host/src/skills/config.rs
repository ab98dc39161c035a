//! Segmentation parameters: the `[skills]` table of a cell TOML file. The contact map's
//! own parameters (γ, θ, normals, the per-object signal) are `[perception.contact]`.

use serde::{Deserialize, Serialize};

/// The most surface samples per hand link: about 210,000 points on the 21 links, against
/// the default's 1,000. With 10^12, `record` was still sampling after a minute, on its way
/// to terabytes of points.
pub const MAX_HAND_POINTS_PER_LINK: usize = 10_000;

/// Skill segmentation parameters (DESIGN.md step 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SkillsConfig {
    /// Per-object contact signal at or above which a frame counts as "in contact"
    /// (dimensionless, the CordViP contact value scale (0, 1]). Default 0.9: about 2 cm
    /// of aligned distance with θ = 10/m (method reference §2.1 and §2.5).
    pub contact_threshold: f64,
    /// A keyframe starts a run of at least this many consecutive in-contact frames.
    /// Default 5 (0.5 s at 10 Hz): "first sustained contact" (reference §2.5).
    pub contact_window_frames: usize,
    /// Frames before the keyframe kept at the start of each skill, so that the skill's
    /// first step is an approach pose the planner can align to. Default 10 (1 s at
    /// 10 Hz), the project's choice; clipped at the previous skill's keyframe.
    pub approach_frames: usize,
    /// Surface samples per hand link for the hand point cloud. Default 48: about 1,000
    /// points on the 21 links of the Allegro and LEAP models. At most
    /// [`MAX_HAND_POINTS_PER_LINK`].
    pub hand_points_per_link: usize,
    /// Seed of the hand cloud's surface sampling (reproducible segmentation). Default 0.
    pub hand_cloud_seed: u64,
}

impl Default for SkillsConfig {
    fn default() -> Self {
        Self {
            contact_threshold: 0.9,
            contact_window_frames: 5,
            approach_frames: 10,
            hand_points_per_link: 48,
            hand_cloud_seed: 0,
        }
    }
}

impl SkillsConfig {
    /// Checks every range; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let t = self.contact_threshold;
        if !(t.is_finite() && t > 0.0 && t <= 1.0) {
            return Err(format!(
                "skills.contact_threshold must be in (0, 1], got {t}"
            ));
        }
        if self.contact_window_frames == 0 {
            return Err("skills.contact_window_frames must be at least 1".into());
        }
        if !(1..=MAX_HAND_POINTS_PER_LINK).contains(&self.hand_points_per_link) {
            return Err(format!(
                "skills.hand_points_per_link must be in 1..={MAX_HAND_POINTS_PER_LINK}, got {}",
                self.hand_points_per_link
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_ranges_are_checked() {
        assert_eq!(SkillsConfig::default().validate(), Ok(()));
        for bad in [
            SkillsConfig {
                contact_threshold: 0.0,
                ..Default::default()
            },
            SkillsConfig {
                contact_threshold: 1.5,
                ..Default::default()
            },
            SkillsConfig {
                contact_window_frames: 0,
                ..Default::default()
            },
            SkillsConfig {
                hand_points_per_link: 0,
                ..Default::default()
            },
            SkillsConfig {
                hand_points_per_link: MAX_HAND_POINTS_PER_LINK + 1,
                ..Default::default()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
        let most = SkillsConfig {
            hand_points_per_link: MAX_HAND_POINTS_PER_LINK,
            ..Default::default()
        };
        assert_eq!(most.validate(), Ok(()));
    }
}
