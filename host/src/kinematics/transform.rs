//! Rigid transforms with fixed-size math (no allocation): rotation matrix and translation.
//!
//! `Transform` maps points of a child frame into its parent frame: `p_parent = R p + t`
//! (metres). Rotations from URDF `rpy` follow the URDF convention: fixed-axis roll about x,
//! then pitch about y, then yaw about z, i.e. `R = Rz(yaw) Ry(pitch) Rx(roll)`.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A 3-vector (metres, or a unit direction).
pub type Vec3 = [f64; 3];

/// A rigid transform `p -> R p + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Rotation, row-major.
    pub rotation: [[f64; 3]; 3],
    /// Translation (m).
    pub translation: Vec3,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

#[inline]
pub(crate) fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub(crate) fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn norm(a: Vec3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Determinant of a 3 × 3 matrix given by rows: `r0 · (r1 × r2)` (-1 for a reflection).
#[inline]
pub(crate) fn det3(m: &[Vec3; 3]) -> f64 {
    let [a, b, c] = *m;
    let bc = cross(b, c);
    a[0] * bc[0] + a[1] * bc[1] + a[2] * bc[2]
}

impl Transform {
    /// The identity.
    pub const IDENTITY: Self = Self {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// From URDF `xyz` (m) and `rpy` (rad).
    pub fn from_xyz_rpy(xyz: Vec3, rpy: Vec3) -> Self {
        let (sr, cr) = rpy[0].sin_cos();
        let (sp, cp) = rpy[1].sin_cos();
        let (sy, cy) = rpy[2].sin_cos();
        Self {
            rotation: [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ],
            translation: xyz,
        }
    }

    /// A rotation by `angle` (rad) about the unit `axis` (Rodrigues), no translation.
    #[inline]
    pub fn from_axis_angle(axis: Vec3, angle: f64) -> Self {
        let (s, c) = angle.sin_cos();
        let v = 1.0 - c;
        let [x, y, z] = axis;
        Self {
            rotation: [
                [c + x * x * v, x * y * v - z * s, x * z * v + y * s],
                [y * x * v + z * s, c + y * y * v, y * z * v - x * s],
                [z * x * v - y * s, z * y * v + x * s, c + z * z * v],
            ],
            translation: [0.0; 3],
        }
    }

    /// A pure translation (m).
    pub fn from_translation(t: Vec3) -> Self {
        Self {
            translation: t,
            ..Self::IDENTITY
        }
    }

    /// `self * other` (apply `other` first).
    #[inline]
    pub fn compose(&self, other: &Self) -> Self {
        let a = &self.rotation;
        let b = &other.rotation;
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
            }
        }
        Self {
            rotation: r,
            translation: self.transform_point(other.translation),
        }
    }

    /// `R p + t`.
    #[inline]
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        let r = &self.rotation;
        let t = &self.translation;
        [
            r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2] + t[0],
            r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2] + t[1],
            r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2] + t[2],
        ]
    }

    /// `R v` (directions).
    #[inline]
    pub fn rotate(&self, v: Vec3) -> Vec3 {
        let r = &self.rotation;
        [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ]
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Self {
        let r = &self.rotation;
        let rt = [
            [r[0][0], r[1][0], r[2][0]],
            [r[0][1], r[1][1], r[2][1]],
            [r[0][2], r[1][2], r[2][2]],
        ];
        let t = self.translation;
        let inv = Self {
            rotation: rt,
            translation: [0.0; 3],
        };
        let mt = inv.rotate(t);
        Self {
            rotation: rt,
            translation: [-mt[0], -mt[1], -mt[2]],
        }
    }

    /// As a nalgebra isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let r = &self.rotation;
        let m = Matrix3::new(
            r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
        );
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
        let t = self.translation;
        Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), rot)
    }

    /// From a nalgebra isometry.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        let m = iso.rotation.to_rotation_matrix();
        let m = m.matrix();
        let t: Vector3<f64> = iso.translation.vector;
        Self {
            rotation: [
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            ],
            translation: [t.x, t.y, t.z],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &Transform, b: &Transform) -> bool {
        (0..3).all(|i| {
            (a.translation[i] - b.translation[i]).abs() < 1e-12
                && (0..3).all(|j| (a.rotation[i][j] - b.rotation[i][j]).abs() < 1e-12)
        })
    }

    #[test]
    fn rpy_matches_nalgebra_euler_convention() {
        let t = Transform::from_xyz_rpy([0.1, 0.2, 0.3], [0.3, -0.7, 1.9]);
        let r = Rotation3::from_euler_angles(0.3, -0.7, 1.9);
        for i in 0..3 {
            for j in 0..3 {
                assert!((t.rotation[i][j] - r[(i, j)]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn compose_inverse_and_isometry_round_trip() {
        let a = Transform::from_xyz_rpy([0.1, -0.2, 0.3], [0.4, 0.5, -0.6]);
        let b = Transform::from_axis_angle([0.0, 0.6, 0.8], 1.1);
        assert!(close(&a.compose(&a.inverse()), &Transform::IDENTITY));
        let p = [0.3, 0.1, -0.5];
        let q1 = a.compose(&b).transform_point(p);
        let q2 = a.transform_point(b.transform_point(p));
        assert!(sub(q1, q2).iter().all(|v| v.abs() < 1e-12));
        assert!(close(&Transform::from_isometry(&a.to_isometry()), &a));
    }

    #[test]
    fn axis_angle_rotates_about_the_axis() {
        let r = Transform::from_axis_angle([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        let v = r.rotate([1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12);
        assert!((norm(cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])) - 1.0).abs() < 1e-15);
    }
}
