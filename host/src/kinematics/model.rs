//! Robot descriptions loaded from URDF (via `urdf-rs`) into a validated tree of links and
//! joints, with mesh references resolved to files.
//!
//! Units: metres, radians (URDF's). Mesh paths: `package://PKG/rest` is looked up in an
//! explicit package map first, then in every ancestor directory of the URDF file (as a
//! subdirectory `PKG`, or the ancestor itself when it is named `PKG`), then relative to the
//! URDF's directory; `file://` and plain relative paths are relative to the URDF's
//! directory. An unresolved mesh is kept as a reference and reported when it is loaded, so
//! that kinematics work without the mesh files. Every number read is checked at load
//! (finite origins, sizes not negative, ordered limits: `urdf_numbers.rs`), so a bad file
//! fails here, naming its link or joint, and not later as a NaN pose.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use super::error::KinematicsError;
use super::transform::{Transform, Vec3, norm};

/// Shape of one visual or collision element, in its own frame (metres).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Box with full side lengths, centred on the origin.
    Box {
        /// Side lengths x, y, z.
        size: Vec3,
    },
    /// Sphere centred on the origin.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// Cylinder along z, centred on the origin.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Length along z.
        length: f64,
    },
    /// Capsule along z (cylinder of `length` plus hemispheres), centred on the origin.
    Capsule {
        /// Radius.
        radius: f64,
        /// Length of the cylindrical part.
        length: f64,
    },
    /// Triangle mesh file.
    Mesh {
        /// The filename as written in the URDF.
        uri: String,
        /// The file it resolved to, if any.
        path: Option<PathBuf>,
        /// Per-axis scale.
        scale: Vec3,
    },
}

impl Shape {
    /// The URDF element's name: `box`, `sphere`, `cylinder`, `capsule` or `mesh`.
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Box { .. } => "box",
            Shape::Sphere { .. } => "sphere",
            Shape::Cylinder { .. } => "cylinder",
            Shape::Capsule { .. } => "capsule",
            Shape::Mesh { .. } => "mesh",
        }
    }
}

/// A shape placed in a link frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Shape frame in the link frame.
    pub origin: Transform,
    /// The shape.
    pub shape: Shape,
}

/// A rigid body.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// Link name.
    pub name: String,
    /// Visual geometry.
    pub visual: Vec<Geometry>,
    /// Collision geometry.
    pub collision: Vec<Geometry>,
}

/// Joint types this project supports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// No motion.
    Fixed,
    /// Rotation about the axis, within limits.
    Revolute,
    /// Rotation about the axis, unlimited.
    Continuous,
    /// Translation along the axis.
    Prismatic,
}

/// A joint between two links.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Joint name.
    pub name: String,
    /// Kind.
    pub kind: JointKind,
    /// Parent link index.
    pub parent: usize,
    /// Child link index.
    pub child: usize,
    /// Child frame at zero position, in the parent frame.
    pub origin: Transform,
    /// Unit axis in the child (joint) frame.
    pub axis: Vec3,
    /// Lower limit (rad or m; -inf if none).
    pub lower: f64,
    /// Upper limit (rad or m; +inf if none).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s), as declared.
    pub velocity: f64,
    /// Effort limit (N·m or N), as declared.
    pub effort: f64,
}

impl Joint {
    /// Whether the joint moves.
    pub fn is_movable(&self) -> bool {
        self.kind != JointKind::Fixed
    }
}

/// A validated kinematic tree.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    /// Robot name.
    pub name: String,
    /// Links (file order).
    pub links: Vec<Link>,
    /// Joints (file order).
    pub joints: Vec<Joint>,
    /// Index of the root link.
    pub root: usize,
}

/// Package name -> directory, for `package://` URIs.
pub type PackageMap = HashMap<String, PathBuf>;

fn resolve_mesh(uri: &str, base: Option<&Path>, packages: &PackageMap) -> Option<PathBuf> {
    let exists = |p: PathBuf| p.is_file().then_some(p);
    if let Some(rest) = uri.strip_prefix("package://") {
        let (pkg, tail) = rest.split_once('/')?;
        if let Some(p) = packages.get(pkg).and_then(|dir| exists(dir.join(tail))) {
            return Some(p);
        }
        let base = base?;
        for a in base.ancestors() {
            if let Some(p) = exists(a.join(pkg).join(tail)) {
                return Some(p);
            }
            if a.file_name().and_then(|n| n.to_str()) == Some(pkg)
                && let Some(p) = exists(a.join(tail))
            {
                return Some(p);
            }
        }
        return exists(base.join(tail));
    }
    let rel = uri.strip_prefix("file://").unwrap_or(uri);
    let p = Path::new(rel);
    if p.is_absolute() {
        return exists(p.to_path_buf());
    }
    exists(base?.join(p))
}

fn convert_geometry(
    g: &urdf_rs::Geometry,
    origin: &urdf_rs::Pose,
    base: Option<&Path>,
    packages: &PackageMap,
) -> Geometry {
    let shape = match g {
        urdf_rs::Geometry::Box { size } => Shape::Box { size: size.0 },
        urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
        urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => Shape::Mesh {
            uri: filename.clone(),
            path: resolve_mesh(filename, base, packages),
            scale: scale.as_ref().map_or([1.0; 3], |s| s.0),
        },
    };
    Geometry {
        origin: Transform::from_xyz_rpy(origin.xyz.0, origin.rpy.0),
        shape,
    }
}

impl RobotModel {
    /// Parses and validates URDF text; `base_dir` is where relative mesh paths start.
    pub fn from_urdf_str(
        text: &str,
        base_dir: Option<&Path>,
        packages: &PackageMap,
    ) -> Result<Self, KinematicsError> {
        let robot =
            urdf_rs::read_from_string(text).map_err(|e| KinematicsError::Urdf(e.to_string()))?;
        Self::from_urdf(&robot, base_dir, packages)
    }

    /// Reads a URDF file; meshes resolve relative to it.
    pub fn from_urdf_file(path: &Path, packages: &PackageMap) -> Result<Self, KinematicsError> {
        let text = std::fs::read_to_string(path).map_err(|source| KinematicsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_urdf_str(&text, path.parent(), packages)
    }

    fn from_urdf(
        robot: &urdf_rs::Robot,
        base: Option<&Path>,
        packages: &PackageMap,
    ) -> Result<Self, KinematicsError> {
        super::urdf_numbers::check(robot)?;
        let invalid = |m: String| KinematicsError::InvalidModel(m);
        let mut index = BTreeMap::new();
        let mut links = Vec::with_capacity(robot.links.len());
        for l in &robot.links {
            if index.insert(l.name.clone(), links.len()).is_some() {
                return Err(invalid(format!("duplicate link {:?}", l.name)));
            }
            links.push(Link {
                name: l.name.clone(),
                visual: l
                    .visual
                    .iter()
                    .map(|v| convert_geometry(&v.geometry, &v.origin, base, packages))
                    .collect(),
                collision: l
                    .collision
                    .iter()
                    .map(|c| convert_geometry(&c.geometry, &c.origin, base, packages))
                    .collect(),
            });
        }
        if links.is_empty() {
            return Err(invalid("no links".into()));
        }
        let mut has_parent = vec![false; links.len()];
        let mut names = std::collections::BTreeSet::new();
        let mut joints = Vec::with_capacity(robot.joints.len());
        for j in &robot.joints {
            if !names.insert(j.name.clone()) {
                return Err(invalid(format!("duplicate joint {:?}", j.name)));
            }
            let kind = match j.joint_type {
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                ref other => {
                    return Err(KinematicsError::UnsupportedJoint {
                        name: j.name.clone(),
                        kind: format!("{other:?}"),
                    });
                }
            };
            let link = |n: &str| {
                index
                    .get(n)
                    .copied()
                    .ok_or_else(|| invalid(format!("joint {:?} names unknown link {n:?}", j.name)))
            };
            let (parent, child) = (link(&j.parent.link)?, link(&j.child.link)?);
            if std::mem::replace(&mut has_parent[child], true) {
                return Err(invalid(format!(
                    "link {:?} has two parent joints",
                    j.child.link
                )));
            }
            let a = j.axis.xyz.0;
            let n = norm(a);
            if kind != JointKind::Fixed && !(n.is_finite() && n > 1e-9) {
                return Err(invalid(format!("joint {:?} has a zero axis", j.name)));
            }
            let axis = if n > 1e-9 {
                [a[0] / n, a[1] / n, a[2] / n]
            } else {
                [1.0, 0.0, 0.0]
            };
            let (lower, upper) = match kind {
                JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                _ => (j.limit.lower, j.limit.upper),
            };
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent,
                child,
                origin: Transform::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0),
                axis,
                lower,
                upper,
                velocity: j.limit.velocity,
                effort: j.limit.effort,
            });
        }
        let roots: Vec<usize> = (0..links.len()).filter(|&i| !has_parent[i]).collect();
        let [root] = roots[..] else {
            return Err(invalid(format!(
                "expected one root link, found {}",
                roots.len()
            )));
        };
        // One root and one parent per other link: it is a tree iff every link reaches the
        // root (no cycle among the non-root links).
        let parent_of: HashMap<usize, usize> = joints.iter().map(|j| (j.child, j.parent)).collect();
        for start in 0..links.len() {
            let (mut l, mut steps) = (start, 0);
            while let Some(&p) = parent_of.get(&l) {
                l = p;
                steps += 1;
                if steps > links.len() {
                    return Err(invalid(format!(
                        "cycle through link {:?}",
                        links[start].name
                    )));
                }
            }
        }
        Ok(Self {
            name: robot.name.clone(),
            links,
            joints,
            root,
        })
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Result<usize, KinematicsError> {
        self.links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| KinematicsError::UnknownLink(name.to_string()))
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Result<usize, KinematicsError> {
        self.joints
            .iter()
            .position(|j| j.name == name)
            .ok_or_else(|| KinematicsError::UnknownJoint(name.to_string()))
    }

    /// Names of the movable joints in file order.
    pub fn movable_joint_names(&self) -> Vec<&str> {
        self.joints
            .iter()
            .filter(|j| j.is_movable())
            .map(|j| j.name.as_str())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_LINK: &str = r#"<robot name="t">
      <link name="a"><visual><geometry><mesh filename="package://pkg/m.stl" scale="2 2 2"/></geometry></visual></link>
      <link name="b"><collision><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.01" length="0.2"/></geometry></collision></link>
      <joint name="j" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 2"/></joint>
    </robot>"#;

    #[test]
    fn parses_and_normalises() {
        let m = RobotModel::from_urdf_str(TWO_LINK, None, &PackageMap::new()).unwrap();
        assert_eq!(m.root, 0);
        assert_eq!(m.joints[0].axis, [0.0, 0.0, 1.0]);
        assert_eq!(m.joints[0].lower, f64::NEG_INFINITY);
        assert_eq!(m.movable_joint_names(), vec!["j"]);
        match &m.links[0].visual[0].shape {
            Shape::Mesh { path, scale, .. } => {
                assert!(path.is_none());
                assert_eq!(*scale, [2.0; 3]);
            }
            s => panic!("{s:?}"),
        }
        assert!(m.link_index("nope").is_err());
    }

    #[test]
    fn rejects_invalid_trees() {
        let p = PackageMap::new();
        let two_roots = r#"<robot name="t"><link name="a"/><link name="b"/></robot>"#;
        assert!(matches!(
            RobotModel::from_urdf_str(two_roots, None, &p),
            Err(KinematicsError::InvalidModel(_))
        ));
        let bad_link = r#"<robot name="t"><link name="a"/><joint name="j" type="fixed"><parent link="a"/><child link="zz"/></joint></robot>"#;
        assert!(RobotModel::from_urdf_str(bad_link, None, &p).is_err());
        let floating = r#"<robot name="t"><link name="a"/><link name="b"/><joint name="j" type="floating"><parent link="a"/><child link="b"/></joint></robot>"#;
        assert!(matches!(
            RobotModel::from_urdf_str(floating, None, &p),
            Err(KinematicsError::UnsupportedJoint { .. })
        ));
        let cycle = r#"<robot name="t"><link name="r"/><link name="a"/><link name="b"/>
          <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
          <joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#;
        assert!(RobotModel::from_urdf_str(cycle, None, &p).is_err());
        assert!(RobotModel::from_urdf_str("<robot", None, &p).is_err());
        assert!(RobotModel::from_urdf_str("", None, &p).is_err());
    }

    #[test]
    fn resolves_package_and_relative_mesh_paths() {
        let d = std::env::temp_dir().join(format!("dexmulti-urdf-{}", std::process::id()));
        let pkg = d.join("share/my_pkg");
        std::fs::create_dir_all(pkg.join("meshes")).unwrap();
        std::fs::create_dir_all(d.join("share/my_pkg/urdf")).unwrap();
        std::fs::write(pkg.join("meshes/m.stl"), b"x").unwrap();
        let base = pkg.join("urdf");
        let map = PackageMap::new();
        // the URDF directory's ancestor is named like the package
        assert_eq!(
            resolve_mesh("package://my_pkg/meshes/m.stl", Some(&base), &map),
            Some(pkg.join("meshes/m.stl"))
        );
        // a package directory inside an ancestor
        assert_eq!(
            resolve_mesh(
                "package://my_pkg/meshes/m.stl",
                Some(&d.join("share/x")),
                &map
            ),
            Some(pkg.join("meshes/m.stl"))
        );
        assert_eq!(
            resolve_mesh("../meshes/m.stl", Some(&base), &map),
            Some(base.join("../meshes/m.stl"))
        );
        let mut map = PackageMap::new();
        map.insert("other".into(), pkg.clone());
        assert_eq!(
            resolve_mesh("package://other/meshes/m.stl", None, &map),
            Some(pkg.join("meshes/m.stl"))
        );
        assert_eq!(resolve_mesh("missing.stl", Some(&base), &map), None);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
