//! The hand as a point cloud (method step 2): each link's surface is sampled once, in the
//! link frame (area-weighted, seeded), and the samples are moved by forward kinematics
//! every frame into a preallocated buffer (root frame, metres).
//!
//! Primitives (box, sphere, cylinder, capsule) are sampled uniformly on their surface;
//! meshes are sampled uniformly by area over their triangles. A link's points are shared
//! among its shapes in proportion to their areas.

use std::collections::HashMap;
use std::path::PathBuf;

use super::error::KinematicsError;
use super::mesh::{TriMesh, load_mesh};
use super::model::{Geometry, RobotModel, Shape};
use super::transform::{Transform, Vec3};
use super::tree::KinematicTree;
use crate::rng::Rng;

/// Which geometry of the links to sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeometrySet {
    /// `<visual>` elements (meshes on vendor models, as CordViP and DexPoint use).
    Visual,
    /// `<collision>` elements.
    Collision,
}

/// Sampled hand surface.
#[derive(Debug, Clone)]
pub struct HandPointCloud {
    /// Pose index of each sample's link.
    link_of: Vec<u32>,
    /// Samples in their link frames.
    local: Vec<Vec3>,
    /// Samples in the root frame after the last update.
    world: Vec<Vec3>,
}

/// A shape ready for sampling: placement, area and (for meshes) the loaded triangles with
/// their cumulative areas.
struct Prepared<'m> {
    origin: Transform,
    shape: &'m Shape,
    area: f64,
    mesh: Option<(TriMesh, Vec<f64>)>,
}

fn prepare<'m>(
    g: &'m Geometry,
    link: &str,
    cache: &mut HashMap<PathBuf, TriMesh>,
) -> Result<Prepared<'m>, KinematicsError> {
    use std::f64::consts::PI;
    let (area, mesh) = match &g.shape {
        Shape::Box { size: [x, y, z] } => (2.0 * (x * y + y * z + x * z), None),
        Shape::Sphere { radius: r } => (4.0 * PI * r * r, None),
        Shape::Cylinder {
            radius: r,
            length: l,
        } => (2.0 * PI * r * l + 2.0 * PI * r * r, None),
        Shape::Capsule {
            radius: r,
            length: l,
        } => (2.0 * PI * r * l + 4.0 * PI * r * r, None),
        Shape::Mesh { uri, path, scale } => {
            let path = path.as_ref().ok_or_else(|| KinematicsError::MeshNotFound {
                link: link.to_string(),
                uri: uri.clone(),
            })?;
            let mut m = match cache.get(path) {
                Some(m) => m.clone(),
                None => {
                    let m = load_mesh(path)?;
                    cache.insert(path.clone(), m.clone());
                    m
                }
            };
            m.scale(*scale);
            let mut cum = Vec::with_capacity(m.triangles.len());
            let mut total = 0.0;
            for i in 0..m.triangles.len() {
                total += m.triangle_area(i);
                cum.push(total);
            }
            (total, Some((m, cum)))
        }
    };
    // Sizes are finite (checked at load), but a mesh's coordinates or a primitive's size
    // can be large enough for the area to overflow, which would break the area weights.
    if !area.is_finite() {
        return Err(KinematicsError::InvalidModel(format!(
            "link {link:?}: a {} of surface area {area} m² (coordinates too large to sample)",
            g.shape.kind()
        )));
    }
    Ok(Prepared {
        origin: g.origin,
        shape: &g.shape,
        area,
        mesh,
    })
}

/// A uniform point on the surface of a prepared shape, in the shape frame.
fn sample_shape(p: &Prepared<'_>, rng: &mut Rng) -> Vec3 {
    use std::f64::consts::TAU;
    match p.shape {
        Shape::Box { size: [x, y, z] } => {
            let (ax, ay, az) = (y * z, x * z, x * y);
            let pick = rng.next_f64() * (ax + ay + az);
            let sign = if rng.next_f64() < 0.5 { -0.5 } else { 0.5 };
            let (u, v) = (rng.next_f64() - 0.5, rng.next_f64() - 0.5);
            if pick < ax {
                [sign * x, u * y, v * z]
            } else if pick < ax + ay {
                [u * x, sign * y, v * z]
            } else {
                [u * x, v * y, sign * z]
            }
        }
        Shape::Sphere { radius } => unit_sphere(rng).map(|c| c * radius),
        Shape::Cylinder {
            radius: r,
            length: l,
        } => {
            let lateral = r * l;
            if rng.next_f64() * (lateral + r * r) < lateral {
                let (s, c) = (rng.next_f64() * TAU).sin_cos();
                [r * c, r * s, (rng.next_f64() - 0.5) * l]
            } else {
                let rr = r * rng.next_f64().sqrt();
                let (s, c) = (rng.next_f64() * TAU).sin_cos();
                let z = if rng.next_f64() < 0.5 {
                    -0.5 * l
                } else {
                    0.5 * l
                };
                [rr * c, rr * s, z]
            }
        }
        Shape::Capsule {
            radius: r,
            length: l,
        } => {
            let lateral = 2.0 * r * l;
            if rng.next_f64() * (lateral + 4.0 * r * r) < lateral {
                let (s, c) = (rng.next_f64() * TAU).sin_cos();
                [r * c, r * s, (rng.next_f64() - 0.5) * l]
            } else {
                let [x, y, z] = unit_sphere(rng);
                let shift = if z >= 0.0 { 0.5 * l } else { -0.5 * l };
                [x * r, y * r, z * r + shift]
            }
        }
        Shape::Mesh { .. } => {
            let Some((m, cum)) = &p.mesh else {
                return [0.0; 3];
            };
            let total = cum.last().copied().unwrap_or(0.0);
            let t = cum
                .partition_point(|&c| c < rng.next_f64() * total)
                .min(m.triangles.len().saturating_sub(1));
            let [a, b, c] = m.corners(t);
            let r1 = rng.next_f64().sqrt();
            let r2 = rng.next_f64();
            let (wa, wb, wc) = (1.0 - r1, r1 * (1.0 - r2), r1 * r2);
            [
                wa * a[0] + wb * b[0] + wc * c[0],
                wa * a[1] + wb * b[1] + wc * c[1],
                wa * a[2] + wb * b[2] + wc * c[2],
            ]
        }
    }
}

fn unit_sphere(rng: &mut Rng) -> Vec3 {
    loop {
        let v = [rng.normal(), rng.normal(), rng.normal()];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 1e-12 {
            return v.map(|c| c / n);
        }
    }
}

impl HandPointCloud {
    /// Samples `points_per_link` points on every link with geometry (or only on `links`, by
    /// name), with a generator seeded by `seed`. Meshes are loaded once each.
    pub fn sample(
        model: &RobotModel,
        tree: &KinematicTree,
        set: GeometrySet,
        points_per_link: usize,
        seed: u64,
        links: Option<&[&str]>,
    ) -> Result<Self, KinematicsError> {
        if let Some(names) = links {
            for n in names {
                model.link_index(n)?;
            }
        }
        let mut rng = Rng::seed_from_u64(seed);
        let mut cache = HashMap::new();
        let mut out = Self {
            link_of: Vec::new(),
            local: Vec::new(),
            world: Vec::new(),
        };
        for link in &model.links {
            if links.is_some_and(|names| !names.contains(&link.name.as_str())) {
                continue;
            }
            let geoms = match set {
                GeometrySet::Visual => &link.visual,
                GeometrySet::Collision => &link.collision,
            };
            let prepared = geoms
                .iter()
                .map(|g| prepare(g, &link.name, &mut cache))
                .collect::<Result<Vec<_>, _>>()?;
            let total: f64 = prepared.iter().map(|p| p.area).sum();
            if prepared.is_empty() || total.is_nan() || total <= 0.0 {
                continue;
            }
            let pose_index = tree.link_index(&link.name)? as u32;
            for _ in 0..points_per_link {
                let mut pick = rng.next_f64() * total;
                let mut chosen = &prepared[prepared.len() - 1];
                for p in &prepared {
                    if pick < p.area {
                        chosen = p;
                        break;
                    }
                    pick -= p.area;
                }
                let local = chosen
                    .origin
                    .transform_point(sample_shape(chosen, &mut rng));
                out.link_of.push(pose_index);
                out.local.push(local);
            }
        }
        out.world = out.local.clone();
        Ok(out)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.local.len()
    }

    /// Whether no link had geometry.
    pub fn is_empty(&self) -> bool {
        self.local.is_empty()
    }

    /// Moves the samples by the link poses of [`KinematicTree::forward`] and returns them
    /// (root frame). Allocation-free.
    pub fn update(&mut self, poses: &[Transform]) -> Result<&[Vec3], KinematicsError> {
        if let Some(&bad) = self.link_of.iter().find(|&&l| l as usize >= poses.len()) {
            return Err(KinematicsError::WrongSize {
                expected: bad as usize + 1,
                got: poses.len(),
            });
        }
        for ((w, p), &l) in self.world.iter_mut().zip(&self.local).zip(&self.link_of) {
            *w = poses[l as usize].transform_point(*p);
        }
        Ok(&self.world)
    }

    /// The points of the last update.
    pub fn points(&self) -> &[Vec3] {
        &self.world
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::model::PackageMap;

    const SHAPES: &str = r#"<robot name="s">
      <link name="a"><visual><geometry><box size="0.1 0.2 0.3"/></geometry></visual></link>
      <link name="b"><visual><origin xyz="0 0 1"/><geometry><sphere radius="0.05"/></geometry></visual>
                     <visual><geometry><cylinder radius="0.02" length="0.1"/></geometry></visual></link>
      <link name="c"><visual><geometry><capsule radius="0.03" length="0.2"/></geometry></visual></link>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="k" type="fixed"><parent link="a"/><child link="c"/></joint>
    </robot>"#;

    #[test]
    fn samples_lie_on_the_surfaces_and_follow_the_links() {
        let m = RobotModel::from_urdf_str(SHAPES, None, &PackageMap::new()).unwrap();
        let t = KinematicTree::from_model(&m).unwrap();
        let mut h = HandPointCloud::sample(&m, &t, GeometrySet::Visual, 500, 1, None).unwrap();
        assert_eq!(h.len(), 1500);
        let mut poses = t.pose_buffer();
        t.forward(&[std::f64::consts::FRAC_PI_2], &mut poses)
            .unwrap();
        let pts = h.update(&poses).unwrap().to_vec();
        // link a: box surface (one coordinate at half size)
        for p in &pts[..500] {
            let on = (p[0].abs() - 0.05).abs() < 1e-12
                || (p[1].abs() - 0.1).abs() < 1e-12
                || (p[2].abs() - 0.15).abs() < 1e-12;
            assert!(on && p[0].abs() <= 0.05 + 1e-12);
        }
        // link b is at (1, 0, 0): sphere of r 5 cm around (1, 0, 1), or the cylinder
        let mut on_sphere = 0;
        for p in &pts[500..1000] {
            let d = ((p[0] - 1.0).powi(2) + p[1].powi(2) + (p[2] - 1.0).powi(2)).sqrt();
            if (d - 0.05).abs() < 1e-9 {
                on_sphere += 1;
            } else {
                let r = ((p[0] - 1.0).powi(2) + p[1].powi(2)).sqrt();
                assert!(p[2].abs() <= 0.05 + 1e-12 && r <= 0.02 + 1e-12);
            }
        }
        // area ratio sphere : cylinder with caps = 0.0314 : 0.0151, i.e. 67.5 %
        assert!((300..376).contains(&on_sphere), "{on_sphere}");
        // link c: capsule
        for p in &pts[1000..] {
            let z = p[2].clamp(-0.1, 0.1);
            let d = (p[0].powi(2) + p[1].powi(2) + (p[2] - z).powi(2)).sqrt();
            assert!((d - 0.03).abs() < 1e-9);
        }
        // seeded: same seed, same samples
        let h2 = HandPointCloud::sample(&m, &t, GeometrySet::Visual, 500, 1, None).unwrap();
        assert_eq!(h2.local, h.local);
        let h3 = HandPointCloud::sample(&m, &t, GeometrySet::Visual, 10, 1, Some(&["c"])).unwrap();
        assert_eq!(h3.len(), 10);
        assert!(HandPointCloud::sample(&m, &t, GeometrySet::Visual, 10, 1, Some(&["zz"])).is_err());
        assert!(h.update(&poses[..1]).is_err());
    }

    #[test]
    fn unresolved_mesh_is_a_clear_error() {
        let text = r#"<robot name="s"><link name="a"><visual><geometry><mesh filename="nowhere.stl"/></geometry></visual></link></robot>"#;
        let m = RobotModel::from_urdf_str(text, None, &PackageMap::new()).unwrap();
        let t = KinematicTree::from_model(&m).unwrap();
        assert!(matches!(
            HandPointCloud::sample(&m, &t, GeometrySet::Visual, 10, 0, None),
            Err(KinematicsError::MeshNotFound { .. })
        ));
        // collision set is empty: no points, no error
        let h = HandPointCloud::sample(&m, &t, GeometrySet::Collision, 10, 0, None).unwrap();
        assert!(h.is_empty());
    }

    #[test]
    fn an_overflowing_area_is_an_error_not_nan_weights() {
        // Finite sizes whose area overflows f64: the weights would be inf and NaN.
        let text = r#"<robot name="s"><link name="a"><visual><geometry><box size="1e200 1e200 1"/></geometry></visual></link></robot>"#;
        let m = RobotModel::from_urdf_str(text, None, &PackageMap::new()).unwrap();
        let t = KinematicTree::from_model(&m).unwrap();
        let err = HandPointCloud::sample(&m, &t, GeometrySet::Visual, 10, 0, None).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains(r#"link "a": a box of surface area inf"#),
            "{msg}"
        );
        // The same through a mesh file: an ASCII STL with coordinates near f64's limit.
        let dir = std::env::temp_dir().join(format!("dexmulti-area-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let stl = "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1e300 0 0\nvertex 0 1e300 0\nendloop\nendfacet\nendsolid s\n";
        std::fs::write(dir.join("big.stl"), stl).unwrap();
        let text = r#"<robot name="s"><link name="a"><visual><geometry><mesh filename="big.stl"/></geometry></visual></link></robot>"#;
        let m = RobotModel::from_urdf_str(text, Some(&dir), &PackageMap::new()).unwrap();
        let t = KinematicTree::from_model(&m).unwrap();
        let msg = HandPointCloud::sample(&m, &t, GeometrySet::Visual, 10, 0, None)
            .unwrap_err()
            .to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(msg.contains("a mesh of surface area inf"), "{msg}");
    }
}
