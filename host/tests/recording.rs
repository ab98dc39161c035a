//! Recordings: every field round-trips through MCAP, a file cut anywhere is read up to its
//! last complete message and reported, damaged bytes never panic, inspect finds gaps.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::Cursor;
use std::path::Path;

use dexmulti::recording::inspect::inspect;
use dexmulti::recording::{
    CameraFrame, CameraInfo, EncodedImage, Frame, Image, Integrity, ObjectCloud, RecordingError,
    RecordingWriter, TaskInfo, parse_recording,
};
use dexmulti::rng::Rng;
use dexmulti::skills::Pose;
use proptest::prelude::*;

fn task() -> TaskInfo {
    TaskInfo {
        task: "grasp-open".into(),
        instruction: "grasp the mug, then open the box".into(),
        objects: vec!["mug".into(), "box".into()],
        hand: "leap".into(),
        arm: "xarm7".into(),
        source: "test".into(),
        rate_hz: 10.0,
        hand_mount_position_m: [0.0, 0.0, 0.02],
        hand_mount_orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        start_time_ns: 1_700_000_000_000_000_000,
    }
}

fn camera() -> CameraInfo {
    CameraInfo {
        name: "front".into(),
        width: 4,
        height: 2,
        k: [600.0, 0.0, 2.0, 0.0, 600.0, 1.0, 0.0, 0.0, 1.0],
        distortion_model: "plumb_bob".into(),
        d: vec![0.1, -0.01, 0.0, 0.0, 0.001],
        base_from_camera: Pose {
            position_m: [0.5, -0.4, 0.6],
            orientation_wxyz: [0.5, -0.5, 0.5, -0.5],
        },
    }
}

fn frame(i: usize, rng: &mut Rng) -> Frame {
    let t = i as f64 / 10.0;
    let q: [f64; 16] = std::array::from_fn(|j| 0.01 * (i + j) as f64);
    let cloud = |n: usize, rng: &mut Rng| -> Vec<[f64; 3]> {
        (0..n)
            .map(|_| {
                [
                    0.4 + 0.05 * rng.normal(),
                    0.1 * rng.normal(),
                    0.05 + 0.02 * rng.next_f64(),
                ]
            })
            .collect()
    };
    let mug = cloud(64, rng);
    let contact = (0..mug.len()).map(|k| k as f64 / 64.0).collect();
    Frame {
        time_s: t,
        arm_joints_rad: Some(std::array::from_fn(|j| 0.1 * j as f64 - 0.01 * i as f64)),
        tcp: Some(Pose {
            position_m: [0.4, 0.01 * i as f64, 0.3],
            orientation_wxyz: [0.0, 1.0, 0.0, 0.0],
        }),
        hand_joints_rad: Some(q),
        tcp_target: Some(Pose {
            position_m: [0.4, 0.01 * (i + 1) as f64, 0.3],
            orientation_wxyz: [0.0, 0.0, 1.0, 0.0],
        }),
        hand_targets_rad: Some(q.map(|v| v + 0.005)),
        objects: vec![
            ObjectCloud {
                label: "mug".into(),
                points: mug,
                contact: Some(contact),
            },
            ObjectCloud {
                label: "box".into(),
                points: cloud(40, rng),
                contact: None,
            },
        ],
        cameras: vec![CameraFrame {
            name: "front".into(),
            depth: Some(Image {
                width: 4,
                height: 2,
                encoding: "16UC1".into(),
                step: 8,
                data: (0..16).map(|b| (b * 7 + i) as u8).collect(),
            }),
            mask: Some(Image {
                width: 4,
                height: 2,
                encoding: "mono8".into(),
                step: 4,
                data: vec![0, 1, 1, 0, 2, 2, 0, 0],
            }),
            color: Some(EncodedImage {
                format: "jpeg".into(),
                data: vec![0xFF, 0xD8, 0xFF, i as u8],
            }),
            depth_compressed: None,
        }],
    }
}

fn write(frames: &[Frame]) -> Vec<u8> {
    let mut w = RecordingWriter::new(
        Cursor::new(Vec::new()),
        Path::new("memory.mcap"),
        &task(),
        Some("name = \"test-cell\"\n"),
        &[camera()],
    )
    .unwrap();
    for f in frames {
        w.write_frame(f).unwrap();
    }
    w.finish().unwrap().into_inner()
}

fn frames(n: usize) -> Vec<Frame> {
    let mut rng = Rng::seed_from_u64(1);
    (0..n).map(|i| frame(i, &mut rng)).collect()
}

/// Equal but for the float32 storage of cloud coordinates and contact values.
fn assert_same(a: &Frame, b: &Frame) {
    assert!((a.time_s - b.time_s).abs() < 1e-9);
    assert_eq!(a.arm_joints_rad, b.arm_joints_rad);
    assert_eq!((a.tcp, a.hand_joints_rad), (b.tcp, b.hand_joints_rad));
    assert_eq!(
        (a.tcp_target, a.hand_targets_rad),
        (b.tcp_target, b.hand_targets_rad)
    );
    assert_eq!(a.cameras, b.cameras);
    assert_eq!(a.objects.len(), b.objects.len());
    for o in &a.objects {
        let p = b.object(&o.label).unwrap();
        assert_eq!(o.points.len(), p.points.len());
        for (x, y) in o.points.iter().zip(&p.points) {
            for k in 0..3 {
                assert!((x[k] - y[k]).abs() <= 1e-7 * x[k].abs().max(1.0));
            }
        }
        match (&o.contact, &p.contact) {
            (Some(c), Some(d)) => {
                for (x, y) in c.iter().zip(d) {
                    assert!((x - y).abs() < 1e-6);
                }
            }
            (None, None) => {}
            other => panic!("contact maps differ: {other:?}"),
        }
    }
}

#[test]
fn every_field_round_trips() {
    let input = frames(12);
    let bytes = write(&input);
    let rec = parse_recording(&bytes).unwrap();
    assert_eq!(rec.integrity, Integrity::Complete);
    assert_eq!(rec.task, Some(task()));
    assert_eq!(rec.cell_config.as_deref(), Some("name = \"test-cell\"\n"));
    assert_eq!(rec.cameras, vec![camera()]);
    assert_eq!(rec.problem_count, 0, "{:?}", rec.problems);
    assert_eq!(rec.frames.len(), input.len());
    for (a, b) in input.iter().zip(&rec.frames) {
        assert_same(a, b);
    }
    let topics: Vec<&str> = rec.channels.iter().map(|c| c.topic.as_str()).collect();
    for t in [
        "/task",
        "/arm/joint_states",
        "/hand/joint_states",
        "/tf",
        "/action/tcp_target",
        "/action/hand_targets",
        "/objects/mug/cloud",
        "/objects/mug/contact",
        "/objects/box/cloud",
        "/camera/front/calibration",
        "/camera/front/depth",
        "/camera/front/mask",
        "/camera/front/color",
    ] {
        assert!(topics.contains(&t), "{t} missing from {topics:?}");
    }
    let schema = |topic: &str| {
        rec.channels
            .iter()
            .find(|c| c.topic == topic)
            .map(|c| c.schema.clone())
            .unwrap()
    };
    assert_eq!(schema("/objects/mug/cloud"), "foxglove.PointCloud");
    assert_eq!(schema("/hand/joint_states"), "foxglove.JointStates");
    assert_eq!(schema("/tf"), "foxglove.FrameTransforms");
    assert_eq!(schema("/task"), "dexmulti.Task");
    let report = inspect(&rec);
    assert_eq!((report.status.as_str(), report.frames), ("complete", 12));
    assert!((report.duration_s - 1.1).abs() < 1e-9);
    let cloud = report
        .channels
        .iter()
        .find(|c| c.topic == "/objects/box/cloud")
        .unwrap();
    assert!((cloud.rate_hz.unwrap() - 10.0).abs() < 1e-6 && !cloud.gap);
}

#[test]
fn a_file_cut_anywhere_is_read_up_to_its_last_complete_message() {
    let input = frames(6);
    let bytes = write(&input);
    let full = parse_recording(&bytes).unwrap();
    let mut last_messages = 0;
    for cut in (8..bytes.len()).step_by(37).chain([bytes.len() - 1]) {
        let rec = parse_recording(&bytes[..cut]).unwrap();
        // Only a cut inside the final magic bytes leaves the footer: then nothing is lost.
        let complete = rec.integrity == Integrity::Complete;
        assert!(
            !complete || cut + 8 > bytes.len(),
            "cut {cut}: {:?}",
            rec.integrity
        );
        assert!(
            rec.messages >= last_messages,
            "reading more bytes never loses messages"
        );
        last_messages = rec.messages;
        assert!(rec.messages <= full.messages);
        // Every frame but the last is complete; the last holds a prefix of its messages.
        let n = rec.frames.len();
        for (i, f) in rec.frames.iter().enumerate().take(n.saturating_sub(1)) {
            assert_same(&input[i], f);
        }
        assert_eq!(rec.problem_count, 0);
    }
    assert_eq!(
        last_messages, full.messages,
        "a cut in the summary loses no message"
    );
    // Exactly at the end of the data (no summary, no footer): not closed, all frames.
    let data_end = (8..bytes.len())
        .find(|&c| {
            let r = parse_recording(&bytes[..c]).unwrap();
            r.messages == full.messages && r.frames.len() == input.len()
        })
        .unwrap();
    let rec = parse_recording(&bytes[..data_end]).unwrap();
    assert_eq!(rec.frames.len(), input.len());
    let report = inspect(&rec);
    assert!(report.status == "not closed" || report.status == "truncated");
}

#[test]
fn damaged_bytes_are_reported_not_panicked_on() {
    let bytes = write(&frames(4));
    let full = parse_recording(&bytes).unwrap();
    let mut rng = Rng::seed_from_u64(3);
    for _ in 0..300 {
        let mut b = bytes.clone();
        for _ in 0..1 + rng.below(4) {
            let at = 8 + rng.below((b.len() - 8) as u64) as usize;
            b[at] ^= 1 << rng.below(8);
        }
        // any outcome but a panic (complete, truncated at the damage, problems listed), and
        // never a message that was not written
        let rec = parse_recording(&b).unwrap();
        assert!(
            rec.messages <= full.messages,
            "{} > {}",
            rec.messages,
            full.messages
        );
    }
    assert!(matches!(
        parse_recording(b"not an mcap"),
        Err(RecordingError::NotMcap { .. })
    ));
}

#[test]
fn inspect_reports_gaps_and_the_writer_rejects_bad_frames() {
    let mut input = frames(10);
    for f in input.iter_mut().skip(5) {
        f.time_s += 2.0;
    }
    let rec = parse_recording(&write(&input)).unwrap();
    let report = inspect(&rec);
    let hand = report
        .channels
        .iter()
        .find(|c| c.topic == "/hand/joint_states")
        .unwrap();
    assert!(
        hand.gap && (hand.max_gap_s - 2.1).abs() < 1e-6 && (hand.max_gap_at_s - 0.4).abs() < 1e-6
    );
    let text = report.render("x.mcap");
    assert!(
        text.contains("GAP") && text.contains("/hand/joint_states has no message for 2.10 s"),
        "{text}"
    );
    // the writer refuses time going backwards, unknown objects and bad names
    let mut w =
        RecordingWriter::new(Cursor::new(Vec::new()), Path::new("m"), &task(), None, &[]).unwrap();
    let mut rng = Rng::seed_from_u64(2);
    w.write_frame(&frame(3, &mut rng)).unwrap();
    let err = w.write_frame(&frame(1, &mut rng)).unwrap_err();
    assert!(matches!(err, RecordingError::BadFrame { .. }), "{err}");
    let mut stranger = frame(5, &mut rng);
    stranger.objects[0].label = "cat".into();
    assert!(
        w.write_frame(&stranger)
            .unwrap_err()
            .to_string()
            .contains("\"cat\"")
    );
    let mut bad = task();
    bad.objects = vec!["a/b".into()];
    let err =
        RecordingWriter::new(Cursor::new(Vec::new()), Path::new("m"), &bad, None, &[]).unwrap_err();
    assert!(matches!(err, RecordingError::BadName { .. }));
}

/// Found by the fuzz target: a chunk whose inner record claims more bytes than the chunk
/// holds made `mcap`'s chunk reader subtract with overflow.
#[test]
fn fuzz_regression_chunk_with_an_oversized_inner_record() {
    let input: &[u8] = &[
        6, 138, 0, 0, 0, 0, 0, 0, 0, 0, 248, 255, 255, 255, 255, 255, 255, 255, 0, 0, 0, 0, 0, 0,
        0, 0, 0, 0, 0, 0, 0, 10, 0, 0, 0, 0, 0, 0, 0, 0, 0, 32, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
        0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
        0, 0, 0, 6, 0, 6, 0, 32, 165, 180, 179, 182, 66, 0, 0, 12, 0, 0, 0, 0, 2,
    ];
    let mut b = b"\x89MCAP0\r\n".to_vec();
    b.extend_from_slice(input);
    let rec = parse_recording(&b).unwrap();
    assert!(
        matches!(rec.integrity, Integrity::Truncated { .. }),
        "{:?}",
        rec.integrity
    );
}

/// A recording cut inside a record says so, whether its reader ran out of bytes or met
/// a length beyond the file's end (which `mcap` calls a record over the length limit).
#[test]
fn a_cut_recording_says_where_it_ends() {
    let bytes = write(&frames(2));
    for cut in [20, 60, 100, 500, bytes.len() / 2] {
        let rec = parse_recording(&bytes[..cut]).unwrap();
        match &rec.integrity {
            Integrity::Truncated { reason, offset } => {
                assert!(
                    reason.contains("the file ends inside a record"),
                    "cut {cut}: {reason}"
                );
                assert!(*offset <= cut as u64, "cut {cut}: offset {offset}");
            }
            other => panic!("cut {cut}: {other:?}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    #[test]
    fn any_bytes_after_the_magic_parse_without_panic(body in proptest::collection::vec(any::<u8>(), 0..600)) {
        let mut b = b"\x89MCAP0\r\n".to_vec();
        b.extend_from_slice(&body);
        let rec = parse_recording(&b).unwrap();
        prop_assert!(rec.frames.len() <= rec.messages as usize + 1);
    }

    #[test]
    fn any_prefix_of_a_real_recording_parses(cut in 0usize..4000, flip in 0usize..4000) {
        let bytes = write(&frames(2));
        let mut b = bytes[..cut.min(bytes.len())].to_vec();
        if let Some(x) = b.get_mut(flip) {
            *x = x.wrapping_add(1);
        }
        let _ = parse_recording(&b);
    }
}
