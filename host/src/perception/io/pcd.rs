//! PCL's PCD format (v0.5 - v0.7): `DATA ascii` and `DATA binary`.
//!
//! Reads the `x`, `y`, `z` fields (types F, I, U of any size; COUNT 1) and skips all other
//! fields. `DATA binary_compressed` is reported as unsupported. Writes `F 8` coordinates.

use super::{CloudIoError, Scalar, next_line, push_ascii_xyz, push_le_xyz};
use crate::perception::Point3;

const F: &str = "pcd";

/// Body encoding of a written PCD file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PcdEncoding {
    /// `DATA ascii`.
    Ascii,
    /// `DATA binary` (little-endian records).
    Binary,
}

fn malformed(reason: impl Into<String>) -> CloudIoError {
    CloudIoError::Malformed {
        format: F,
        reason: reason.into(),
    }
}

fn truncated(reason: impl Into<String>) -> CloudIoError {
    CloudIoError::Truncated {
        format: F,
        reason: reason.into(),
    }
}

fn numbers(tok: &[&str], what: &str) -> Result<Vec<usize>, CloudIoError> {
    tok.iter()
        .map(|t| {
            t.parse::<usize>()
                .map_err(|_| malformed(format!("{what}: {t:?}")))
        })
        .collect()
}

/// Header fields needed to read the body.
struct Header {
    fields: Vec<String>,
    sizes: Vec<usize>,
    types: Vec<char>,
    counts: Vec<usize>,
    points: usize,
    data: String,
}

fn parse_header(bytes: &[u8]) -> Result<(Header, &[u8]), CloudIoError> {
    let mut rest = bytes;
    let (mut fields, mut sizes, mut types, mut counts) = (None, None, None, None);
    let (mut width, mut height, mut points) = (None, None, None);
    loop {
        let (line, tail) =
            next_line(F, rest)?.ok_or_else(|| truncated("header has no DATA line"))?;
        rest = tail;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let tok: Vec<&str> = line.split_whitespace().collect();
        let (key, vals) = (tok[0].to_ascii_uppercase(), &tok[1..]);
        match key.as_str() {
            "VERSION" | "VIEWPOINT" => {}
            "FIELDS" => fields = Some(vals.iter().map(|s| (*s).to_string()).collect::<Vec<_>>()),
            "SIZE" => sizes = Some(numbers(vals, "SIZE")?),
            "TYPE" => {
                types = Some(
                    vals.iter()
                        .map(|t| match *t {
                            "F" | "I" | "U" => t.chars().next().ok_or_else(|| malformed("TYPE")),
                            _ => Err(malformed(format!("TYPE {t:?}"))),
                        })
                        .collect::<Result<Vec<_>, _>>()?,
                )
            }
            "COUNT" => counts = Some(numbers(vals, "COUNT")?),
            "WIDTH" => width = numbers(vals, "WIDTH")?.first().copied(),
            "HEIGHT" => height = numbers(vals, "HEIGHT")?.first().copied(),
            "POINTS" => points = numbers(vals, "POINTS")?.first().copied(),
            "DATA" => {
                let data = vals
                    .first()
                    .map(|s| s.to_ascii_lowercase())
                    .unwrap_or_default();
                let fields = fields.ok_or_else(|| malformed("no FIELDS line"))?;
                let n = fields.len();
                let sizes = sizes.ok_or_else(|| malformed("no SIZE line"))?;
                let types = types.ok_or_else(|| malformed("no TYPE line"))?;
                let counts = counts.unwrap_or_else(|| vec![1; n]);
                if sizes.len() != n || types.len() != n || counts.len() != n {
                    return Err(malformed("FIELDS, SIZE, TYPE and COUNT differ in length"));
                }
                let points = match (points, width, height) {
                    (Some(p), _, _) => p,
                    (None, Some(w), Some(h)) => w
                        .checked_mul(h)
                        .ok_or_else(|| malformed("WIDTH x HEIGHT overflows"))?,
                    _ => return Err(malformed("no POINTS (or WIDTH and HEIGHT)")),
                };
                return Ok((
                    Header {
                        fields,
                        sizes,
                        types,
                        counts,
                        points,
                        data,
                    },
                    rest,
                ));
            }
            _ => return Err(malformed(format!("unknown header line {line:?}"))),
        }
    }
}

fn scalar(ty: char, size: usize) -> Result<Scalar, CloudIoError> {
    Ok(match (ty, size) {
        ('F', 4) => Scalar::F32,
        ('F', 8) => Scalar::F64,
        ('I', 1) => Scalar::I8,
        ('I', 2) => Scalar::I16,
        ('I', 4) => Scalar::I32,
        ('I', 8) => Scalar::I64,
        ('U', 1) => Scalar::U8,
        ('U', 2) => Scalar::U16,
        ('U', 4) => Scalar::U32,
        ('U', 8) => Scalar::U64,
        _ => return Err(malformed(format!("TYPE {ty} with SIZE {size}"))),
    })
}

/// Points of a PCD file.
pub fn parse(bytes: &[u8]) -> Result<Vec<Point3>, CloudIoError> {
    let (h, body) = parse_header(bytes)?;
    // Position of x, y, z among the per-point values, and their byte offsets in a record.
    let mut value_at = [usize::MAX; 3];
    let mut offset_at = [0usize; 3];
    let mut kinds = [Scalar::F32; 3];
    let (mut value, mut offset) = (0usize, 0usize);
    for (i, name) in h.fields.iter().enumerate() {
        if let Some(a) = ["x", "y", "z"].iter().position(|&n| n == name) {
            if h.counts[i] != 1 {
                return Err(malformed(format!("field {name} has COUNT {}", h.counts[i])));
            }
            value_at[a] = value;
            offset_at[a] = offset;
            kinds[a] = scalar(h.types[i], h.sizes[i])?;
        }
        // SIZE and COUNT are the file's: a wrapped sum would make a record too short for
        // the offsets above (a panic) or misread every point.
        value = value
            .checked_add(h.counts[i])
            .ok_or_else(|| malformed(format!("COUNT of field {name} overflows")))?;
        offset = h.sizes[i]
            .checked_mul(h.counts[i])
            .and_then(|b| offset.checked_add(b))
            .ok_or_else(|| malformed(format!("SIZE x COUNT of field {name} overflows")))?;
    }
    if value_at.contains(&usize::MAX) {
        return Err(malformed("FIELDS lack x, y or z"));
    }
    match h.data.as_str() {
        "ascii" => {
            let text =
                std::str::from_utf8(body).map_err(|_| malformed("ASCII body is not text"))?;
            let mut lines = text.lines().filter(|l| !l.trim().is_empty());
            let mut points = Vec::with_capacity(h.points.min(body.len()));
            for i in 0..h.points {
                let line = lines.next().ok_or_else(|| {
                    truncated(format!("{} points announced, {i} found", h.points))
                })?;
                let tok: Vec<&str> = line.split_whitespace().collect();
                if tok.len() < value {
                    return Err(malformed(format!(
                        "point {i} has {} values, expected {value}",
                        tok.len()
                    )));
                }
                points.push([
                    kinds[0].parse_ascii(F, tok[value_at[0]])?,
                    kinds[1].parse_ascii(F, tok[value_at[1]])?,
                    kinds[2].parse_ascii(F, tok[value_at[2]])?,
                ]);
            }
            Ok(points)
        }
        "binary" => {
            let record = offset;
            let need = record
                .checked_mul(h.points)
                .ok_or_else(|| malformed("POINTS x record size overflows"))?;
            if record == 0 || body.len() < need {
                return Err(truncated(format!(
                    "{} points of {record} bytes announced, body has {} bytes",
                    h.points,
                    body.len()
                )));
            }
            Ok(body[..need]
                .chunks_exact(record)
                .map(|r| {
                    let mut p = [0.0; 3];
                    for a in 0..3 {
                        let o = offset_at[a];
                        p[a] = kinds[a].read(&r[o..o + kinds[a].size()], false);
                    }
                    p
                })
                .collect())
        }
        other => Err(CloudIoError::Unsupported {
            format: F,
            what: format!("DATA {other}"),
        }),
    }
}

/// A PCD v0.7 file with `F 8` fields x, y, z.
pub fn encode(points: &[Point3], encoding: PcdEncoding) -> Vec<u8> {
    let n = points.len();
    let data = match encoding {
        PcdEncoding::Ascii => "ascii",
        PcdEncoding::Binary => "binary",
    };
    let mut out = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\n\
         TYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    )
    .into_bytes();
    match encoding {
        PcdEncoding::Ascii => push_ascii_xyz(&mut out, points),
        PcdEncoding::Binary => push_le_xyz(&mut out, points),
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn reads_pcl_style_files() {
        let ascii = b"# .PCD v.7 - Point Cloud Data file format\nVERSION .7\nFIELDS x y z rgb\n\
SIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n\
POINTS 2\nDATA ascii\n0.5 1 2 4.2108e+06\nnan nan nan 0\n";
        let p = parse(ascii).unwrap();
        assert_eq!(p[0], [0.5, 1.0, 2.0]);
        assert!(p[1][0].is_nan());

        // binary, organised 2x1 without POINTS, with a leading u8 field and float32 coords
        let mut b = b"VERSION 0.7\nFIELDS label x y z\nSIZE 1 4 4 4\nTYPE U F F F\nWIDTH 2\nHEIGHT 1\nDATA binary\n".to_vec();
        for (l, x, y, z) in [(1u8, 1.0f32, 2.0f32, 3.0f32), (2, -4.0, 5.5, 6.0)] {
            b.push(l);
            for v in [x, y, z] {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        assert_eq!(parse(&b).unwrap(), vec![[1.0, 2.0, 3.0], [-4.0, 5.5, 6.0]]);
    }

    #[test]
    fn bad_files_give_typed_errors() {
        assert!(matches!(parse(b""), Err(CloudIoError::Truncated { .. })));
        let good = encode(&[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], PcdEncoding::Binary);
        assert!(matches!(
            parse(&good[..good.len() - 1]),
            Err(CloudIoError::Truncated { .. })
        ));
        let comp = String::from_utf8_lossy(&good).replace("DATA binary", "DATA binary_compressed");
        assert!(matches!(
            parse(comp.as_bytes()),
            Err(CloudIoError::Unsupported { .. })
        ));
        let no_z = b"FIELDS x y\nSIZE 4 4\nTYPE F F\nPOINTS 0\nDATA ascii\n";
        assert!(matches!(parse(no_z), Err(CloudIoError::Malformed { .. })));
        let mismatch = b"FIELDS x y z\nSIZE 4 4\nTYPE F F F\nPOINTS 0\nDATA ascii\n";
        assert!(parse(mismatch).is_err());
        let bad_type = b"FIELDS x y z\nSIZE 3 4 4\nTYPE F F F\nPOINTS 1\nDATA binary\n";
        assert!(parse(bad_type).is_err());
        let short_ascii = b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 2\nDATA ascii\n1 2 3\n";
        assert!(matches!(
            parse(short_ascii),
            Err(CloudIoError::Truncated { .. })
        ));
        // SIZE x COUNT and the sum of COUNTs must not wrap: a wrapped record is too
        // short for the offsets (binary) or the value positions (ASCII).
        for (header, body) in [
            (
                "SIZE 4 4 4 18446744073709551608\nTYPE F F F U\nCOUNT 1 1 1 1\nPOINTS 2\nDATA binary\n",
                &[0u8; 64][..],
            ),
            (
                "SIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 4611686018427387904\nPOINTS 1\nDATA binary\n",
                &[0u8; 64][..],
            ),
            (
                "SIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 18446744073709551615\nPOINTS 1\nDATA ascii\n",
                b"1 2\n",
            ),
        ] {
            let mut file = format!("VERSION 0.7\nFIELDS x y z pad\n{header}").into_bytes();
            file.extend_from_slice(body);
            assert!(
                matches!(parse(&file), Err(CloudIoError::Malformed { .. })),
                "{header}"
            );
        }
        // A huge COUNT before z, without wrapping: ASCII lines are too short for it.
        let long = b"FIELDS pad x y z\nSIZE 1 4 4 4\nTYPE U F F F\nCOUNT 9223372036854775807 1 1 1\nPOINTS 1\nDATA ascii\n1 2 3 4\n";
        assert!(matches!(parse(long), Err(CloudIoError::Malformed { .. })));
        let junk_line = b"FIELDS x y z\nBOGUS 1\nDATA ascii\n";
        assert!(matches!(
            parse(junk_line),
            Err(CloudIoError::Malformed { .. })
        ));
    }

    proptest! {
        #[test]
        fn round_trips_exactly(pts in proptest::collection::vec(
            proptest::array::uniform3(-1e6f64..1e6), 0..50), ascii in any::<bool>()) {
            let enc = if ascii { PcdEncoding::Ascii } else { PcdEncoding::Binary };
            prop_assert_eq!(parse(&encode(&pts, enc)).unwrap(), pts);
        }

        #[test]
        fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = parse(&bytes);
            let mut framed = b"FIELDS x y z\nSIZE 4 8 2\nTYPE F F I\nPOINTS 5\nDATA binary\n".to_vec();
            framed.extend_from_slice(&bytes);
            let _ = parse(&framed);
            let mut framed = b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 5\nDATA ascii\n".to_vec();
            framed.extend_from_slice(&bytes);
            let _ = parse(&framed);
        }
    }
}
