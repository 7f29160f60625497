//! Checks of a triangle mesh, independent of how it was made: every edge
//! shared by exactly two triangles that run it in opposite directions, every
//! vertex's triangles one fan, no degenerate triangle; and its enclosed
//! volume and area.

use super::IndexedMesh;
use glam::Vec3;

/// What [`check`] found; all zero for a closed, oriented 2-manifold.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MeshCheck {
    /// Edges with one triangle.
    pub open_edges: usize,
    /// Edges with more than two triangles.
    pub crowded_edges: usize,
    /// Edges whose two triangles run them the same way.
    pub misoriented_edges: usize,
    /// Vertices whose triangles form more than one fan (or none closed).
    pub pinched_vertices: usize,
    /// Triangles of zero area (relative to their longest edge), or with a repeated vertex.
    pub degenerate_triangles: usize,
}

impl MeshCheck {
    /// True for a watertight, consistently wound 2-manifold without degenerate triangles.
    pub fn is_watertight_manifold(&self) -> bool {
        *self == MeshCheck::default()
    }
}

/// Checks `mesh`'s topology and triangles.
pub fn check(mesh: &IndexedMesh) -> MeshCheck {
    let mut out = MeshCheck::default();
    let mut edges: Vec<(u64, bool)> = Vec::with_capacity(mesh.triangles.len() * 3);
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edges.push(((a.min(b) as u64) << 32 | a.max(b) as u64, a < b));
        }
        let p = t.map(|i| mesh.positions[i as usize]);
        let longest = (p[1] - p[0])
            .length_squared()
            .max((p[2] - p[1]).length_squared())
            .max((p[0] - p[2]).length_squared());
        let twice_area = (p[1] - p[0]).cross(p[2] - p[0]).length();
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || !(twice_area > 1e-7 * longest) {
            out.degenerate_triangles += 1;
        }
    }
    edges.sort_unstable();
    for run in edges.chunk_by(|x, y| x.0 == y.0) {
        match run.len() {
            1 => out.open_edges += 1,
            2 if run[0].1 == run[1].1 => out.misoriented_edges += 1,
            2 => {}
            _ => out.crowded_edges += 1,
        }
    }
    drop(edges);
    out.pinched_vertices = pinched_vertices(mesh);
    out
}

/// Vertices whose link (the opposite edges of their triangles) is not one cycle.
fn pinched_vertices(mesh: &IndexedMesh) -> usize {
    let n = mesh.positions.len();
    let mut start = vec![0u32; n + 1];
    for t in &mesh.triangles {
        for &v in t {
            start[v as usize + 1] += 1;
        }
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut link = vec![(0u32, 0u32); mesh.triangles.len() * 3];
    for t in &mesh.triangles {
        for k in 0..3 {
            let v = t[k] as usize;
            link[fill[v] as usize] = (t[(k + 1) % 3], t[(k + 2) % 3]);
            fill[v] += 1;
        }
    }
    let mut pinched = 0;
    for v in 0..n {
        let ring = &mut link[start[v] as usize..start[v + 1] as usize];
        if ring.is_empty() {
            continue;
        }
        ring.sort_unstable();
        // Follow next-of from the first edge: a single cycle visits every edge once.
        let mut at = ring[0].1;
        let mut steps = 1;
        let mut ok = ring.windows(2).all(|w| w[0].0 != w[1].0);
        while ok && at != ring[0].0 && steps <= ring.len() {
            match ring.binary_search_by_key(&at, |e| e.0) {
                Ok(i) => at = ring[i].1,
                Err(_) => ok = false,
            }
            steps += 1;
        }
        if !ok || at != ring[0].0 || steps != ring.len() {
            pinched += 1;
        }
    }
    pinched
}

impl IndexedMesh {
    /// The volume enclosed (by the divergence theorem; exact for a closed mesh).
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize].as_dvec3());
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// The total area of the triangles.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize].as_dvec3());
                (b - a).cross(c - a).length() * 0.5
            })
            .sum()
    }

    /// The triangles' corners.
    pub fn corners(&self, t: usize) -> [Vec3; 3] {
        self.triangles[t].map(|i| self.positions[i as usize])
    }
}
