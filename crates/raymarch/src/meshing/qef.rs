//! The quadric error function of dual contouring: the point nearest, in the
//! least-squares sense, to the tangent planes at a cell's edge crossings.
//! Solved about the crossings' mass point with a truncated pseudo-inverse, so
//! that a flat or nearly flat piece keeps its vertex near the mass point and
//! an edge or a corner (two or three independent normals) snaps onto it
//! (Ju, Losasso, Schaefer and Warren, *Dual contouring of Hermite data*, 2002;
//! Lindstrom's truncation, 2000). [`Qef`] diagonalises once and solves at two
//! truncations: [`TRUNCATE`] for the fallback vertex clamped into its cell,
//! [`TRUNCATE_FREE`] for the free one (`cells`).

use glam::{DMat3, DVec3, Vec3};

/// Eigenvalues below this fraction of the largest are dropped for the
/// fallback vertex, the one clamped into its cell.
pub const TRUNCATE: f64 = 0.02;

/// Eigenvalues below this fraction of the largest are dropped for the free
/// vertex, the one that may leave its cell (`cells::REACH`). Beside a crease
/// junction (a box edge entering a sphere) a cell has few crossings on one of
/// the three surfaces, so the third eigenvalue is small, 0.1 % to 2 % of the
/// largest: kept, the three planes meet at the junction; dropped, the vertex
/// stays on the edge and cuts the corner. On a smooth surface the second
/// eigenvalue is about (cell ÷ radius of curvature)², under 0.1 % from about
/// 30 cells across a radius, so it is dropped and the vertex keeps to the
/// mass point's plane.
pub const TRUNCATE_FREE: f64 = 0.001;

/// The quadric of a cell's crossings: the normal equations AᵀA x = Aᵀb of
/// the tangent planes, about the crossings' mass point, diagonalised once so
/// that it can be solved at several truncations.
pub struct Qef {
    mass: DVec3,
    values: DVec3,
    vectors: DMat3,
    atb: DVec3,
}

impl Qef {
    /// The quadric of the planes through `points` with unit `normals`.
    pub fn new(points: &[Vec3], normals: &[Vec3]) -> Qef {
        let mass = points.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / points.len() as f64;
        let mut ata = DMat3::ZERO;
        let mut atb = DVec3::ZERO;
        for (p, n) in points.iter().zip(normals) {
            let n = n.as_dvec3();
            ata += DMat3::from_cols(n * n.x, n * n.y, n * n.z);
            atb += n * n.dot(p.as_dvec3() - mass);
        }
        let (values, vectors) = eigen(ata);
        Qef {
            mass,
            values,
            vectors,
            atb,
        }
    }

    /// The minimiser nearest the mass point, eigenvalues under `truncate`
    /// times the largest dropped (a truncated pseudo-inverse).
    pub fn minimiser(&self, truncate: f64) -> Vec3 {
        let top = self.values.max_element();
        let mut x = DVec3::ZERO;
        if top > 0.0 {
            for i in 0..3 {
                if self.values[i] > truncate * top {
                    let v = self.vectors.col(i);
                    x += v * (v.dot(self.atb) / self.values[i]);
                }
            }
        }
        (self.mass + x).as_vec3()
    }
}

/// The QEF minimiser for planes through `points` with unit `normals`, about
/// their mass point, at the fallback's truncation [`TRUNCATE`].
pub fn solve(points: &[Vec3], normals: &[Vec3]) -> Vec3 {
    Qef::new(points, normals).minimiser(TRUNCATE)
}

/// Eigenvalues and eigenvectors (columns) of a symmetric 3×3 matrix, by cyclic Jacobi rotations.
pub fn eigen(a: DMat3) -> (DVec3, DMat3) {
    let mut a = a.to_cols_array_2d();
    let mut v = DMat3::IDENTITY.to_cols_array_2d();
    for _ in 0..16 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off < 1e-14 * (a[0][0].abs() + a[1][1].abs() + a[2][2].abs()) + 1e-300 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            // Rotate to zero a[p][q] (Numerical Recipes §11.1).
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let (c, s) = (1.0 / (t * t + 1.0).sqrt(), t / (t * t + 1.0).sqrt());
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            a[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
            a[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    // `v` holds the eigenvectors as its inner arrays' columns: v[k][i] is
    // component k of eigenvector i.
    let vecs = DMat3::from_cols(
        DVec3::new(v[0][0], v[1][0], v[2][0]),
        DVec3::new(v[0][1], v[1][1], v[2][1]),
        DVec3::new(v[0][2], v[1][2], v[2][2]),
    );
    (DVec3::new(a[0][0], a[1][1], a[2][2]), vecs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_reconstructs_the_matrix() {
        let m = DMat3::from_cols_array(&[4.0, 1.0, 0.5, 1.0, 3.0, -0.2, 0.5, -0.2, 1.0]);
        let (l, v) = eigen(m);
        let back = v * DMat3::from_diagonal(l) * v.transpose();
        assert!((back - m).to_cols_array().iter().all(|x| x.abs() < 1e-9), "{back:?}");
    }

    #[test]
    fn three_planes_meet_at_the_corner() {
        let c = Vec3::new(0.3, -0.2, 0.1);
        let pts = [
            c + Vec3::new(0.0, 0.1, 0.05),
            c + Vec3::new(0.07, 0.0, 0.02),
            c + Vec3::new(0.04, 0.03, 0.0),
        ];
        let x = solve(&pts, &[Vec3::X, Vec3::Y, Vec3::Z]);
        assert!((x - c).length() < 1e-5, "{x}");
    }

    #[test]
    fn one_plane_keeps_the_mass_point_on_it() {
        let pts = [
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.5),
            Vec3::new(0.5, 1.0, 1.0),
        ];
        let x = solve(&pts, &[Vec3::Y; 3]);
        assert!((x - Vec3::new(0.5, 1.0, 0.5)).length() < 1e-5, "{x}");
    }
}
