//! Triangle meshes as distance fields: OBJ and glTF loading, a triangle BVH
//! for the nearest-triangle query, and the sign from angle-weighted
//! pseudo-normals.
//!
//! A [`TriMesh`] is built once (welded, checked, its BVH built) and shared
//! by [`std::sync::Arc`] between the SDF tree and the compiled scene, which
//! evaluates it through its `MESH` node.
//!
//! ```
//! use raymarch::mesh::{SignMethod, TriMesh};
//! use glam::{Vec3, Vec3A};
//! // A tetrahedron, counter-clockwise seen from outside.
//! let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
//! let t = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
//! let m = TriMesh::new(p, t, "tetra").unwrap();
//! assert_eq!(m.sign_method(), SignMethod::PseudoNormal);
//! assert!(m.distance(Vec3::splat(0.1)) < 0.0);
//! assert!((m.distance(Vec3::new(0.2, 0.2, -1.0)) - 1.0).abs() < 1e-6);
//! ```

mod bvh;
mod gltf;
mod normals;
mod obj;
mod paths;
mod sign;
mod triangle;
mod wide;

#[cfg(test)]
mod tests;

pub use bvh::{MeshBvh, MeshBvhNode};
pub use normals::{CornerNormals, Shading, CREASE_DEGREES};
pub use paths::{resolve, Escape};
pub use sign::{PseudoNormals, Topology};
pub use triangle::{closest_point_triangle, Triangle};
pub use wide::WideBvh;

use crate::geom::Aabb;
use glam::{Vec3, Vec3A};
use std::path::{Path, PathBuf};

/// What a reader gives: positions, triangles, and per triangle the file's
/// corner normals (zero where a face has none; empty when the file has none).
type Soup = (Vec<Vec3>, Vec<[u32; 3]>, Vec<[Vec3; 3]>);

/// Most triangles a mesh may have.
pub const MAX_TRIANGLES: usize = 10_000_000;

/// Most vertices a mesh may have (OBJ `v` lines; glTF positions, counted
/// once per instance).
pub const MAX_VERTICES: usize = 30_000_000;

/// Largest mesh file, and largest glTF buffer file, read (1 GiB).
pub const MAX_FILE_BYTES: u64 = 1 << 30;

/// Largest magnitude of a vertex coordinate (after a glTF's node
/// transforms): the bound on every number in a scene file
/// ([`crate::scene::MAX_MAGNITUDE`]). The closest-point formulas multiply
/// four lengths, so this keeps them far from `f32` overflow even for query
/// points 1e12 away (a scene point at 1e6 under a mesh scale of 1e-6).
pub const MAX_COORDINATE: f32 = 1e6;

/// The limits a mesh is loaded under: [`MAX_TRIANGLES`], [`MAX_VERTICES`]
/// and [`MAX_FILE_BYTES`] by default. Exceeding one is an error that says
/// which; the OBJ reader checks the counts line by line before tobj
/// allocates, the glTF reader before reading each primitive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshLimits {
    /// Most triangles.
    pub triangles: usize,
    /// Most vertices.
    pub vertices: usize,
    /// Most bytes in the mesh file, and in each glTF buffer file.
    pub file_bytes: u64,
}

impl Default for MeshLimits {
    fn default() -> MeshLimits {
        MeshLimits {
            triangles: MAX_TRIANGLES,
            vertices: MAX_VERTICES,
            file_bytes: MAX_FILE_BYTES,
        }
    }
}

/// `s`, or its first and last `keep` characters if it is long: error
/// messages quote the input (serde's `invalid type: string "..."`, an OBJ
/// word), which can be megabytes.
fn clip(s: &str, keep: usize) -> String {
    let n = s.chars().count();
    if n <= 3 * keep {
        return s.to_string();
    }
    let head: String = s.chars().take(keep).collect();
    let tail: String = s.chars().skip(n - keep).collect();
    format!("{head}[... {} characters ...]{tail}", n - 2 * keep)
}

/// Reads a whole file of at most `limit` bytes.
fn read_limited(path: &Path, limit: u64) -> Result<Vec<u8>, MeshError> {
    use std::io::Read;
    let io = |error| MeshError::Io {
        file: path.to_path_buf(),
        error,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let size = f.metadata().map_err(io)?.len();
    let too_large = |size: u64| MeshError::Format {
        file: path.to_path_buf(),
        message: format!("the file is {size} bytes, more than the limit of {limit} bytes"),
    };
    if size > limit {
        return Err(too_large(size));
    }
    let mut bytes = Vec::with_capacity(size as usize);
    f.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// How the sign of a mesh's distance is decided.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SignMethod {
    /// Angle-weighted pseudo-normals (Bærentzen & Aanæs 2005) of the
    /// closest feature: exact for closed, consistently oriented, manifold meshes.
    PseudoNormal,
    /// The mesh is open or non-manifold: the distance is unsigned (a thin
    /// sheet with no inside).
    #[default]
    Unsigned,
}

impl std::fmt::Display for SignMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(match self {
            SignMethod::PseudoNormal => "angle-weighted pseudo-normals (closed mesh)",
            SignMethod::Unsigned => "unsigned (open or non-manifold mesh)",
        })
    }
}

/// Why a mesh could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read.
    #[error("cannot read mesh {}: {error}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The cause.
        error: std::io::Error,
    },
    /// The file is not a valid mesh of its format.
    #[error("{}: {message}", file.display())]
    Format {
        /// The file.
        file: PathBuf,
        /// What is wrong, with the line where known (`line 12: ...`).
        message: String,
    },
    /// The mesh's data is unusable.
    #[error("{name}: {message}")]
    Invalid {
        /// The mesh's name (its file).
        name: String,
        /// What is wrong.
        message: String,
    },
}

/// The closest point of a mesh to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    /// Squared distance.
    pub dist2: f32,
    /// The closest point.
    pub point: Vec3,
    /// The triangle (in the mesh's BVH order).
    pub tri: u32,
    /// The feature of the triangle it lies on: 0..3 vertex, 3..6 edge
    /// (ab, bc, ca), 6 the face.
    pub feature: u8,
}

/// A triangle mesh ready for distance queries.
pub struct TriMesh {
    name: String,
    /// Welded vertex positions.
    positions: Vec<Vec3>,
    /// Triangles, in BVH leaf order.
    tris: Vec<[u32; 3]>,
    /// The triangles' distance records, in BVH leaf order.
    triangles: Vec<Triangle>,
    /// The binary BVH (the GPU's layout).
    bvh: MeshBvh,
    /// Its four-wide collapse, which the CPU queries.
    wide: WideBvh,
    topology: Topology,
    /// The triangles' corner normals for smooth shading, in BVH leaf order.
    corners: Vec<CornerNormals>,
    /// Whether some of them came from the file.
    file_normals: bool,
    bounds: Aabb,
    degenerate: usize,
}

impl std::fmt::Debug for TriMesh {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.debug_struct("TriMesh")
            .field("name", &self.name)
            .field("triangles", &self.tris.len())
            .field("vertices", &self.positions.len())
            .field("sign", &self.topology.sign)
            .finish()
    }
}

impl PartialEq for TriMesh {
    fn eq(&self, o: &TriMesh) -> bool {
        std::ptr::eq(self, o) || (self.positions == o.positions && self.tris == o.tris && self.corners == o.corners)
    }
}

/// Welds vertices with bit-identical positions; returns the new positions
/// and triangles.
fn weld(positions: &[Vec3], tris: &[[u32; 3]]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut map = std::collections::HashMap::with_capacity(positions.len());
    let mut out = Vec::with_capacity(positions.len());
    let remap: Vec<u32> = positions
        .iter()
        .map(|p| {
            let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
            *map.entry(key).or_insert_with(|| {
                out.push(*p);
                out.len() as u32 - 1
            })
        })
        .collect();
    let tris = tris.iter().map(|t| t.map(|i| remap[i as usize])).collect();
    (out, tris)
}

impl TriMesh {
    /// Builds a mesh from positions and triangles (counter-clockwise seen
    /// from outside). Welds identical positions, drops degenerate
    /// (zero or tiny area) triangles, builds the BVH and the pseudo-normals.
    /// Its corner normals for smooth shading are area-weighted with a crease
    /// angle ([`CREASE_DEGREES`]).
    pub fn new(positions: Vec<Vec3>, tris: Vec<[u32; 3]>, name: impl Into<String>) -> Result<TriMesh, MeshError> {
        TriMesh::new_limited((positions, tris, Vec::new()), name.into(), &MeshLimits::default())
    }

    /// [`TriMesh::new`] with the normals at each triangle's corners, as a
    /// file gives them (`normals[i]` for `tris[i]`; a triangle with a zero
    /// or non-finite one gets computed normals instead).
    pub fn with_normals(
        positions: Vec<Vec3>,
        tris: Vec<[u32; 3]>,
        normals: Vec<[Vec3; 3]>,
        name: impl Into<String>,
    ) -> Result<TriMesh, MeshError> {
        if normals.len() != tris.len() {
            return Err(MeshError::Invalid {
                name: name.into(),
                message: format!("{} triangles but {} triangles' normals", tris.len(), normals.len()),
            });
        }
        TriMesh::new_limited((positions, tris, normals), name.into(), &MeshLimits::default())
    }

    /// [`TriMesh::new`] under `limits`.
    fn new_limited(soup: Soup, name: String, limits: &MeshLimits) -> Result<TriMesh, MeshError> {
        let (positions, tris, normals) = soup;
        let invalid = |message: String| MeshError::Invalid {
            name: name.clone(),
            message,
        };
        if tris.is_empty() {
            return Err(invalid("the mesh has no triangles".into()));
        }
        if tris.len() > limits.triangles {
            return Err(invalid(format!(
                "the mesh has {} triangles, more than the limit of {}",
                tris.len(),
                limits.triangles
            )));
        }
        if positions.len() > limits.vertices {
            return Err(invalid(format!(
                "the mesh has {} vertices, more than the limit of {}",
                positions.len(),
                limits.vertices
            )));
        }
        if let Some((i, t)) = tris
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&v| v as usize >= positions.len()))
        {
            return Err(invalid(format!(
                "triangle {i} has vertex index {} but there are {} vertices",
                t.iter().max().unwrap_or(&0),
                positions.len()
            )));
        }
        if let Some((i, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(invalid(format!("vertex {i} is not finite: {p}")));
        }
        if let Some((i, p)) = positions
            .iter()
            .enumerate()
            .find(|(_, p)| p.abs().max_element() > MAX_COORDINATE)
        {
            return Err(invalid(format!(
                "vertex {i} is out of range: {p} (coordinates must be within ±{MAX_COORDINATE:e})"
            )));
        }
        let (positions, tris) = weld(&positions, &tris);
        let before = tris.len();
        let record = |t: &[u32; 3]| {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            Triangle::new(a, b, c)
        };
        let file = (normals.len() == tris.len()).then_some(normals);
        let kept: Vec<usize> = (0..tris.len())
            .filter(|&i| {
                let t = &tris[i];
                // Degenerate in f32: an edge or the area squares to 0 (e.g.
                // denormal coordinates), so the closest-point formulas
                // would divide by 0.
                let [a, b, c] = t.map(|i| positions[i as usize]);
                t[0] != t[1]
                    && t[1] != t[2]
                    && t[2] != t[0]
                    && (b - a).cross(c - a).length_squared() > 0.0
                    && record(t).is_some()
            })
            .collect();
        let degenerate = before - kept.len();
        if kept.is_empty() {
            return Err(invalid(format!("all {before} triangles are degenerate (zero area)")));
        }
        let boxes: Vec<Aabb> = kept
            .iter()
            .map(|&i| Aabb::from_points(tris[i].map(|i| positions[i as usize])))
            .collect();
        let (bvh, order) = MeshBvh::build(&boxes);
        let order: Vec<usize> = order.iter().map(|&i| kept[i as usize]).collect();
        let file: Option<Vec<[Vec3; 3]>> = file.map(|f| order.iter().map(|&i| f[i]).collect());
        let tris: Vec<[u32; 3]> = order.iter().map(|&i| tris[i]).collect();
        let triangles: Vec<Triangle> = tris.iter().filter_map(record).collect();
        let wide = WideBvh::new(&bvh, &triangles);
        let topology = Topology::build(&positions, &tris);
        let (corners, file_normals) = normals::corner_normals(&positions, &tris, file.as_deref());
        let bounds = Aabb::from_points(positions.iter().copied());
        Ok(TriMesh {
            name,
            positions,
            tris,
            triangles,
            bvh,
            wide,
            topology,
            corners,
            file_normals,
            bounds,
            degenerate,
        })
    }

    /// Loads an OBJ (`.obj`), glTF (`.gltf`) or GLB (`.glb`) file, all its
    /// objects' or primitives' triangles. A glTF's external buffers are
    /// read relative to its directory, wherever they are.
    pub fn load(path: &Path) -> Result<TriMesh, MeshError> {
        let dir = path.parent().unwrap_or(Path::new(""));
        TriMesh::load_from(path, &gltf::External::Anywhere(dir), &MeshLimits::default())
    }

    /// Loads `root/rel` as [`TriMesh::load`] does, under `limits`, and
    /// refuses every file outside `root`: the mesh itself and a glTF's
    /// external buffers (see [`resolve`]). This is how a scene loads its
    /// meshes unless outside paths are allowed.
    pub fn load_inside(root: &Path, rel: &str, limits: &MeshLimits) -> Result<TriMesh, MeshError> {
        let path = resolve(root, Path::new(""), rel).map_err(|e| MeshError::Format {
            file: PathBuf::from(rel),
            message: e.message(rel),
        })?;
        let dir = Path::new(rel).parent().unwrap_or(Path::new(""));
        TriMesh::load_from(&path, &gltf::External::Inside { root, dir }, limits)
    }

    /// An OBJ file's bytes as a mesh named `name`, under `limits`.
    pub fn from_obj_bytes(bytes: &[u8], name: &str, limits: &MeshLimits) -> Result<TriMesh, MeshError> {
        let soup = obj::parse(bytes, Path::new(name), limits)?;
        TriMesh::new_limited(soup, name.to_string(), limits)
    }

    /// A glTF (JSON) or GLB file's bytes as a mesh named `name`, under
    /// `limits`. Its buffers must be embedded (base64 or the GLB binary
    /// chunk): a buffer in another file is an error.
    pub fn from_gltf_bytes(bytes: &[u8], name: &str, limits: &MeshLimits) -> Result<TriMesh, MeshError> {
        let soup = gltf::parse(bytes, Path::new(name), &gltf::External::None, limits)?;
        TriMesh::new_limited(soup, name.to_string(), limits)
    }

    fn load_from(path: &Path, external: &gltf::External, limits: &MeshLimits) -> Result<TriMesh, MeshError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .unwrap_or_default();
        let read = || read_limited(path, limits.file_bytes);
        let soup = match ext.as_str() {
            "obj" => obj::parse(&read()?, path, limits)?,
            "gltf" | "glb" => gltf::parse(&read()?, path, external, limits)?,
            _ => {
                return Err(MeshError::Format {
                    file: path.to_path_buf(),
                    message: "unknown mesh format (expected .obj, .gltf or .glb)".into(),
                })
            }
        };
        TriMesh::new_limited(soup, path.display().to_string(), limits)
    }

    /// The mesh's name (its file, when loaded).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of triangles (degenerate ones dropped).
    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    /// Number of welded vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Degenerate (zero-area) triangles dropped at load.
    pub fn degenerate_count(&self) -> usize {
        self.degenerate
    }

    /// The topology: boundary and non-manifold edge counts, the sign method.
    pub fn topology(&self) -> &Topology {
        &self.topology
    }

    /// How the sign is decided.
    pub fn sign_method(&self) -> SignMethod {
        self.topology.sign
    }

    /// Bounding box of the vertices.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// The triangle BVH.
    pub fn bvh(&self) -> &MeshBvh {
        &self.bvh
    }

    /// The triangles' distance records, in BVH order.
    pub fn triangles(&self) -> &[Triangle] {
        &self.triangles
    }

    /// The triangles' corner normals for smooth shading, in BVH order.
    pub fn corner_normals(&self) -> &[CornerNormals] {
        &self.corners
    }

    /// Whether the file gave normals (for some triangles at least; the
    /// others' are computed).
    pub fn has_file_normals(&self) -> bool {
        self.file_normals
    }

    /// The shading a mesh node gets unless it says: smooth when the file
    /// carries normals, flat otherwise.
    pub fn default_shading(&self) -> Shading {
        if self.file_normals {
            Shading::Smooth
        } else {
            Shading::Flat
        }
    }

    /// Load-time warnings: degenerate triangles, open or non-manifold edges.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.degenerate > 0 {
            w.push(format!(
                "{}: {} degenerate (zero-area) triangle(s) dropped",
                self.name, self.degenerate
            ));
        }
        let t = &self.topology;
        if t.sign == SignMethod::Unsigned {
            w.push(format!(
                "{}: the mesh is not closed ({} open boundary edge(s), {} non-manifold edge(s), {} inconsistently oriented edge(s)); its distance is unsigned (a thin sheet, no inside)",
                self.name, t.boundary_edges, t.nonmanifold_edges, t.flipped_edges
            ));
        }
        w
    }

    /// The four-wide BVH the CPU queries.
    pub fn wide_bvh(&self) -> &WideBvh {
        &self.wide
    }

    /// Bytes the mesh holds: positions, indices, the triangle and
    /// pseudo-normal records, and both BVH layouts.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of_val;
        size_of_val(&self.positions[..])
            + size_of_val(&self.tris[..])
            + size_of_val(&self.triangles[..])
            + size_of_val(&self.topology.normals[..])
            + size_of_val(&self.corners[..])
            + size_of_val(&self.bvh.nodes[..])
            + self.wide.bytes()
    }

    /// The closest point on the mesh to `p` (branch and bound in the
    /// four-wide BVH).
    #[inline]
    pub fn closest(&self, p: Vec3) -> Closest {
        let (tri, dist2) = self.wide.closest(p.into());
        self.closest_on(tri, dist2, p)
    }

    /// The closest point by testing every triangle with the same distance
    /// function as the BVH ([`Triangle::dist2`]), in a straight loop: the
    /// tests' reference, which the BVH must match to rounding (ties between
    /// triangles sharing the nearest vertex or edge may differ by an ulp).
    pub fn closest_brute(&self, p: Vec3) -> Closest {
        let (tri, dist2) = self.nearest_by(p, Triangle::dist2);
        self.closest_on(tri, dist2, p)
    }

    /// Brute force with Ericson's closest point on every triangle: the
    /// benchmarks' baseline, faster than [`TriMesh::closest_brute`] (its
    /// early exits skip most of the work for far triangles) but less
    /// accurate on slivers, whose long edges cancel in its barycentric
    /// products. Returns the squared distance.
    pub fn closest_brute_ericson(&self, p: Vec3) -> f32 {
        self.nearest_by(p, |t, p| (p - t.closest_point(p).0).length_squared()).1
    }

    /// The triangle whose `dist2` to `p` is least, and that value, over
    /// every triangle in turn.
    #[inline(always)]
    fn nearest_by(&self, p: Vec3, dist2: impl Fn(&Triangle, Vec3A) -> f32) -> (u32, f32) {
        let pa = Vec3A::from(p);
        let (mut tri, mut best) = (0, f32::INFINITY);
        for (i, t) in self.triangles.iter().enumerate() {
            let d2 = dist2(t, pa);
            if d2 < best {
                (tri, best) = (i as u32, d2);
            }
        }
        (tri, best)
    }

    /// The closest point of triangle `tri`, `dist2` away from `p`.
    #[inline]
    fn closest_on(&self, tri: u32, dist2: f32, p: Vec3) -> Closest {
        let (q, feature) = self.triangles[tri as usize].closest_point(p.into());
        Closest {
            dist2,
            point: q.into(),
            tri,
            feature,
        }
    }

    /// Unsigned distance to the mesh.
    #[inline]
    pub fn unsigned_distance(&self, p: Vec3) -> f32 {
        self.closest(p).dist2.sqrt()
    }

    /// Signed distance (negative inside) for closed meshes, unsigned otherwise.
    #[inline]
    pub fn distance(&self, p: Vec3) -> f32 {
        self.signed(p, &self.closest(p))
    }

    /// The distance, as [`TriMesh::distance`], and the smooth shading
    /// normal: the corner normals interpolated at the closest point
    /// ([`CornerNormals::at`]). An open mesh's is turned to `p`'s side.
    pub fn distance_and_normal(&self, p: Vec3) -> (f32, Vec3) {
        let c = self.closest(p);
        let t = &self.triangles[c.tri as usize];
        let n = self.corners[c.tri as usize].at(t, c.point.into());
        let n = if self.topology.sign == SignMethod::Unsigned && (p - c.point).dot(t.normal().into()) < 0.0 {
            -n
        } else {
            n
        };
        (self.signed(p, &c), n.into())
    }

    /// The distance from `p` to its closest point `c`, signed by the
    /// pseudo-normal of `c`'s feature for a closed mesh.
    #[inline]
    fn signed(&self, p: Vec3, c: &Closest) -> f32 {
        let d = c.dist2.sqrt();
        match self.topology.sign {
            SignMethod::Unsigned => d,
            SignMethod::PseudoNormal => {
                let n = self
                    .topology
                    .pseudo_normal(&self.triangles[c.tri as usize], c.tri, c.feature);
                if (p - c.point).dot(n) < 0.0 {
                    -d
                } else {
                    d
                }
            }
        }
    }
}
