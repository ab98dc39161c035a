//! The numbers of a URDF, checked once when a model is loaded.
//!
//! XML gives no types: `xyz="nan 0 0"`, `radius="-0.01"` or `lower="1" upper="-1"` parse
//! as well as good values do. A model holding one would fail far from the file, as a NaN
//! pose in forward kinematics, a hand cloud the contact map refuses, or a panic in a clamp
//! between inverted limits. So every number the project reads is checked here, and the
//! error names the link or joint, the element and the field.
//!
//! What must hold (metres, radians):
//! - every origin (`xyz`, `rpy`) of a visual, a collision and a joint is finite;
//! - box sizes, radii and lengths are finite and not negative (zero is allowed: a shape
//!   of no area is not sampled);
//! - mesh scales are finite (negative scales mirror a mesh, which URDFs use);
//! - revolute and prismatic limits are not NaN and `lower <= upper`; velocity and effort
//!   limits are not NaN and not negative.
//!
//! Axes are checked with the joint kinds in [`super::model`]. Inertials are not read.

use super::error::KinematicsError;

/// Checks every number [`super::model::RobotModel`] reads from `robot`.
pub(super) fn check(robot: &urdf_rs::Robot) -> Result<(), KinematicsError> {
    for link in &robot.links {
        let element = |kind: &str, i: usize, origin, geometry| {
            let at = || format!("link {:?} {kind} {i}", link.name);
            check_pose(origin, &at)?;
            check_geometry(geometry, &at)
        };
        for (i, v) in link.visual.iter().enumerate() {
            element("visual", i, &v.origin, &v.geometry)?;
        }
        for (i, c) in link.collision.iter().enumerate() {
            element("collision", i, &c.origin, &c.geometry)?;
        }
    }
    for joint in &robot.joints {
        let at = || format!("joint {:?}", joint.name);
        check_pose(&joint.origin, &at)?;
        if matches!(
            joint.joint_type,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
        ) {
            let l = &joint.limit;
            if l.lower.is_nan() || l.upper.is_nan() || l.lower > l.upper {
                return Err(invalid(
                    &at,
                    format!("limits lower {} and upper {}", l.lower, l.upper),
                    "lower <= upper, neither NaN",
                ));
            }
            not_negative(&at, "limit velocity", l.velocity)?;
            not_negative(&at, "limit effort", l.effort)?;
        }
    }
    Ok(())
}

fn check_pose(pose: &urdf_rs::Pose, at: &dyn Fn() -> String) -> Result<(), KinematicsError> {
    finite3(at, "origin xyz", pose.xyz.0)?;
    finite3(at, "origin rpy", pose.rpy.0)
}

fn check_geometry(g: &urdf_rs::Geometry, at: &dyn Fn() -> String) -> Result<(), KinematicsError> {
    match g {
        urdf_rs::Geometry::Box { size } => {
            for v in size.0 {
                not_negative(at, "box size", v)?;
            }
            Ok(())
        }
        urdf_rs::Geometry::Sphere { radius } => not_negative(at, "sphere radius", *radius),
        urdf_rs::Geometry::Cylinder { radius, length } => {
            not_negative(at, "cylinder radius", *radius)?;
            not_negative(at, "cylinder length", *length)
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            not_negative(at, "capsule radius", *radius)?;
            not_negative(at, "capsule length", *length)
        }
        urdf_rs::Geometry::Mesh { scale, .. } => match scale {
            Some(s) => finite3(at, "mesh scale", s.0),
            None => Ok(()),
        },
    }
}

fn finite3(at: &dyn Fn() -> String, field: &str, v: [f64; 3]) -> Result<(), KinematicsError> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(invalid(
            at,
            format!("{field} {} {} {}", v[0], v[1], v[2]),
            "finite",
        ))
    }
}

fn not_negative(at: &dyn Fn() -> String, field: &str, v: f64) -> Result<(), KinematicsError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(at, format!("{field} {v}"), "finite and >= 0"))
    }
}

fn invalid(at: &dyn Fn() -> String, what: String, must: &str) -> KinematicsError {
    KinematicsError::InvalidModel(format!("{}: {what} (must be {must})", at()))
}

#[cfg(test)]
mod tests {
    use crate::kinematics::KinematicsError;
    use crate::kinematics::model::{PackageMap, RobotModel};

    /// A two-link model with `visual` as link a's visual and `joint` inside the joint.
    fn model(visual: &str, joint: &str) -> Result<RobotModel, KinematicsError> {
        let text = format!(
            r#"<robot name="t">
              <link name="a"><visual>{visual}</visual></link>
              <link name="b"/>
              <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
                <axis xyz="0 0 1"/>{joint}</joint>
            </robot>"#
        );
        RobotModel::from_urdf_str(&text, None, &PackageMap::new())
    }

    const SPHERE: &str = r#"<geometry><sphere radius="0.01"/></geometry>"#;
    const LIMIT: &str = r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"#;

    fn message(r: Result<RobotModel, KinematicsError>) -> String {
        match r {
            Err(KinematicsError::InvalidModel(m)) => m,
            other => panic!("expected an invalid model, got {other:?}"),
        }
    }

    #[test]
    fn good_numbers_load() {
        model(SPHERE, LIMIT).unwrap();
        // Zero sizes, equal limits and mirrored meshes are legitimate.
        model(
            r#"<geometry><box size="0 0.1 0.1"/></geometry>"#,
            r#"<limit lower="0" upper="0" effort="0" velocity="0"/>"#,
        )
        .unwrap();
        model(
            r#"<geometry><mesh filename="m.stl" scale="-1 1 1"/></geometry>"#,
            LIMIT,
        )
        .unwrap();
    }

    #[test]
    fn non_finite_origins_name_their_element() {
        let m = message(model(&format!(r#"<origin xyz="0 NaN 0"/>{SPHERE}"#), LIMIT));
        assert!(
            m.contains(r#"link "a" visual 0: origin xyz 0 NaN 0"#),
            "{m}"
        );
        let m = message(model(&format!(r#"<origin rpy="0 0 inf"/>{SPHERE}"#), LIMIT));
        assert!(m.contains("origin rpy 0 0 inf (must be finite)"), "{m}");
        let m = message(model(
            SPHERE,
            &format!(r#"<origin xyz="-inf 0 0"/>{LIMIT}"#),
        ));
        assert!(m.contains(r#"joint "j": origin xyz -inf 0 0"#), "{m}");
    }

    #[test]
    fn negative_or_non_finite_sizes_are_refused() {
        for (shape, field) in [
            (r#"<sphere radius="-0.01"/>"#, "sphere radius -0.01"),
            (r#"<box size="0.1 nan 0.1"/>"#, "box size NaN"),
            (
                r#"<cylinder radius="0.01" length="-1"/>"#,
                "cylinder length -1",
            ),
            (
                r#"<capsule radius="inf" length="1"/>"#,
                "capsule radius inf",
            ),
            (
                r#"<mesh filename="m.stl" scale="1 NaN 1"/>"#,
                "mesh scale 1 NaN 1",
            ),
        ] {
            let m = message(model(&format!("<geometry>{shape}</geometry>"), LIMIT));
            assert!(m.starts_with(r#"link "a" visual 0: "#), "{m}");
            assert!(m.contains(field), "{shape}: {m}");
        }
    }

    #[test]
    fn inverted_or_nan_limits_are_refused() {
        for limit in [
            r#"<limit lower="1" upper="-1" effort="1" velocity="1"/>"#,
            r#"<limit lower="NaN" upper="1" effort="1" velocity="1"/>"#,
        ] {
            let m = message(model(SPHERE, limit));
            assert!(m.contains(r#"joint "j": limits lower"#), "{m}");
            assert!(m.contains("must be lower <= upper"), "{m}");
        }
        let m = message(model(
            SPHERE,
            r#"<limit lower="-1" upper="1" effort="1" velocity="-2"/>"#,
        ));
        assert!(
            m.contains("limit velocity -2 (must be finite and >= 0)"),
            "{m}"
        );
        let m = message(model(
            SPHERE,
            r#"<limit lower="-1" upper="1" effort="NaN" velocity="1"/>"#,
        ));
        assert!(m.contains("limit effort NaN"), "{m}");
    }

    #[test]
    fn the_shipped_models_pass() {
        use crate::kinematics::models;
        models::allegro_right().unwrap();
        models::leap_right().unwrap();
        models::xarm7().unwrap();
    }
}
