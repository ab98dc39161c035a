//! Object normals for the contact map: PCA over each point's k nearest object points
//! (itself included), the unit eigenvector of the covariance's smallest eigenvalue, its
//! sign arbitrary.

use super::ContactMap;
use crate::perception::Point3;
use crate::perception::error::FilterError;
use crate::perception::knn::knn_cell_size;

impl ContactMap {
    /// Unit normals of `points` by PCA over each point's `k` nearest (itself included),
    /// sign arbitrary; kept for [`Self::compute`].
    pub fn estimate_normals(
        &mut self,
        points: &[Point3],
        k: usize,
    ) -> Result<&[Point3], FilterError> {
        if k == 0 {
            return Err(FilterError::InvalidParameter {
                name: "contact normal_neighbors",
                reason: "must be at least 1".into(),
            });
        }
        self.normals.clear();
        self.normals.resize(points.len(), [0.0, 0.0, 1.0]);
        if points.is_empty() {
            return Ok(&self.normals);
        }
        let h = knn_cell_size(points, k, &mut self.probe);
        self.grid.build(points, h)?;
        let (grid, normals) = (&self.grid, &mut self.normals);
        self.knn.for_each(grid, k, |o, _, pos| {
            let inv = 1.0 / pos.len() as f64;
            let mut m = [0.0; 3];
            for &p in pos {
                let q = grid.point(p as usize);
                for a in 0..3 {
                    m[a] += q[a] * inv;
                }
            }
            let mut c = [[0.0; 3]; 3];
            for &p in pos {
                let q = grid.point(p as usize);
                let d = [q[0] - m[0], q[1] - m[1], q[2] - m[2]];
                for i in 0..3 {
                    for j in i..3 {
                        c[i][j] += d[i] * d[j] * inv;
                    }
                }
            }
            c[1][0] = c[0][1];
            c[2][0] = c[0][2];
            c[2][1] = c[1][2];
            normals[o as usize] = smallest_eigenvector(c);
        });
        Ok(&self.normals)
    }
}

/// Unit normal of a 3×3 symmetric covariance: the eigenvector of its smallest eigenvalue
/// (closed-form eigenvalues, eigenvector from cross products of the rows of `A − λI`).
fn smallest_eigenvector(a: [[f64; 3]; 3]) -> Point3 {
    // Scaled by a power of two near its largest entry (exact, and the eigenvectors do not
    // change): the cross products below are of fourth order in the entries and
    // overflowed to NaN normals for clouds of extent beyond about 10⁵⁰ (a review finding).
    let top = a.iter().flatten().fold(0.0f64, |m, &v| m.max(v.abs()));
    let a = if top > 0.0 && top.is_finite() {
        let m = 2f64.powi(-(top.log2().floor().clamp(-1000.0, 1000.0) as i32));
        a.map(|row| row.map(|v| v * m))
    } else {
        a
    };
    let (a00, a01, a02, a11, a12, a22) = (a[0][0], a[0][1], a[0][2], a[1][1], a[1][2], a[2][2]);
    let p1 = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    let p2 = (a00 - q).powi(2) + (a11 - q).powi(2) + (a22 - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    if p.is_nan() || p <= 1e-300 {
        return [0.0, 0.0, 1.0];
    }
    let b = |i: usize, j: usize| (a[i][j] - if i == j { q } else { 0.0 }) / p;
    let det = b(0, 0) * (b(1, 1) * b(2, 2) - b(1, 2) * b(2, 1))
        - b(0, 1) * (b(1, 0) * b(2, 2) - b(1, 2) * b(2, 0))
        + b(0, 2) * (b(1, 0) * b(2, 1) - b(1, 1) * b(2, 0));
    let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    // Eigenvalues q + 2p cos(phi + 2πk/3); the smallest is k = 1.
    let lambda = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    let r = [
        [a00 - lambda, a01, a02],
        [a01, a11 - lambda, a12],
        [a02, a12, a22 - lambda],
    ];
    let cross = |u: [f64; 3], v: [f64; 3]| {
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    };
    let mut best = [0.0, 0.0, 1.0];
    let mut best_n = 0.0;
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        let c = cross(r[i], r[j]);
        let n = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
        if n > best_n {
            best_n = n;
            best = c;
        }
    }
    if best_n.is_nan() || best_n <= 0.0 {
        // λ has multiplicity 2 or 3: any vector orthogonal to a non-zero row works.
        let row = r.iter().copied().find(|v| v.iter().any(|c| c.abs() > 0.0));
        return match row {
            Some(v) => {
                let c = cross(
                    v,
                    if v[0].abs() < 0.9 {
                        [1.0, 0.0, 0.0]
                    } else {
                        [0.0, 1.0, 0.0]
                    },
                );
                let n = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
                [c[0] / n, c[1] / n, c[2] / n]
            }
            None => [0.0, 0.0, 1.0],
        };
    }
    let n = best_n.sqrt();
    [best[0] / n, best[1] / n, best[2] / n]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvector_of_diagonal_and_degenerate_matrices() {
        let e = smallest_eigenvector([[3.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]]);
        assert!((e[1].abs() - 1.0).abs() < 1e-12);
        let e = smallest_eigenvector([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert!(((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) - 1.0).abs() < 1e-12);
        let e = smallest_eigenvector([[0.0; 3]; 3]);
        assert_eq!(e, [0.0, 0.0, 1.0]);
    }
}
