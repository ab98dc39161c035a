//! The camera sidecar's extrinsics file (`host/sidecar/dexmulti_frames.py --extrinsics`):
//! a JSON object mapping each camera's serial to its 4 × 4 camera-to-base matrix
//! (metres, row-major, last row `0 0 0 1`):
//!
//! ```json
//! { "233722071234": [[r00, r01, r02, tx], [r10, r11, r12, ty], [r20, r21, r22, tz], [0, 0, 0, 1]] }
//! ```
//!
//! A calibration updates one camera and keeps the other cameras' numbers as they were,
//! bit for bit (they are checked, not re-derived); the file itself is rewritten, keys
//! sorted and pretty-printed. Every entry must be a camera's matrix (no comment keys),
//! orthonormal within 1e-6 as the host requires: a file with one bad entry is refused
//! whole and left as it is. The file is replaced whole, by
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

/// Checks a camera serial: 1 to [`MAX_SERIAL_LEN`] printable characters, no space at
/// either end (the sidecar looks serials up exactly as the camera reports them).
pub fn check_serial(serial: &str) -> Result<(), CalibrationError> {
    let printable = !serial.chars().any(char::is_control);
    if serial.is_empty() || serial.len() > MAX_SERIAL_LEN || !printable || serial.trim() != serial {
        return Err(CalibrationError::BadSerial {
            serial: serial.to_owned(),
            reason: format!(
                "must be 1 to {MAX_SERIAL_LEN} printable characters without spaces at the ends"
            ),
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
        // Read as written: only new serials are checked ([`check_serial`]).
        if serial.is_empty() {
            return Err(file_error(path, "an empty camera serial".into()));
        }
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
pub fn format_extrinsics(cameras: &BTreeMap<String, Rows>) -> Result<String, serde_json::Error> {
    let mut text = serde_json::to_string_pretty(cameras)?;
    text.push('\n');
    Ok(text)
}

/// Sets camera `serial`'s camera-to-base transform in the file at `path` (created when it
/// does not exist; every other camera kept). Returns the cameras the file now holds.
///
/// A symbolic link is followed, so that the file it points to is updated and the link
/// stays valid. Writers take turns through an advisory lock on `<file>.lock` beside the
/// file written (the link's target): two calibrations of different cameras at once must
/// not undo each other. The lock waits for as long as another writer holds it.
pub fn update_extrinsics(
    path: &Path,
    serial: &str,
    camera_in_base: &Transform,
) -> Result<BTreeMap<String, Rows>, CalibrationError> {
    check_serial(serial)?;
    crate::pose::check_finite(&format!("camera {serial:?}"), camera_in_base)?;
    let target = link_target(path)?;
    let _lock = lock_beside(&target)?;
    let (mut cameras, permissions) = match std::fs::read_to_string(&target) {
        Ok(text) => {
            let perms = std::fs::metadata(&target)
                .map_err(io(&target))?
                .permissions();
            (parse_extrinsics(&text, path)?, Some(perms))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => (BTreeMap::new(), None),
        Err(e) => return Err(io(path)(e)),
    };
    cameras.insert(serial.to_owned(), to_rows(camera_in_base));
    let text = format_extrinsics(&cameras).map_err(|e| file_error(path, e.to_string()))?;
    write_whole(&target, text.as_bytes(), permissions)?;
    Ok(cameras)
}

/// Where a write to `path` goes: `path` itself, or the file a symbolic link at `path`
/// points to (followed link by link, also when that file does not exist yet).
fn link_target(path: &Path) -> Result<PathBuf, CalibrationError> {
    let mut p = path.to_path_buf();
    // Links to links are followed too; a loop ends in the OS's error on the write.
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = std::fs::read_link(&p).map_err(io(&p))?;
                p = match p.parent() {
                    Some(dir) if to.is_relative() => dir.join(to),
                    _ => to,
                };
            }
            Ok(_) => return Ok(p),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(p),
            Err(e) => return Err(io(&p)(e)),
        }
    }
    Ok(p)
}

/// An exclusive advisory lock on `<path>.lock` (created if missing), held until the file
/// returned is dropped.
fn lock_beside(path: &Path) -> Result<std::fs::File, CalibrationError> {
    let mut name = path.as_os_str().to_owned();
    name.push(".lock");
    let name = PathBuf::from(name);
    let f = match std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&name)
    {
        // Another user's lock file: a lock on a read-only handle works as well.
        Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => {
            std::fs::File::open(&name).map_err(io(&name))?
        }
        other => other.map_err(io(&name))?,
    };
    f.lock().map_err(io(&name))?;
    Ok(f)
}

/// Replaces `path` by `bytes` through a synced temporary file (with the old file's
/// `permissions`, when there was one) and a rename, then syncs the directory.
fn write_whole(
    path: &Path,
    bytes: &[u8],
    permissions: Option<std::fs::Permissions>,
) -> Result<(), CalibrationError> {
    let mut partial = path.as_os_str().to_owned();
    partial.push(format!(".{}.partial", std::process::id()));
    let partial = PathBuf::from(partial);
    let written = (|| {
        let mut f = std::fs::File::create(&partial).map_err(io(&partial))?;
        if let Some(p) = permissions {
            f.set_permissions(p).map_err(io(&partial))?;
        }
        f.write_all(bytes).map_err(io(&partial))?;
        f.sync_all().map_err(io(&partial))?;
        std::fs::rename(&partial, path).map_err(io(path))
    })();
    if written.is_err() {
        // Best effort: the error says what failed; the old file is untouched.
        let _ = std::fs::remove_file(&partial);
    }
    written?;
    // The new file is in place; a failure here only means it might not survive a crash.
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    let dir = dir.unwrap_or(Path::new("."));
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| CalibrationError::File {
            path: path.to_path_buf(),
            reason: format!(
                "written, but its directory {} could not be synced ({e}): a crash now may \
                 bring the old file back",
                dir.display()
            ),
        })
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
        // No temporary file is left beside it (only the writers' lock file).
        let mut names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["cams.json", "cams.json.lock"]);
        // The sidecar's shape: rows of four numbers, the last [0, 0, 0, 1].
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(v["222"][3], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
        assert_eq!(v["222"][0][3], serde_json::json!(2.0));
    }

    #[test]
    fn a_symlink_is_followed_and_permissions_kept() {
        use std::os::unix::fs::PermissionsExt;
        let d = dir("symlink");
        let real = d.join("real.json");
        update_extrinsics(&real, "a", &camera(1.0)).unwrap();
        std::fs::set_permissions(&real, std::fs::Permissions::from_mode(0o640)).unwrap();
        let link = d.join("cams.json");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        update_extrinsics(&link, "b", &camera(2.0)).unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(read_extrinsics(&real).unwrap().len(), 2);
        let mode = std::fs::metadata(&real).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o640);
    }

    #[test]
    fn a_dangling_symlink_is_followed() {
        let d = dir("dangling");
        let link = d.join("cams.json");
        std::os::unix::fs::symlink("real.json", &link).unwrap();
        update_extrinsics(&link, "a", &camera(1.0)).unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(read_extrinsics(&d.join("real.json")).unwrap().len(), 1);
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
        let e = update_extrinsics(&path, " 123", &camera(1.0)).unwrap_err();
        assert_eq!(
            e.to_string(),
            "camera serial \" 123\": must be 1 to 64 printable characters without spaces at the ends"
        );
        let e = update_extrinsics(&d.join("no/such/dir/cams.json"), "a", &camera(1.0)).unwrap_err();
        assert!(matches!(e, CalibrationError::Io { .. }), "{e}");
    }
}
