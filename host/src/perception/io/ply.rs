//! Stanford PLY: ASCII, binary little-endian and binary big-endian bodies.
//!
//! Reads the `x`, `y`, `z` properties of the `vertex` element, whatever their scalar type,
//! and ignores every other property (normals, colours) and element (faces). Elements before
//! `vertex` are parsed through, list properties included. Writes `double` coordinates.

use super::{CloudIoError, Scalar, next_line, push_ascii_xyz, push_le_xyz};
use crate::perception::Point3;

const F: &str = "ply";

/// Body encoding of a written PLY file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyEncoding {
    /// `format ascii 1.0`.
    Ascii,
    /// `format binary_little_endian 1.0`.
    BinaryLittleEndian,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Body {
    Ascii,
    Binary { big_endian: bool },
}

#[derive(Debug, Clone)]
enum Property {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<(String, Property)>,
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

fn scalar(name: &str) -> Result<Scalar, CloudIoError> {
    Ok(match name {
        "char" | "int8" => Scalar::I8,
        "uchar" | "uint8" => Scalar::U8,
        "short" | "int16" => Scalar::I16,
        "ushort" | "uint16" => Scalar::U16,
        "int" | "int32" => Scalar::I32,
        "uint" | "uint32" => Scalar::U32,
        "float" | "float32" => Scalar::F32,
        "double" | "float64" => Scalar::F64,
        _ => return Err(malformed(format!("unknown property type {name:?}"))),
    })
}

fn parse_header(bytes: &[u8]) -> Result<(Body, Vec<Element>, &[u8]), CloudIoError> {
    let mut rest = bytes;
    let line_of = |rest: &mut &[u8]| -> Result<String, CloudIoError> {
        let (line, tail) =
            next_line(F, rest)?.ok_or_else(|| truncated("header has no end_header"))?;
        *rest = tail;
        Ok(line.trim().to_string())
    };
    if line_of(&mut rest)? != "ply" {
        return Err(malformed("first line is not \"ply\""));
    }
    let mut body = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let line = line_of(&mut rest)?;
        let tok: Vec<&str> = line.split_whitespace().collect();
        match tok.as_slice() {
            ["end_header"] => break,
            [] | ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, _version] => {
                body = Some(match *f {
                    "ascii" => Body::Ascii,
                    "binary_little_endian" => Body::Binary { big_endian: false },
                    "binary_big_endian" => Body::Binary { big_endian: true },
                    _ => return Err(malformed(format!("unknown format {f:?}"))),
                });
            }
            ["element", name, count] => elements.push(Element {
                name: (*name).to_string(),
                count: count
                    .parse()
                    .map_err(|_| malformed(format!("element count {count:?}")))?,
                props: Vec::new(),
            }),
            ["property", "list", c, i, name] => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| malformed("property before any element"))?;
                el.props.push((
                    (*name).to_string(),
                    Property::List {
                        count: scalar(c)?,
                        item: scalar(i)?,
                    },
                ));
            }
            ["property", ty, name] => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| malformed("property before any element"))?;
                el.props
                    .push(((*name).to_string(), Property::Scalar(scalar(ty)?)));
            }
            _ => return Err(malformed(format!("unexpected header line {line:?}"))),
        }
    }
    let body = body.ok_or_else(|| malformed("no format line"))?;
    Ok((body, elements, rest))
}

/// Sequential reader over a PLY body.
struct Reader<'a> {
    body: Body,
    bytes: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    /// The next value, of type `ty`. In ASCII bodies a value that is `read` (x, y, z, a
    /// list's length) must fit its type; a skipped one need only be a number, as some
    /// writers print integer colours as `255.0`.
    fn value(&mut self, ty: Scalar, read: bool) -> Result<f64, CloudIoError> {
        match self.body {
            Body::Ascii => {
                let b = self.bytes;
                let mut i = self.pos;
                while i < b.len() && b[i].is_ascii_whitespace() {
                    i += 1;
                }
                let start = i;
                while i < b.len() && !b[i].is_ascii_whitespace() {
                    i += 1;
                }
                if start == i {
                    return Err(truncated("ASCII body ends early"));
                }
                self.pos = i;
                let tok = std::str::from_utf8(&b[start..i])
                    .map_err(|_| malformed("ASCII body is not text"))?;
                if read {
                    ty.parse_ascii(F, tok)
                } else {
                    super::parse_f64(F, tok)
                }
            }
            Body::Binary { big_endian } => {
                let end = self.pos + ty.size();
                let b = self
                    .bytes
                    .get(self.pos..end)
                    .ok_or_else(|| truncated("binary body ends early"))?;
                self.pos = end;
                Ok(ty.read(b, big_endian))
            }
        }
    }

    fn property(&mut self, p: &Property, read: bool) -> Result<f64, CloudIoError> {
        match p {
            Property::Scalar(t) => self.value(*t, read),
            Property::List { count, item } => {
                let n = self.value(*count, true)?;
                if !(n >= 0.0 && n.fract() == 0.0 && n <= 1e9) {
                    return Err(malformed(format!("bad list length {n}")));
                }
                for _ in 0..n as usize {
                    self.value(*item, false)?;
                }
                Ok(f64::NAN)
            }
        }
    }
}

/// Points of the `vertex` element of a PLY file.
pub fn parse(bytes: &[u8]) -> Result<Vec<Point3>, CloudIoError> {
    let (body, elements, data) = parse_header(bytes)?;
    let mut r = Reader {
        body,
        bytes: data,
        pos: 0,
    };
    for el in &elements {
        if el.name != "vertex" {
            for _ in 0..el.count {
                for (_, p) in &el.props {
                    r.property(p, false)?;
                }
            }
            continue;
        }
        let find = |axis: &str| {
            el.props
                .iter()
                .position(|(n, p)| n == axis && matches!(p, Property::Scalar(_)))
                .ok_or_else(|| malformed(format!("vertex has no scalar property {axis}")))
        };
        let ix = [find("x")?, find("y")?, find("z")?];
        // Each vertex occupies at least one byte: reject absurd counts before allocating.
        if el.count > data.len() {
            return Err(truncated(format!(
                "{} vertices announced, body has {} bytes",
                el.count,
                data.len()
            )));
        }
        let mut points = Vec::with_capacity(el.count);
        let mut row = vec![0.0; el.props.len()];
        for _ in 0..el.count {
            for (i, (slot, (_, p))) in row.iter_mut().zip(&el.props).enumerate() {
                *slot = r.property(p, ix.contains(&i))?;
            }
            points.push([row[ix[0]], row[ix[1]], row[ix[2]]]);
        }
        return Ok(points);
    }
    Err(malformed("no vertex element"))
}

/// A PLY file with one `vertex` element of `double` x, y, z.
pub fn encode(points: &[Point3], encoding: PlyEncoding) -> Vec<u8> {
    let fmt = match encoding {
        PlyEncoding::Ascii => "ascii",
        PlyEncoding::BinaryLittleEndian => "binary_little_endian",
    };
    let mut out = format!(
        "ply\nformat {fmt} 1.0\ncomment written by dexmulti\nelement vertex {}\n\
         property double x\nproperty double y\nproperty double z\nend_header\n",
        points.len()
    )
    .into_bytes();
    match encoding {
        PlyEncoding::Ascii => push_ascii_xyz(&mut out, points),
        PlyEncoding::BinaryLittleEndian => push_le_xyz(&mut out, points),
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn reads_foreign_layouts() {
        // float32 big-endian vertices with colours, after a face-less "camera" element.
        let mut b = b"ply\r\nformat binary_big_endian 1.0\r\ncomment x\r\nelement camera 1\r\n\
property list uchar int ids\r\nelement vertex 2\r\nproperty float x\r\nproperty uchar red\r\n\
property float y\r\nproperty float z\r\nelement face 0\r\nproperty list uchar int vertex_indices\r\n\
end_header\r\n"
            .to_vec();
        b.push(2);
        b.extend_from_slice(&7i32.to_be_bytes());
        b.extend_from_slice(&8i32.to_be_bytes());
        for (x, y, z) in [(1.0f32, 2.0f32, 3.0f32), (-1.5, 0.25, 8.0)] {
            b.extend_from_slice(&x.to_be_bytes());
            b.push(200);
            b.extend_from_slice(&y.to_be_bytes());
            b.extend_from_slice(&z.to_be_bytes());
        }
        assert_eq!(parse(&b).unwrap(), vec![[1.0, 2.0, 3.0], [-1.5, 0.25, 8.0]]);
        let ascii = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty int z\nproperty double y\n\
property double x\nproperty list uchar float extra\nend_header\n1 2 3 2 0.5 0.5\n4 5 6 0\n";
        assert_eq!(
            parse(ascii).unwrap(),
            vec![[3.0, 2.0, 1.0], [6.0, 5.0, 4.0]]
        );
    }

    #[test]
    fn bad_files_give_typed_errors() {
        assert!(matches!(parse(b""), Err(CloudIoError::Truncated { .. })));
        assert!(matches!(
            parse(b"plx\nend_header\n"),
            Err(CloudIoError::Malformed { .. })
        ));
        let good = encode(&[[1.0, 2.0, 3.0]], PlyEncoding::BinaryLittleEndian);
        assert!(matches!(
            parse(&good[..good.len() - 3]),
            Err(CloudIoError::Truncated { .. })
        ));
        let no_z = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n";
        assert!(matches!(parse(no_z), Err(CloudIoError::Malformed { .. })));
        let bad_num = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 zz\n";
        assert!(matches!(
            parse(bad_num),
            Err(CloudIoError::Malformed { .. })
        ));
        let huge = b"ply\nformat binary_little_endian 1.0\nelement vertex 99999999999\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
        assert!(matches!(parse(huge), Err(CloudIoError::Truncated { .. })));
        let bad_type = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n";
        assert!(parse(bad_type).is_err());
        // ASCII values of integer properties must be integers of the property's range.
        let ints = |body: &str| {
            format!(
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty uchar x\nproperty char y\nproperty ushort z\nproperty uchar red\nend_header\n{body}\n"
            )
        };
        assert_eq!(
            parse(ints("255 -128 65535 7").as_bytes()).unwrap(),
            vec![[255.0, -128.0, 65535.0]]
        );
        // A property that is skipped need only be a number (colours written as 255.0).
        assert_eq!(
            parse(ints("1 2 3 255.0").as_bytes()).unwrap(),
            vec![[1.0, 2.0, 3.0]]
        );
        for (body, says) in [
            ("300 0 0 0", "\"300\" is not a uint8 value (0..=255)"),
            ("0 -129 0 0", "\"-129\" is not a int8 value"),
            ("0 0 2.7 0", "\"2.7\" is not a uint16 value"),
        ] {
            let e = parse(ints(body).as_bytes()).unwrap_err();
            assert!(
                matches!(e, CloudIoError::Malformed { .. }) && e.to_string().contains(says),
                "{body}: {e}"
            );
        }
    }

    proptest! {
        #[test]
        fn round_trips_exactly(pts in proptest::collection::vec(
            proptest::array::uniform3(-1e6f64..1e6), 0..50), ascii in any::<bool>()) {
            let enc = if ascii { PlyEncoding::Ascii } else { PlyEncoding::BinaryLittleEndian };
            prop_assert_eq!(parse(&encode(&pts, enc)).unwrap(), pts);
        }

        #[test]
        fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = parse(&bytes);
            let mut framed = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty list uchar double x\nproperty float y\nproperty float z\nend_header\n".to_vec();
            framed.extend_from_slice(&bytes);
            let _ = parse(&framed);
        }
    }
}
