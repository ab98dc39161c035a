//! Any bytes through the calibration readers (hand-eye samples, point pairs, the camera
//! sidecar's extrinsics file) and, when they parse, the solvers: nothing may panic, and
//! a solved camera is finite.
#![no_main]

use std::path::Path;

use calibration::extrinsics::parse_extrinsics;
use calibration::hand_eye::solve;
use calibration::register::register_points;
use calibration::samples::{parse_hand_eye, parse_point_pairs};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let p = Path::new("fuzz");
    if let Ok((setup, samples)) = parse_hand_eye(text, p)
        && let Ok(r) = solve(setup, &samples)
    {
        assert!(r.camera.translation.vector.iter().all(|v| v.is_finite()));
    }
    if let Ok((a, b)) = parse_point_pairs(text, p)
        && let Ok(r) = register_points(&a, &b)
    {
        assert!(r.rms_m.is_finite());
    }
    let _ = parse_extrinsics(text, p);
});
