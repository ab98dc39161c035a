//! The skill library: every demonstration of one task, each with its per-object canonical
//! clouds and its skills (DESIGN.md step 2), as used by retrieval and execution.
//!
//! Frames and units: a demonstration's object `k` has the canonical frame of its keyframe
//! cloud ([`crate::canonical`]): origin at the centroid `c`, x axis at the PCA yaw `ψ`,
//! `p_canon = R_z(−ψ)(p − c)`. A skill's TCP poses are in the canonical frame of the
//! skill's object (position in metres, orientation a unit quaternion (w, x, y, z)); its
//! hand joint targets (rad, hardware order) are frame-independent. Steps are at the
//! library's control rate (10 Hz by default), time in seconds from the keyframe (negative
//! during the approach). To execute a step in the world: `p = c' + R_z(ψ')·p_canon`,
//! `q = q_z(ψ')·q_canon` with the live object frame (c', ψ') ([`ObjectFrame::to_world`]).

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use crate::canonical::{ObjectFrame, Point3, Quat, horizontal_pca};
use crate::kinematics::Transform;

/// Hand joints (Allegro and LEAP both have 16).
pub const HAND_JOINTS: usize = 16;

/// A rigid pose: position (m) and orientation (unit quaternion w, x, y, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position (m).
    pub position_m: Point3,
    /// Orientation (w, x, y, z).
    pub orientation_wxyz: Quat,
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Self = Self {
        position_m: [0.0; 3],
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
    };

    /// A pose on the table: at `xy_m` (z = 0), turned by `yaw_rad` about z.
    pub fn from_yaw(xy_m: [f64; 2], yaw_rad: f64) -> Self {
        Self {
            position_m: [xy_m[0], xy_m[1], 0.0],
            orientation_wxyz: crate::canonical::quat_z(yaw_rad),
        }
    }

    /// The pose in `frame`'s canonical coordinates.
    pub fn to_canonical(&self, frame: &ObjectFrame) -> Self {
        Self {
            position_m: frame.to_canonical(&self.position_m),
            orientation_wxyz: frame.orientation_to_canonical(&self.orientation_wxyz),
        }
    }

    /// The rigid transform of the pose (child to parent).
    pub fn transform(&self) -> Transform {
        let [w, x, y, z] = self.orientation_wxyz;
        let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        let [px, py, pz] = self.position_m;
        Transform::from_isometry(&Isometry3::from_parts(Translation3::new(px, py, pz), q))
    }

    /// The pose of a rigid transform.
    pub fn from_transform(t: &Transform) -> Self {
        let iso = t.to_isometry();
        let q = iso.rotation.quaternion();
        Self {
            position_m: t.translation,
            orientation_wxyz: [q.w, q.i, q.j, q.k],
        }
    }

    /// A canonical pose of `frame` in the world.
    pub fn to_world(&self, frame: &ObjectFrame) -> Self {
        Self {
            position_m: frame.to_world(&self.position_m),
            orientation_wxyz: frame.orientation_to_world(&self.orientation_wxyz),
        }
    }
}

/// One 10 Hz step of a skill.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillStep {
    /// Time from the keyframe (s).
    pub time_s: f64,
    /// TCP target in the canonical frame of the skill's object.
    pub tcp: Pose,
    /// Hand joint targets (rad, hardware order).
    pub hand_targets_rad: [f64; HAND_JOINTS],
}

/// The segment of a demonstration that manipulates one object.
#[derive(Debug, Clone, PartialEq)]
pub struct Skill {
    /// Label of the object (its canonical frame is the skill's frame).
    pub object: String,
    /// First recording frame of the segment (the approach starts here).
    pub start_frame: usize,
    /// The keyframe: first frame of the first sustained contact with the object.
    pub keyframe: usize,
    /// One past the last recording frame of the segment.
    pub end_frame: usize,
    /// The steps, one per frame of the segment.
    pub steps: Vec<SkillStep>,
}

/// One object of a demonstration in its canonical frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CanonicalObject {
    /// Object label.
    pub label: String,
    /// The canonical frame in the recording's base frame (centroid m, yaw rad).
    pub frame: ObjectFrame,
    /// The keyframe cloud in the canonical frame (m).
    pub points: Vec<Point3>,
    /// Footprint anisotropy of the cloud, (λ1 − λ2)/(λ1 + λ2) in [0, 1].
    pub anisotropy: f64,
    /// Whether the yaw counts as observable (anisotropy >= the configured threshold).
    pub yaw_observable: bool,
    /// Whether the PCA axis sign came from the skewness rule (else the fallback).
    pub sign_from_skew: bool,
    /// Recording frame of the cloud (the object's keyframe), if from a recording.
    pub keyframe: Option<usize>,
}

/// One demonstration.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    /// Name (the recording's file stem, or `demo-<i>`).
    pub name: String,
    /// Where it came from (a recording path, or `from-clouds`).
    pub source: String,
    /// The task's objects, in the library's object order.
    pub objects: Vec<CanonicalObject>,
    /// One skill per object in the instruction's order (empty for a library built from
    /// clouds only).
    pub skills: Vec<Skill>,
}

/// A skill library: all demonstrations of one task.
#[derive(Debug, Clone, PartialEq)]
pub struct Library {
    /// Task name.
    pub task: String,
    /// The task instruction (free text).
    pub instruction: String,
    /// Object labels in the instruction's (subtask) order.
    pub objects: Vec<String>,
    /// Hand type of the demonstrations (`allegro`, `leap`), if known.
    pub hand: Option<String>,
    /// Rate of the skill steps (Hz).
    pub control_rate_hz: f64,
    /// The demonstrations.
    pub demonstrations: Vec<Demonstration>,
}

/// A library that breaks its own rules.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LibraryError {
    /// No objects.
    #[error("the library of task {task:?} has no objects")]
    NoObjects {
        /// Task.
        task: String,
    },
    /// Two objects share a label.
    #[error("object label {label:?} appears twice")]
    DuplicateObject {
        /// The label.
        label: String,
    },
    /// A demonstration's objects are not the library's.
    #[error("demonstration {demo:?}: objects {got:?}, the library has {expected:?}")]
    ObjectMismatch {
        /// Demonstration name.
        demo: String,
        /// Library objects.
        expected: Vec<String>,
        /// Demonstration objects.
        got: Vec<String>,
    },
    /// A cloud, pose or joint value is empty, NaN or infinite.
    #[error("demonstration {demo:?}: {what}")]
    BadValue {
        /// Demonstration name.
        demo: String,
        /// What is wrong.
        what: String,
    },
    /// No demonstrations.
    #[error("the library of task {task:?} has no demonstrations")]
    NoDemonstrations {
        /// Task.
        task: String,
    },
    /// The step rate is not a positive rate the controller can run.
    #[error("control rate {rate_hz} Hz: must be finite, > 0 and at most {MAX_CONTROL_RATE_HZ} Hz")]
    BadControlRate {
        /// The rate (Hz).
        rate_hz: f64,
    },
    /// A hand type the project does not drive.
    #[error("hand {hand:?}: not a known hand (allegro or leap)")]
    UnknownHand {
        /// The hand type.
        hand: String,
    },
    /// Skills not in the objects' order.
    #[error("demonstration {demo:?}: skills {got:?} are not the objects {expected:?} in order")]
    SkillOrder {
        /// Demonstration name.
        demo: String,
        /// Library objects.
        expected: Vec<String>,
        /// Skill objects.
        got: Vec<String>,
    },
}

/// Largest step rate a library may declare (Hz): the controller's setpoint link runs at
/// the cell's rate, 10 Hz by default.
pub const MAX_CONTROL_RATE_HZ: f64 = 1000.0;
/// Hand types a library may name.
pub const KNOWN_HANDS: [&str; 2] = ["allegro", "leap"];
/// How far a step's quaternion may be from unit length.
const UNIT_QUATERNION_TOLERANCE: f64 = 1e-6;

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl CanonicalObject {
    /// A canonical cloud as given (frame: identity), with its PCA observability.
    pub fn from_canonical_points(
        label: &str,
        points: Vec<Point3>,
        observable_anisotropy: f64,
    ) -> Result<Self, crate::canonical::CanonicalError> {
        let pca = horizontal_pca(&points)?;
        Ok(Self {
            label: label.to_string(),
            frame: ObjectFrame {
                centroid: [0.0; 3],
                yaw_rad: 0.0,
            },
            points,
            anisotropy: pca.anisotropy,
            yaw_observable: pca.anisotropy >= observable_anisotropy,
            sign_from_skew: pca.sign_from_skew,
            keyframe: None,
        })
    }
}

impl Library {
    /// Checks the invariants every reader may rely on (see [`LibraryError`]).
    pub fn validate(&self) -> Result<(), LibraryError> {
        if self.objects.is_empty() {
            return Err(LibraryError::NoObjects {
                task: self.task.clone(),
            });
        }
        for (i, l) in self.objects.iter().enumerate() {
            if self.objects[..i].contains(l) {
                return Err(LibraryError::DuplicateObject { label: l.clone() });
            }
        }
        if self.demonstrations.is_empty() {
            return Err(LibraryError::NoDemonstrations {
                task: self.task.clone(),
            });
        }
        let rate_hz = self.control_rate_hz;
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= MAX_CONTROL_RATE_HZ) {
            return Err(LibraryError::BadControlRate { rate_hz });
        }
        if let Some(hand) = self
            .hand
            .as_ref()
            .filter(|h| !KNOWN_HANDS.contains(&h.as_str()))
        {
            return Err(LibraryError::UnknownHand { hand: hand.clone() });
        }
        for demo in &self.demonstrations {
            let bad = |what: String| LibraryError::BadValue {
                demo: demo.name.clone(),
                what,
            };
            let labels: Vec<String> = demo.objects.iter().map(|o| o.label.clone()).collect();
            if labels != self.objects {
                return Err(LibraryError::ObjectMismatch {
                    demo: demo.name.clone(),
                    expected: self.objects.clone(),
                    got: labels,
                });
            }
            for o in &demo.objects {
                if o.points.is_empty() {
                    return Err(bad(format!("the cloud of {:?} is empty", o.label)));
                }
                if !o.points.iter().all(|p| finite(p))
                    || !finite(&o.frame.centroid)
                    || !o.frame.yaw_rad.is_finite()
                    || !o.anisotropy.is_finite()
                {
                    return Err(bad(format!("the cloud of {:?} is not finite", o.label)));
                }
            }
            let order: Vec<String> = demo.skills.iter().map(|s| s.object.clone()).collect();
            if !demo.skills.is_empty() && order != self.objects {
                return Err(LibraryError::SkillOrder {
                    demo: demo.name.clone(),
                    expected: self.objects.clone(),
                    got: order,
                });
            }
            for s in &demo.skills {
                let ok = s.start_frame <= s.keyframe
                    && s.keyframe < s.end_frame
                    && s.steps.len() == s.end_frame - s.start_frame;
                if !ok {
                    return Err(bad(format!(
                        "skill of {:?}: frames {}..{} with keyframe {} and {} steps",
                        s.object,
                        s.start_frame,
                        s.end_frame,
                        s.keyframe,
                        s.steps.len()
                    )));
                }
                for (i, st) in s.steps.iter().enumerate() {
                    if !(st.time_s.is_finite()
                        && finite(&st.tcp.position_m)
                        && finite(&st.tcp.orientation_wxyz)
                        && finite(&st.hand_targets_rad))
                    {
                        return Err(bad(format!(
                            "skill of {:?} has a non-finite step",
                            s.object
                        )));
                    }
                    let norm = st
                        .tcp
                        .orientation_wxyz
                        .iter()
                        .map(|v| v * v)
                        .sum::<f64>()
                        .sqrt();
                    if (norm - 1.0).abs() > UNIT_QUATERNION_TOLERANCE {
                        return Err(bad(format!(
                            "skill of {:?}, step {i}: the TCP quaternion has norm {norm}, not 1",
                            s.object
                        )));
                    }
                    if i > 0 && st.time_s < s.steps[i - 1].time_s {
                        return Err(bad(format!(
                            "skill of {:?}, step {i}: time {} s is before the step before it ({} s)",
                            s.object,
                            st.time_s,
                            s.steps[i - 1].time_s
                        )));
                    }
                }
            }
        }
        Ok(())
    }

    /// `clouds[o][d]`: the canonical cloud of object `objects[o]` in demonstration `d`.
    /// Demonstrations get no skills (for retrieval tests, benchmarks and users who
    /// canonicalise elsewhere).
    pub fn from_canonical_clouds(
        task: &str,
        objects: Vec<String>,
        clouds: Vec<Vec<Vec<Point3>>>,
        observable_anisotropy: f64,
    ) -> Result<Self, LibraryError> {
        let n_demo = clouds.first().map_or(0, Vec::len);
        let mut demonstrations = Vec::with_capacity(n_demo);
        for d in 0..n_demo {
            let name = format!("demo-{d}");
            let mut objs = Vec::with_capacity(objects.len());
            for (o, label) in objects.iter().enumerate() {
                let Some(points) = clouds.get(o).and_then(|c| c.get(d)) else {
                    return Err(LibraryError::BadValue {
                        demo: name,
                        what: format!("no cloud of {label:?}"),
                    });
                };
                let obj = CanonicalObject::from_canonical_points(
                    label,
                    points.clone(),
                    observable_anisotropy,
                )
                .map_err(|e| LibraryError::BadValue {
                    demo: name.clone(),
                    what: format!("cloud of {label:?}: {e}"),
                })?;
                objs.push(obj);
            }
            demonstrations.push(Demonstration {
                name,
                source: "from-clouds".into(),
                objects: objs,
                skills: Vec::new(),
            });
        }
        if let Some((o, c)) = clouds.iter().enumerate().find(|(_, c)| c.len() != n_demo) {
            return Err(LibraryError::BadValue {
                demo: format!("demo-{}", c.len().min(n_demo)),
                what: format!(
                    "object {:?} has {} clouds, the first object has {n_demo}",
                    objects.get(o).cloned().unwrap_or_default(),
                    c.len()
                ),
            });
        }
        let lib = Self {
            task: task.to_string(),
            instruction: String::new(),
            objects,
            hand: None,
            control_rate_hz: 10.0,
            demonstrations,
        };
        lib.validate()?;
        Ok(lib)
    }

    /// The canonical clouds as `[demonstration][object]`, for [`crate::retrieval`].
    pub fn canonical_clouds(&self) -> Vec<Vec<Vec<Point3>>> {
        self.demonstrations
            .iter()
            .map(|d| d.objects.iter().map(|o| o.points.clone()).collect())
            .collect()
    }
}
