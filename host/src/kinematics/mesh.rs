//! Triangle meshes of robot links: STL (binary and ASCII) and Wavefront OBJ.
//!
//! Units are those of the file (robot description meshes are in metres; a URDF `<mesh
//! scale>` is applied by the caller). STL files are told apart by size, not by their first
//! bytes: some binary STLs start with "solid" (the Allegro tips), so a file is binary iff its
//! length is `84 + 50 n` with `n` its triangle count. OBJ `v` lines may carry a vertex colour
//! after x y z (the LEAP collision tips); faces may be polygons (fan-triangulated) with
//! `v/vt/vn` references and negative indices; other statements are ignored.

use std::path::{Path, PathBuf};

use super::transform::{Vec3, cross, norm, sub};

/// Why a mesh could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read.
    #[error("cannot read mesh {path}: {source}")]
    Io {
        /// File path.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The file is not a valid mesh of its format.
    #[error("malformed {format} mesh: {reason}")]
    Malformed {
        /// "stl" or "obj".
        format: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The extension is not `.stl` or `.obj` (case-insensitive).
    #[error("unsupported mesh format of {path} (expected .stl or .obj)")]
    UnsupportedFormat {
        /// File path.
        path: PathBuf,
    },
}

/// An indexed triangle mesh.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<Vec3>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// Corner positions of triangle `i`.
    #[inline]
    pub fn corners(&self, i: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[i];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// Area of triangle `i`.
    pub fn triangle_area(&self, i: usize) -> f64 {
        let [a, b, c] = self.corners(i);
        0.5 * norm(cross(sub(b, a), sub(c, a)))
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|i| self.triangle_area(i))
            .sum()
    }

    /// Multiplies every vertex by `scale` per axis.
    pub fn scale(&mut self, scale: Vec3) {
        for v in &mut self.vertices {
            for a in 0..3 {
                v[a] *= scale[a];
            }
        }
    }
}

fn malformed(format: &'static str, reason: impl Into<String>) -> MeshError {
    MeshError::Malformed {
        format,
        reason: reason.into(),
    }
}

/// Loads an `.stl` or `.obj` file.
pub fn load_mesh(path: &Path) -> Result<TriMesh, MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    match ext.as_deref() {
        Some("stl") => parse_stl(&bytes),
        Some("obj") => parse_obj(&bytes),
        _ => Err(MeshError::UnsupportedFormat {
            path: path.to_path_buf(),
        }),
    }
}

/// Parses an STL file, binary or ASCII (decided by size).
pub fn parse_stl(bytes: &[u8]) -> Result<TriMesh, MeshError> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if n.checked_mul(50).and_then(|b| b.checked_add(84)) == Some(bytes.len()) {
            return parse_binary_stl(&bytes[84..], n);
        }
    }
    let text = std::str::from_utf8(bytes)
        .map_err(|_| malformed("stl", "neither a binary STL (size mismatch) nor ASCII text"))?;
    if !text.trim_start().starts_with("solid") {
        return Err(malformed(
            "stl",
            "neither a binary STL (size mismatch) nor ASCII \"solid\"",
        ));
    }
    parse_ascii_stl(text)
}

fn parse_binary_stl(body: &[u8], n: usize) -> Result<TriMesh, MeshError> {
    // As for ASCII files: a mesh without triangles has no surface to sample.
    if n == 0 {
        return Err(malformed("stl", "no facets (binary, count 0)"));
    }
    let mut mesh = TriMesh {
        vertices: Vec::with_capacity(3 * n),
        triangles: Vec::with_capacity(n),
    };
    for rec in body.chunks_exact(50) {
        // 12 bytes of normal, then three vertices of 3 f32, then a u16 attribute.
        let f = |o: usize| {
            f64::from(f32::from_le_bytes([
                rec[o],
                rec[o + 1],
                rec[o + 2],
                rec[o + 3],
            ]))
        };
        let base = mesh.vertices.len() as u32;
        for v in 0..3 {
            let o = 12 + 12 * v;
            let p = [f(o), f(o + 4), f(o + 8)];
            if !p.iter().all(|c| c.is_finite()) {
                return Err(malformed("stl", "non-finite vertex"));
            }
            mesh.vertices.push(p);
        }
        mesh.triangles.push([base, base + 1, base + 2]);
    }
    Ok(mesh)
}

fn parse_ascii_stl(text: &str) -> Result<TriMesh, MeshError> {
    let mut mesh = TriMesh::default();
    let mut pending: Vec<Vec3> = Vec::with_capacity(3);
    for line in text.lines() {
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("vertex") => {
                let mut p = [0.0; 3];
                for c in &mut p {
                    let t = tok
                        .next()
                        .ok_or_else(|| malformed("stl", "short vertex line"))?;
                    *c = t
                        .parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| malformed("stl", format!("bad coordinate {t:?}")))?;
                }
                pending.push(p);
            }
            Some("endloop") => {
                // Polygon loops are fan-triangulated.
                if pending.len() < 3 {
                    return Err(malformed("stl", "facet with fewer than 3 vertices"));
                }
                let base = mesh.vertices.len() as u32;
                mesh.vertices.append(&mut pending);
                let m = mesh.vertices.len() as u32 - base;
                for i in 1..m - 1 {
                    mesh.triangles.push([base, base + i, base + i + 1]);
                }
            }
            _ => {}
        }
    }
    if mesh.triangles.is_empty() {
        return Err(malformed("stl", "no facets"));
    }
    Ok(mesh)
}

/// Parses a Wavefront OBJ file (geometry only).
pub fn parse_obj(bytes: &[u8]) -> Result<TriMesh, MeshError> {
    let text = std::str::from_utf8(bytes).map_err(|_| malformed("obj", "not UTF-8 text"))?;
    let mut mesh = TriMesh::default();
    let mut face: Vec<u32> = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("v") => {
                let mut p = [0.0; 3];
                for c in &mut p {
                    let t = tok.next().ok_or_else(|| {
                        malformed("obj", format!("line {}: short vertex", ln + 1))
                    })?;
                    *c = t
                        .parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| {
                            malformed("obj", format!("line {}: bad coordinate {t:?}", ln + 1))
                        })?;
                }
                // Anything after x y z (w, or r g b colours) is ignored.
                mesh.vertices.push(p);
            }
            Some("f") => {
                face.clear();
                for t in tok {
                    let first = t.split('/').next().unwrap_or(t);
                    let i: i64 = first.parse().map_err(|_| {
                        malformed("obj", format!("line {}: bad face index {t:?}", ln + 1))
                    })?;
                    let nv = mesh.vertices.len() as i64;
                    let idx = if i > 0 { i - 1 } else { nv + i };
                    if i == 0 || idx < 0 || idx >= nv {
                        return Err(malformed(
                            "obj",
                            format!("line {}: face index {i} out of range", ln + 1),
                        ));
                    }
                    face.push(idx as u32);
                }
                if face.len() < 3 {
                    return Err(malformed(
                        "obj",
                        format!("line {}: face with < 3 vertices", ln + 1),
                    ));
                }
                for i in 1..face.len() - 1 {
                    mesh.triangles.push([face[0], face[i], face[i + 1]]);
                }
            }
            _ => {}
        }
    }
    if mesh.triangles.is_empty() {
        return Err(malformed("obj", "no faces"));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn binary_stl(header: &[u8], tris: &[[Vec3; 3]]) -> Vec<u8> {
        let mut b = vec![0u8; 80];
        b[..header.len()].copy_from_slice(header);
        b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
        for t in tris {
            b.extend_from_slice(&[0u8; 12]);
            for v in t {
                for c in v {
                    b.extend_from_slice(&(*c as f32).to_le_bytes());
                }
            }
            b.extend_from_slice(&[0, 0]);
        }
        b
    }

    #[test]
    fn binary_stl_starting_with_solid_is_binary() {
        let tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let b = binary_stl(b"solid but actually binary", &[tri, tri]);
        let m = parse_stl(&b).unwrap();
        assert_eq!(m.triangles.len(), 2);
        assert!((m.area() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ascii_stl_and_errors() {
        let s = "solid t\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 2 0 0\n   vertex 0 2 0\n  endloop\n endfacet\nendsolid t\n";
        let m = parse_stl(s.as_bytes()).unwrap();
        assert!((m.area() - 2.0).abs() < 1e-12);
        assert!(parse_stl(b"garbage").is_err());
        assert!(parse_stl(b"solid x\nendsolid x\n").is_err());
        assert!(parse_stl(b"solid x\nvertex 1 2\n").is_err());
        let tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let b = binary_stl(b"bin", &[tri]);
        assert!(parse_stl(&b[..b.len() - 1]).is_err(), "truncated binary");
        // 84 bytes with a count of 0 is a well-formed binary file without a surface.
        let empty = binary_stl(b"bin", &[]);
        assert_eq!(empty.len(), 84);
        let err = parse_stl(&empty).unwrap_err().to_string();
        assert!(err.contains("no facets"), "{err}");
    }

    #[test]
    fn obj_with_colours_polygons_and_negative_indices() {
        let s = "mtllib a.mtl\no x\nv 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nusemtl m\nf 1//1 2//1 3//1 4//1\nf -4 -3 -1\n";
        let m = parse_obj(s.as_bytes()).unwrap();
        assert_eq!(m.vertices.len(), 4);
        assert_eq!(m.triangles.len(), 3);
        assert!((m.area() - 1.5).abs() < 1e-12);
        assert!(parse_obj(b"v 0 0 0\nf 1 2 3\n").is_err());
        assert!(parse_obj(b"v 0 0\n").is_err());
        assert!(parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n").is_err());
        assert!(parse_obj(b"# nothing\n").is_err());
    }

    #[test]
    fn vendor_meshes_load_when_present() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/models");
        let tip = root.join("allegro_hand_right_v4/meshes/link_3.0_tip.STL");
        if !tip.is_file() {
            eprintln!("SKIP: {} not found", tip.display());
            return;
        }
        let m = load_mesh(&tip).unwrap();
        assert_eq!(m.triangles.len(), 306);
        let obj = load_mesh(&root.join("leap_hand_right/meshes/collision/white_tip.obj")).unwrap();
        assert!(!obj.triangles.is_empty());
        assert!(load_mesh(&root.join("xarm7/LICENSE")).is_err());
    }

    proptest! {
        #[test]
        fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = parse_stl(&bytes);
            let _ = parse_obj(&bytes);
        }
    }
}
