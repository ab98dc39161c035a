//! The camera sidecar's extrinsics file (`host/sidecar/dexmulti_frames.py --extrinsics`):
//! a JSON object mapping each camera's serial to its 4 × 4 camera-to-base matrix
//! (metres, row-major, last row `0 0 0 1`):
//!
//! ```json
//! { "233722071234": [[r00, r01, r02, tx], [r10, r11, r12, ty], [r20, r21, r22, tz], [0, 0, 0, 1]] }
//! ```
//!
//! A calibration updates one camera and keeps the others' matrices as they were, bit for
//! bit (they are checked, not re-derived). The file is replaced whole, by
//! a rename of a synced temporary file beside it: a crash leaves the old file or the new
//! one, never half of one. Numbers are written so that they read back bit for bit.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::CalibrationError;
use crate::pose::{Transform, from_rows, to_rows};

/// The longest camera serial accepted (RealSense serials have 12 digits).
pub const MAX_SERIAL_LEN: usize = 64;

fn io(path: &Path) -> impl Fn(std::io::Error) -> CalibrationError + '_ {
    move |source| CalibrationError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn file_error(path: &Path, reason: String) -> CalibrationError {
    CalibrationError::File {
        path: path.to_path_buf(),
        reason,
    }
}

/// Checks a camera serial: 1 to [`MAX_SERIAL_LEN`] printable characters.
pub fn check_serial(serial: &str) -> Result<(), CalibrationError> {
    if serial.is_empty() || serial.len() > MAX_SERIAL_LEN || serial.chars().any(char::is_control) {
        return Err(CalibrationError::BadPose {
            what: format!("camera serial {serial:?}"),
            reason: format!("must be 1 to {MAX_SERIAL_LEN} printable characters"),
        });
    }
    Ok(())
}

/// A camera's 4 × 4 row-major camera-to-base matrix.
pub type Rows = [[f64; 4]; 4];

/// Parses an extrinsics file's text (`path` names it in errors): every matrix checked to
/// be a rigid transform ([`from_rows`]) and returned as written.
pub fn parse_extrinsics(
    text: &str,
    path: &Path,
) -> Result<BTreeMap<String, Rows>, CalibrationError> {
    let raw: BTreeMap<String, Vec<Vec<f64>>> = serde_json::from_str(text)
        .map_err(|e| file_error(path, format!("not an object of serial -> 4x4 matrix: {e}")))?;
    let mut out = BTreeMap::new();
    for (serial, m) in raw {
        let rows: Option<[[f64; 4]; 4]> = (m.len() == 4)
            .then(|| {
                let mut rows = [[0.0; 4]; 4];
                for (r, v) in rows.iter_mut().zip(&m) {
                    *r = v.as_slice().try_into().ok()?;
                }
                Some(rows)
            })
            .flatten();
        let rows =
            rows.ok_or_else(|| file_error(path, format!("camera {serial:?}: not a 4x4 matrix")))?;
        check_serial(&serial).map_err(|e| file_error(path, e.to_string()))?;
        from_rows(&format!("camera {serial:?}"), &rows)
            .map_err(|e| file_error(path, e.to_string()))?;
        out.insert(serial, rows);
    }
    Ok(out)
}

/// Reads an extrinsics file.
pub fn read_extrinsics(path: &Path) -> Result<BTreeMap<String, Rows>, CalibrationError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    parse_extrinsics(&text, path)
}

/// The text of an extrinsics file holding `cameras`.
pub fn format_extrinsics(cameras: &BTreeMap<String, Rows>) -> String {
    // Plain numbers and strings: serialising them cannot fail.
    let mut text = serde_json::to_string_pretty(cameras).unwrap_or_default();
    text.push('\n');
    text
}

/// Sets camera `serial`'s camera-to-base transform in the file at `path` (created when it
/// does not exist; every other camera kept). Returns the cameras the file now holds.
pub fn update_extrinsics(
    path: &Path,
    serial: &str,
    camera_in_base: &Transform,
) -> Result<BTreeMap<String, Rows>, CalibrationError> {
    check_serial(serial)?;
    crate::pose::check_finite(&format!("camera {serial:?}"), camera_in_base)?;
    let mut cameras = match std::fs::read_to_string(path) {
        Ok(text) => parse_extrinsics(&text, path)?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => BTreeMap::new(),
        Err(e) => return Err(io(path)(e)),
    };
    cameras.insert(serial.to_owned(), to_rows(camera_in_base));
    write_whole(path, format_extrinsics(&cameras).as_bytes())?;
    Ok(cameras)
}

/// Replaces `path` by `bytes` through a synced temporary file and a rename.
fn write_whole(path: &Path, bytes: &[u8]) -> Result<(), CalibrationError> {
    let mut partial = path.as_os_str().to_owned();
    partial.push(format!(".{}.partial", std::process::id()));
    let partial = PathBuf::from(partial);
    let written = (|| {
        let mut f = std::fs::File::create(&partial).map_err(io(&partial))?;
        f.write_all(bytes).map_err(io(&partial))?;
        f.sync_all().map_err(io(&partial))?;
        std::fs::rename(&partial, path).map_err(io(path))?;
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
        std::fs::File::open(dir.unwrap_or(Path::new(".")))
            .and_then(|d| d.sync_all())
            .map_err(io(path))
    })();
    if written.is_err() {
        // Best effort: the error says what failed.
        let _ = std::fs::remove_file(&partial);
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("calib-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn camera(x: f64) -> Transform {
        Transform::from_parts(
            Translation3::new(x, -0.3, 0.8),
            UnitQuaternion::from_euler_angles(-2.0, 0.1, 1.3),
        )
    }

    #[test]
    fn update_keeps_other_cameras_and_reads_back_bit_for_bit() {
        let d = dir("update");
        let path = d.join("cams.json");
        update_extrinsics(&path, "111", &camera(1.0)).unwrap();
        update_extrinsics(&path, "222", &camera(2.0)).unwrap();
        let all = update_extrinsics(&path, "111", &camera(1.5)).unwrap();
        assert_eq!(all.len(), 2);
        let back = read_extrinsics(&path).unwrap();
        assert_eq!(back.keys().collect::<Vec<_>>(), ["111", "222"]);
        assert_eq!(back["111"], to_rows(&camera(1.5)));
        assert_eq!(back["222"], to_rows(&camera(2.0)));
        assert_eq!(all, back);
        // No temporary file is left beside it.
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        // The sidecar's shape: rows of four numbers, the last [0, 0, 0, 1].
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(v["222"][3], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
        assert_eq!(v["222"][0][3], serde_json::json!(2.0));
    }

    #[test]
    fn bad_files_are_refused_and_left_alone() {
        let d = dir("bad");
        let path = d.join("cams.json");
        for (text, want) in [
            ("[1, 2]", "not an object of serial -> 4x4 matrix"),
            ("{\"a\": [[1, 0, 0]]}", "camera \"a\": not a 4x4 matrix"),
            (
                "{\"a\": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,2]]}",
                "camera \"a\": the last row",
            ),
            (
                "{\"a\": [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}",
                "not a rotation",
            ),
            ("{\"a\": [[1,0,0,0],[0,1,0,0],[0,0,1", "not an object"),
        ] {
            std::fs::write(&path, text).unwrap();
            let e = update_extrinsics(&path, "b", &camera(1.0)).unwrap_err();
            assert!(e.to_string().contains(want), "{e} (wanted {want:?})");
            assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
        }
        let e = update_extrinsics(&path, "", &camera(1.0)).unwrap_err();
        assert!(e.to_string().contains("printable"), "{e}");
        let e = update_extrinsics(&path, "a\nb", &camera(1.0)).unwrap_err();
        assert!(e.to_string().contains("printable"), "{e}");
        let e = update_extrinsics(&d.join("no/such/dir/cams.json"), "a", &camera(1.0)).unwrap_err();
        assert!(matches!(e, CalibrationError::Io { .. }), "{e}");
    }
}
