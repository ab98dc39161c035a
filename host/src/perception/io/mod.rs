//! Point cloud files: PLY (ASCII, binary little- and big-endian), PCD (ASCII and binary) and
//! NPY (`N x 3` float32 / float64, plus 1-D integer label arrays), read and write.
//!
//! Coordinates are read as `f64` metres, whatever the stored type, and written as `f64` by
//! default so that a write/read round trip is exact. Readers return every vertex, including
//! non-finite ones (PCD files of organised clouds store NaN for missing points): the filters
//! reject those with an error naming the point, and the crop drops them.
//! [`read_cloud`] / [`write_cloud`] pick the format from the file extension.

pub mod npy;
pub mod pcd;
pub mod ply;

use std::path::{Path, PathBuf};

use super::Point3;

/// Why a point cloud file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CloudIoError {
    /// The file could not be opened, read or written.
    #[error("cannot access {path}: {source}")]
    Io {
        /// File path.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The extension is not one of `.ply`, `.pcd`, `.npy`.
    #[error("unknown point cloud extension of {path} (expected .ply, .pcd or .npy)")]
    UnknownExtension {
        /// File path.
        path: PathBuf,
    },
    /// The file ends before the data its header announces.
    #[error("{format}: file truncated: {reason}")]
    Truncated {
        /// `"ply"`, `"pcd"` or `"npy"`.
        format: &'static str,
        /// What was missing.
        reason: String,
    },
    /// The header or body is not valid for the format.
    #[error("{format}: malformed file: {reason}")]
    Malformed {
        /// `"ply"`, `"pcd"` or `"npy"`.
        format: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// A valid file using a feature this reader does not implement.
    #[error("{format}: unsupported: {what}")]
    Unsupported {
        /// `"ply"`, `"pcd"` or `"npy"`.
        format: &'static str,
        /// The feature.
        what: String,
    },
}

/// File format of a point cloud.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CloudFormat {
    /// Stanford PLY.
    Ply,
    /// PCL's PCD.
    Pcd,
    /// NumPy `.npy`.
    Npy,
}

impl CloudFormat {
    /// The format named by a path's extension (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Self, CloudIoError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("ply") => Ok(Self::Ply),
            Some("pcd") => Ok(Self::Pcd),
            Some("npy") => Ok(Self::Npy),
            _ => Err(CloudIoError::UnknownExtension {
                path: path.to_path_buf(),
            }),
        }
    }
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, CloudIoError> {
    std::fs::read(path).map_err(|source| CloudIoError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `bytes` to `path` through a temporary file and a rename, so that a failed write
/// never leaves a half-written cloud under the final name.
pub(crate) fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), CloudIoError> {
    let io = |source| CloudIoError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads the points of a `.ply`, `.pcd` or `.npy` file.
pub fn read_cloud(path: &Path) -> Result<Vec<Point3>, CloudIoError> {
    let format = CloudFormat::from_path(path)?;
    let bytes = read_bytes(path)?;
    match format {
        CloudFormat::Ply => ply::parse(&bytes),
        CloudFormat::Pcd => pcd::parse(&bytes),
        CloudFormat::Npy => npy::parse_points(&bytes),
    }
}

/// Writes points to a `.ply` (binary little-endian), `.pcd` (binary) or `.npy` (float64)
/// file, all with `f64` coordinates.
pub fn write_cloud(path: &Path, points: &[Point3]) -> Result<(), CloudIoError> {
    let bytes = match CloudFormat::from_path(path)? {
        CloudFormat::Ply => ply::encode(points, ply::PlyEncoding::BinaryLittleEndian),
        CloudFormat::Pcd => pcd::encode(points, pcd::PcdEncoding::Binary),
        CloudFormat::Npy => npy::encode_points(points, npy::FloatType::F64),
    };
    write_bytes(path, &bytes)
}

/// Reads a 1-D integer `.npy` array (labels).
pub fn read_labels(path: &Path) -> Result<Vec<i64>, CloudIoError> {
    npy::parse_integers(&read_bytes(path)?)
}

/// Writes labels as a 1-D int32 `.npy` array.
pub fn write_labels(path: &Path, labels: &[i32]) -> Result<(), CloudIoError> {
    write_bytes(path, &npy::encode_i32(labels))
}

/// Parses one number token of an ASCII PLY or PCD body.
pub(crate) fn parse_f64(format: &'static str, tok: &str) -> Result<f64, CloudIoError> {
    // Rust's parser accepts "nan", "inf" and "infinity" case-insensitively, which PCD uses.
    tok.parse::<f64>().map_err(|_| CloudIoError::Malformed {
        format,
        reason: format!("not a number: {tok:?}"),
    })
}

/// Appends points as text lines "x y z"; `{}` prints the shortest text that parses back to
/// the same f64, so a round trip is exact.
pub(crate) fn push_ascii_xyz(out: &mut Vec<u8>, points: &[Point3]) {
    for p in points {
        out.extend_from_slice(format!("{} {} {}\n", p[0], p[1], p[2]).as_bytes());
    }
}

/// Appends points as little-endian f64 triples.
pub(crate) fn push_le_xyz(out: &mut Vec<u8>, points: &[Point3]) {
    out.reserve(points.len() * 24);
    for p in points {
        for v in p {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// A fixed-size scalar type of a binary PLY property or PCD field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Scalar {
    pub(crate) fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::I64 | Self::U64 | Self::F64 => 8,
        }
    }

    /// The value of ASCII token `tok` for a property or field of this type: floats as
    /// [`parse_f64`]; integers must be integers that fit the type (`300` is no `uchar`).
    pub(crate) fn parse_ascii(self, format: &'static str, tok: &str) -> Result<f64, CloudIoError> {
        let (lo, hi, name) = match self {
            Self::F32 | Self::F64 => return parse_f64(format, tok),
            Self::I8 => (i128::from(i8::MIN), i128::from(i8::MAX), "int8"),
            Self::U8 => (0, i128::from(u8::MAX), "uint8"),
            Self::I16 => (i128::from(i16::MIN), i128::from(i16::MAX), "int16"),
            Self::U16 => (0, i128::from(u16::MAX), "uint16"),
            Self::I32 => (i128::from(i32::MIN), i128::from(i32::MAX), "int32"),
            Self::U32 => (0, i128::from(u32::MAX), "uint32"),
            Self::I64 => (i128::from(i64::MIN), i128::from(i64::MAX), "int64"),
            Self::U64 => (0, i128::from(u64::MAX), "uint64"),
        };
        match tok.parse::<i128>() {
            Ok(v) if (lo..=hi).contains(&v) => Ok(v as f64),
            _ => Err(CloudIoError::Malformed {
                format,
                reason: format!("{tok:?} is not a {name} value ({lo}..={hi})"),
            }),
        }
    }

    /// The value stored in `b` (exactly `size()` bytes) as `f64`.
    pub(crate) fn read(self, b: &[u8], big_endian: bool) -> f64 {
        let mut w = [0u8; 8];
        let n = self.size().min(b.len());
        if big_endian {
            for (j, &v) in b[..n].iter().rev().enumerate() {
                w[j] = v;
            }
        } else {
            w[..n].copy_from_slice(&b[..n]);
        }
        let [a0, a1, a2, a3, ..] = w;
        match self {
            Self::I8 => f64::from(a0 as i8),
            Self::U8 => f64::from(a0),
            Self::I16 => f64::from(i16::from_le_bytes([a0, a1])),
            Self::U16 => f64::from(u16::from_le_bytes([a0, a1])),
            Self::I32 => f64::from(i32::from_le_bytes([a0, a1, a2, a3])),
            Self::U32 => f64::from(u32::from_le_bytes([a0, a1, a2, a3])),
            Self::I64 => i64::from_le_bytes(w) as f64,
            Self::U64 => u64::from_le_bytes(w) as f64,
            Self::F32 => f64::from(f32::from_le_bytes([a0, a1, a2, a3])),
            Self::F64 => f64::from_le_bytes(w),
        }
    }
}

/// Splits off the first line (without its `\n` or `\r\n`) of `bytes`, if it ends in the
/// slice, as text.
pub(crate) fn next_line<'a>(
    format: &'static str,
    bytes: &'a [u8],
) -> Result<Option<(&'a str, &'a [u8])>, CloudIoError> {
    let Some(end) = bytes.iter().position(|&b| b == b'\n') else {
        return Ok(None);
    };
    let line = &bytes[..end];
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    let text = std::str::from_utf8(line).map_err(|_| CloudIoError::Malformed {
        format,
        reason: "header line is not text".into(),
    })?;
    Ok(Some((text, &bytes[end + 1..])))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_from_extension() {
        assert_eq!(
            CloudFormat::from_path(Path::new("a/b.PLY")).unwrap(),
            CloudFormat::Ply
        );
        assert_eq!(
            CloudFormat::from_path(Path::new("x.pcd")).unwrap(),
            CloudFormat::Pcd
        );
        assert_eq!(
            CloudFormat::from_path(Path::new("x.npy")).unwrap(),
            CloudFormat::Npy
        );
        assert!(matches!(
            CloudFormat::from_path(Path::new("x.xyz")),
            Err(CloudIoError::UnknownExtension { .. })
        ));
        assert!(CloudFormat::from_path(Path::new("noext")).is_err());
    }

    #[test]
    fn file_round_trip_through_each_format() {
        let dir = std::env::temp_dir().join(format!("dexmulti-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let pts = vec![
            [0.1, -2.5, 3.25],
            [1e-9, 7.0, -0.0],
            [123.456, 0.0, 1.0 / 3.0],
        ];
        for ext in ["ply", "pcd", "npy"] {
            let p = dir.join(format!("c.{ext}"));
            write_cloud(&p, &pts).unwrap();
            assert_eq!(read_cloud(&p).unwrap(), pts, "{ext}");
        }
        let l = dir.join("l.npy");
        write_labels(&l, &[0, -1, 3]).unwrap();
        assert_eq!(read_labels(&l).unwrap(), vec![0, -1, 3]);
        assert!(matches!(
            read_cloud(&dir.join("missing.ply")),
            Err(CloudIoError::Io { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
