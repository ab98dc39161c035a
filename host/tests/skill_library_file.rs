//! The skill library file: exact round trips of arbitrary libraries, and every kind of
//! damage (truncation, flipped bits, another version, garbage) is a typed error.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use dexmulti::canonical::ObjectFrame;
use dexmulti::skills::file::{FORMAT_VERSION, FormatError, MAGIC, decode, encode};
use dexmulti::skills::{
    CanonicalObject, Demonstration, Library, LibraryError, Pose, Skill, SkillStep, read_library,
    write_library,
};
use proptest::prelude::*;

fn finite() -> impl Strategy<Value = f64> {
    -10.0f64..10.0
}

fn object(label: String) -> impl Strategy<Value = CanonicalObject> {
    (
        proptest::collection::vec([finite(), finite(), finite()], 1..20),
        [finite(), finite(), finite()],
        -3.0f64..3.0,
        0.0f64..1.0,
        any::<bool>(),
        proptest::option::of(0usize..1000),
    )
        .prop_map(
            move |(points, centroid, yaw_rad, anisotropy, skew, keyframe)| CanonicalObject {
                label: label.clone(),
                frame: ObjectFrame { centroid, yaw_rad },
                points,
                anisotropy,
                yaw_observable: anisotropy >= 0.3,
                sign_from_skew: skew,
                keyframe,
            },
        )
}

fn step() -> impl Strategy<Value = SkillStep> {
    (
        finite(),
        [finite(), finite(), finite()],
        (0.5f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
        proptest::collection::vec(finite(), 16),
    )
        .prop_map(|(time_s, position_m, (w, x, y, z), hand)| SkillStep {
            time_s,
            tcp: Pose {
                position_m,
                // A unit quaternion, as every library's (w >= 0.5 keeps the norm away from 0).
                orientation_wxyz: {
                    let n = (w * w + x * x + y * y + z * z).sqrt();
                    [w / n, x / n, y / n, z / n]
                },
            },
            hand_targets_rad: hand.try_into().unwrap(),
        })
}

fn skill(label: String) -> impl Strategy<Value = Skill> {
    (
        0usize..50,
        0usize..5,
        proptest::collection::vec(step(), 1..6),
    )
        .prop_map(move |(start, offset, mut steps)| {
            // Steps in time order, as every library's.
            steps.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
            let keyframe = start + offset.min(steps.len() - 1);
            Skill {
                object: label.clone(),
                start_frame: start,
                keyframe,
                end_frame: start + steps.len(),
                steps,
            }
        })
}

fn demonstration(i: usize) -> impl Strategy<Value = Demonstration> {
    (
        object("mug".into()),
        object("box".into()),
        any::<bool>(),
        skill("mug".into()),
        skill("box".into()),
    )
        .prop_map(move |(a, b, with_skills, s, t)| Demonstration {
            name: format!("demo{i} ✓"),
            source: format!("/data/demo {i}.mcap"),
            objects: vec![a, b],
            skills: if with_skills { vec![s, t] } else { Vec::new() },
        })
}

fn library() -> impl Strategy<Value = Library> {
    (
        proptest::collection::vec(0usize..1, 1..4),
        ".{0,20}",
        proptest::option::of(prop_oneof![
            Just("allegro".to_string()),
            Just("leap".to_string())
        ]),
        1.0f64..100.0,
    )
        .prop_flat_map(|(n, instruction, hand, rate)| {
            let demos: Vec<_> = (0..n.len()).map(demonstration).collect();
            (demos, Just(instruction), Just(hand), Just(rate))
        })
        .prop_map(
            |(demonstrations, instruction, hand, control_rate_hz)| Library {
                task: "grasp-open".into(),
                instruction,
                objects: vec!["mug".into(), "box".into()],
                hand,
                control_rate_hz,
                demonstrations,
            },
        )
}

/// The steps of the first skill with at least `n` steps.
fn with_steps(lib: &mut Library, n: usize) -> Option<&mut Vec<SkillStep>> {
    lib.demonstrations
        .iter_mut()
        .flat_map(|d| d.skills.iter_mut())
        .find(|s| s.steps.len() >= n)
        .map(|s| &mut s.steps)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn libraries_round_trip_exactly(lib in library()) {
        let bytes = encode(&lib).unwrap();
        prop_assert_eq!(decode(&bytes).unwrap(), lib);
    }

    #[test]
    fn a_truncated_file_is_an_error(lib in library(), cut in 0.0f64..1.0) {
        let bytes = encode(&lib).unwrap();
        let n = (cut * bytes.len() as f64) as usize;
        let e = decode(&bytes[..n]).unwrap_err();
        prop_assert!(
            matches!(e, FormatError::Truncated { .. } | FormatError::NotALibrary),
            "{}", e
        );
    }

    #[test]
    fn a_flipped_bit_is_an_error(lib in library(), at in 0.0f64..1.0, bit in 0u8..8) {
        let mut bytes = encode(&lib).unwrap();
        let i = ((at * bytes.len() as f64) as usize).min(bytes.len() - 1);
        bytes[i] ^= 1 << bit;
        prop_assert!(decode(&bytes).is_err());
    }

    /// Each value a reader relies on beyond finiteness is checked (on write, and by the
    /// same `validate` on read): the step rate, the hand type, at least one
    /// demonstration, unit quaternions and steps in time order.
    #[test]
    fn a_library_that_breaks_a_rule_is_refused(
        lib in library(),
        which in 0usize..7,
        rate in prop_oneof![Just(0.0), Just(-10.0), Just(f64::NAN), Just(1e6)],
    ) {
        let mut bad = lib.clone();
        let want_bad_value = match which {
            0 => {
                bad.control_rate_hz = rate;
                false
            }
            1 => {
                bad.hand = Some("shadow".into());
                false
            }
            2 => {
                bad.demonstrations.clear();
                false
            }
            3 | 4 => {
                let Some(steps) = with_steps(&mut bad, 1) else { return Ok(()) };
                steps[0].tcp.orientation_wxyz = if which == 3 { [0.0; 4] } else { [1.0, 0.0, 0.0, 0.01] };
                true
            }
            _ => {
                let Some(steps) = with_steps(&mut bad, 2) else { return Ok(()) };
                let last = steps.len() - 1;
                steps[last].time_s = steps[last - 1].time_s - if which == 5 { 1e-9 } else { 5.0 };
                true
            }
        };
        prop_assert!(lib.validate().is_ok());
        let e = bad.validate().unwrap_err();
        prop_assert_eq!(matches!(e, LibraryError::BadValue { .. }), want_bad_value, "{}", e);
        prop_assert!(matches!(encode(&bad), Err(FormatError::Invalid(_))));
    }

    #[test]
    fn garbage_is_an_error(mut body in proptest::collection::vec(any::<u8>(), 0..300), magic in any::<bool>()) {
        if magic {
            let mut b = MAGIC.to_vec();
            b.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
            b.append(&mut body);
            body = b;
        }
        prop_assert!(decode(&body).is_err());
    }
}

fn small() -> Library {
    Library::from_canonical_clouds(
        "t",
        vec!["a".into()],
        vec![vec![vec![
            [0.0, 0.0, 0.0],
            [0.1, 0.0, 0.0],
            [0.0, 0.02, 0.0],
        ]]],
        0.3,
    )
    .unwrap()
}

#[test]
fn each_kind_of_damage_has_its_own_message() {
    let lib = small();
    let bytes = encode(&lib).unwrap();
    assert_eq!(&bytes[..8], MAGIC);
    let mut v2 = bytes.clone();
    v2[8] = 2;
    let e = decode(&v2).unwrap_err();
    assert_eq!(
        e,
        FormatError::UnsupportedVersion {
            found: 2,
            supported: 1
        }
    );
    assert!(e.to_string().contains("format version 2 is not supported"));
    let mut corrupt = bytes.clone();
    let mid = bytes.len() - 20;
    corrupt[mid] ^= 0x40;
    assert!(matches!(decode(&corrupt), Err(FormatError::Corrupt { .. })));
    assert!(
        decode(&bytes[..bytes.len() - 1])
            .unwrap_err()
            .to_string()
            .contains("truncated")
    );
    assert_eq!(
        decode(b"PK\x03\x04 a zip file"),
        Err(FormatError::NotALibrary)
    );
    assert_eq!(decode(b""), Err(FormatError::NotALibrary));
    let mut extra = bytes.clone();
    extra.push(0);
    assert!(matches!(decode(&extra), Err(FormatError::Malformed(_))));
    // invariants are checked on write too
    let mut bad = lib.clone();
    bad.demonstrations[0].objects[0].points[0][1] = f64::NAN;
    assert!(matches!(
        encode(&bad),
        Err(FormatError::Invalid(LibraryError::BadValue { .. }))
    ));
    let mut dup = lib.clone();
    dup.objects.push("a".into());
    assert!(matches!(
        encode(&dup),
        Err(FormatError::Invalid(LibraryError::DuplicateObject { .. }))
    ));
}

#[test]
fn files_are_written_whole_and_errors_name_the_file() {
    let dir = std::env::temp_dir().join(format!("dexmulti-libfile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("x.dexlib");
    write_library(&path, &small()).unwrap();
    assert_eq!(read_library(&path).unwrap(), small());
    assert!(!dir.join("x.dexlib.tmp").exists());
    std::fs::write(&path, b"DEXSKLIB").unwrap();
    let msg = read_library(&path).unwrap_err().to_string();
    assert!(
        msg.contains("x.dexlib") && msg.contains("truncated"),
        "{msg}"
    );
    let msg = read_library(&dir.join("missing.dexlib"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("missing.dexlib"), "{msg}");
    std::fs::remove_dir_all(&dir).ok();
}
