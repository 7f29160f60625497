//! What goes into the GPU buffers: the records the WGSL mirrors, and the
//! sizes of the shader's fixed-size stacks ([`StackLimits`]; whether a scene
//! fits them is `needs`'s check).
//!
//! The node array ([`raymarch::compile::Node`], 112 bytes), the child links,
//! the union accelerators ([`raymarch::accel::UnionAccel`], 48 bytes), their
//! "always" lists and the BVH nodes ([`raymarch::accel::BvhNode`], 32 bytes)
//! and items are uploaded byte for byte, and so are the meshes' BVH nodes,
//! triangles and pseudo-normals ([`mesh_buffer`]). Three small records are packed
//! here because their core types are not `#[repr(C)]`: [`GpuMaterial`]
//! (the fields of [`Material`] in declaration order), [`GpuLight`] (the
//! [`Light`] enum) and [`Params`] (camera, settings and environment).

use bytemuck::{Pod, Zeroable};
use raymarch::accel::{AccelKind, STACK};
use raymarch::field::cells::Cells;
use raymarch::field::CompiledSdf;
use raymarch::material::Material;
use raymarch::render::march::Approach;
use raymarch::render::{Light, Projection, RenderSettings};
use raymarch::scene::Scene;

/// 32-bit words of one evaluator sample in the shader (its `Material`, the
/// core's [`raymarch::material::Surface`]): the material's 8 and the smooth
/// meshes' weighted shading normal and weight.
pub const SAMPLE_WORDS: u32 = 12;

/// Entries of one blend buffer: `BLEND_CAPACITY` of the core's smooth-union
/// gather (`compile/gather.rs`).
pub const BLEND_CAP: u32 = 24;

/// The sizes of the evaluator's fixed stacks, compiled into the shader
/// (WGSL has no recursion and no dynamic allocation). They bound the stack
/// depths of the flat program ([`raymarch::compile::program::Depths`]) and
/// of one BVH walk; a scene that needs more is refused before upload with
/// [`GpuError::TooDeep`](crate::GpuError::TooDeep).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StackLimits {
    /// Value stack entries (a distance, and with the material evaluator a
    /// material): a left chain of binary operators needs two, a right chain
    /// one more per level.
    pub values: u32,
    /// Point stack entries: transforms and domain operators nested in one
    /// another.
    pub points: u32,
    /// Blend frames: n-ary smooth unions (more than two children) nested in
    /// one another; each holds a sorted buffer of [`BLEND_CAP`] children.
    pub blends: u32,
    /// Repetition frames: repetitions nested in one another.
    pub repeats: u32,
    /// Entries of the BVH traversal stack of the one accelerated union
    /// walked at a time (its tree's depth + 1).
    pub traversal: u32,
}

impl Default for StackLimits {
    /// 64 values, 32 points, 4 blend frames, 8 repetition frames and 64
    /// traversal entries (the core's `accel::STACK`: every BVH it builds fits).
    fn default() -> Self {
        StackLimits {
            values: 64,
            points: 32,
            blends: 4,
            repeats: 8,
            traversal: STACK as u32,
        }
    }
}

impl StackLimits {
    /// 32-bit words of evaluator memory per invocation in a scratch buffer
    /// (`shaders/stack_scratch.wgsl`), in this order: values (1 word) and
    /// their samples ([`SAMPLE_WORDS`]), points (3), blend frame heads (4),
    /// blend entries (2) and their samples, repetition frames (4) and their
    /// samples, the traversal stack (2 per entry, one spare).
    pub fn scratch_words(&self) -> u32 {
        self.values * (1 + SAMPLE_WORDS)
            + self.points * 3
            + self.blends * (4 + BLEND_CAP * (2 + SAMPLE_WORDS))
            + self.repeats * (4 + SAMPLE_WORDS)
            + (self.traversal + 1) * 2
    }
}

/// The binding of the `meshes` buffer (after the scratch buffers' 8..11).
pub const MESH_BINDING: u32 = 11;

/// The binding of the `program` buffer ([`program_buffer`]).
pub const PROGRAM_BINDING: u32 = 12;

/// Entries of the mesh BVH traversal stack (`shaders/mesh.wgsl`): a mesh
/// whose BVH is deeper is refused with [`GpuError::TooDeep`](crate::GpuError::TooDeep).
pub const MESH_STACK: u32 = 32;

/// The `meshes` buffer, in 16-byte units: two header units per mesh (first
/// BVH node, first triangle, first pseudo-normal record, 1 when signed;
/// first corner-normal record, three zeros), then each mesh's
/// [`raymarch::mesh::MeshBvhNode`]s, [`raymarch::mesh::Triangle`]s,
/// [`raymarch::mesh::PseudoNormals`] and [`raymarch::mesh::CornerNormals`]
/// byte for byte.
pub fn mesh_buffer(sdf: &CompiledSdf) -> Vec<u8> {
    let unit = |bytes: usize| (bytes / 16) as u32;
    let mut headers: Vec<[u32; 4]> = Vec::with_capacity(2 * sdf.meshes.len());
    let mut body: Vec<u8> = Vec::new();
    let base = 2 * sdf.meshes.len() as u32;
    for m in &sdf.meshes {
        let nodes: &[u8] = bytemuck::cast_slice(&m.bvh().nodes);
        let tris: &[u8] = bytemuck::cast_slice(m.triangles());
        let pseudo: &[u8] = bytemuck::cast_slice(&m.topology().normals);
        let corners: &[u8] = bytemuck::cast_slice(m.corner_normals());
        let first = base + unit(body.len());
        let signed = m.sign_method() == raymarch::mesh::SignMethod::PseudoNormal;
        headers.push([
            first,
            first + unit(nodes.len()),
            first + unit(nodes.len() + tris.len()),
            signed as u32,
        ]);
        headers.push([first + unit(nodes.len() + tris.len() + pseudo.len()), 0, 0, 0]);
        body.extend_from_slice(nodes);
        body.extend_from_slice(tris);
        body.extend_from_slice(pseudo);
        body.extend_from_slice(corners);
    }
    let mut out = bytemuck::cast_slice::<[u32; 4], u8>(&headers).to_vec();
    out.extend_from_slice(&body);
    out
}

/// Where the program's spans start in the `indices` buffer, after the
/// links, the union "always" lists and the BVH items.
pub fn spans_base(sdf: &CompiledSdf) -> u32 {
    (sdf.links.len() + sdf.accels.always.len() + sdf.accels.bvh.items.len()) as u32
}

/// Whether the shader walks the union accelerators: they are BVHs (built
/// for the cells too, whose fallback is the full program).
pub fn walks_bvh(sdf: &CompiledSdf) -> bool {
    matches!(sdf.accels.kind, AccelKind::Bvh | AccelKind::Cells)
}

/// Where each part of the `program` buffer starts, in 8-byte records.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ProgramLayout {
    /// The cells' programs, concatenated ([`Cells::code`]).
    pub cell_code: u32,
    /// The program of the root's unbounded children ([`Cells::outside`]).
    pub outside: u32,
    /// Its length.
    pub outside_len: u32,
    /// Each cell program's `(start, len)` in the cells' code ([`Cells::programs`]).
    pub programs: u32,
    /// The grid ([`Cells::entries`]).
    pub entries: u32,
}

/// The cells the shader reads: the scene's, when it has a grid.
pub fn cells(sdf: &CompiledSdf) -> Option<&Cells> {
    sdf.cells.as_deref().filter(|c| c.levels > 0)
}

/// The layout of [`program_buffer`].
pub fn program_layout(sdf: &CompiledSdf) -> ProgramLayout {
    let main = sdf.program.code.len() as u32;
    match cells(sdf) {
        None => ProgramLayout {
            cell_code: main,
            outside: main,
            outside_len: 0,
            programs: main,
            entries: main,
        },
        Some(c) => {
            let outside = main + c.code.len() as u32;
            let programs = outside + c.outside.len() as u32;
            ProgramLayout {
                cell_code: main,
                outside,
                outside_len: c.outside.len() as u32,
                programs,
                entries: programs + c.programs.len() as u32,
            }
        }
    }
}

/// The `program` buffer, 8-byte records (`vec2<u32>` in WGSL) byte for
/// byte: the scene's flat program ([`raymarch::compile::program::Instr`]),
/// then with cells ([`raymarch::field::cells`]) every cell program, the
/// outside program, the programs' `(start, len)` and the grid's
/// [`CellEntry`](raymarch::field::cells::CellEntry)s.
pub fn program_buffer(sdf: &CompiledSdf) -> Vec<u8> {
    let mut out: Vec<u8> = bytemuck::cast_slice(&sdf.program.code).to_vec();
    if let Some(c) = cells(sdf) {
        out.extend_from_slice(bytemuck::cast_slice(&c.code));
        out.extend_from_slice(bytemuck::cast_slice(&c.outside));
        out.extend_from_slice(bytemuck::cast_slice(&c.programs));
        out.extend_from_slice(bytemuck::cast_slice(&c.entries));
    }
    out
}

/// Lights whose BRDF is added after ambient occlusion, as on the CPU
/// (`Integrator::radiance` keeps eight); more are added as they are found.
pub const MAX_LIT: u32 = 8;
/// Threads per workgroup along x and y: a workgroup is a block of the CPU's
/// pixels, which take the clearance test together ([`P_BLOCK`]).
pub const WORKGROUP: (u32, u32) = (raymarch::render::TILE, raymarch::render::BAND);

/// A material as the shader reads it: [`Material`]'s fields in declaration
/// order, 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct GpuMaterial {
    /// Base colour.
    pub color: [f32; 3],
    /// Perceptual roughness.
    pub roughness: f32,
    /// Metalness.
    pub metallic: f32,
    /// Emitted radiance.
    pub emission: [f32; 3],
}

impl From<&Material> for GpuMaterial {
    fn from(m: &Material) -> Self {
        GpuMaterial {
            color: m.color.to_array(),
            roughness: m.roughness,
            metallic: m.metallic,
            emission: m.emission.to_array(),
        }
    }
}

/// A light as the shader reads it, 48 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct GpuLight {
    /// Directional: the unit direction towards the light, w = 0. Point: the position, w = 1.
    pub v: [f32; 4],
    /// Directional: the radiance (colour · intensity). Point: the colour, w = the intensity.
    pub c: [f32; 4],
    /// x: the shadow softness.
    pub x: [f32; 4],
}

impl From<&Light> for GpuLight {
    fn from(l: &Light) -> Self {
        match *l {
            Light::Directional {
                direction,
                color,
                intensity,
                softness,
            } => {
                // Light::incident computes these two per call; the values are the same.
                let to = -direction.normalize();
                let e = color * intensity;
                GpuLight {
                    v: [to.x, to.y, to.z, 0.0],
                    c: [e.x, e.y, e.z, 0.0],
                    x: [softness, 0.0, 0.0, 0.0],
                }
            }
            Light::Point {
                position,
                color,
                intensity,
                softness,
            } => GpuLight {
                v: [position.x, position.y, position.z, 1.0],
                c: [color.x, color.y, color.z, intensity],
                x: [softness, 0.0, 0.0, 0.0],
            },
        }
    }
}

/// Shader flag: soft shadows.
pub const P_SHADOWS: u32 = 1;
/// Shader flag: ambient occlusion.
pub const P_AO: u32 = 2;
/// Shader flag: fill the AOVs from an extra centre ray when supersampling.
pub const P_AOVS: u32 = 4;
/// Shader flag: traverse the BVHs of the accelerated unions.
pub const P_ACCEL: u32 = 8;
/// Shader flag: refine hits onto the surface (`Marcher::refine`).
pub const P_REFINE: u32 = 16;
/// Shader flag: the march tries the clearance test (`Marcher::clear`).
pub const P_CLEAR: u32 = 32;
/// Shader flag: the dispatch's workgroups are the CPU's blocks (8x8 tiles
/// aligned to the image), so that they may take the clearance test together
/// (`Marcher::block_misses`).
pub const P_BLOCK: u32 = 64;

/// The uniform block: camera, settings and environment, 416 bytes (see
/// `shaders/scene.wgsl` for the meaning of each lane).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[allow(missing_docs)]
pub struct Params {
    pub cam_pos: [f32; 4],
    pub cam_fwd: [f32; 4],
    pub cam_right: [f32; 4],
    pub cam_up: [f32; 4],
    pub march_min: [f32; 4],
    pub march_max: [f32; 4],
    pub scene_min: [f32; 4],
    pub scene_max: [f32; 4],
    pub zenith: [f32; 4],
    pub horizon: [f32; 4],
    pub fog_color: [f32; 4],
    pub march: [f32; 4],
    pub misc: [f32; 4],
    pub cell_origin: [f32; 4],
    pub cell_size: [f32; 4],
    pub cell_finite_min: [f32; 4],
    pub cell_finite_max: [f32; 4],
    pub approach_min: [f32; 4],
    pub approach_max: [f32; 4],
    pub ground: [f32; 4],
    pub width: u32,
    pub height: u32,
    pub samples: u32,
    pub cols: u32,
    pub rows: u32,
    pub max_steps: u32,
    pub flags: u32,
    pub root: u32,
    pub n_lights: u32,
    pub row_offset: u32,
    pub always_base: u32,
    pub items_base: u32,
    pub slots: u32,
    pub round: u32,
    pub budget: i32,
    pub code_len: u32,
    pub spans_base: u32,
    pub cell_levels: u32,
    pub cell_entries: u32,
    pub cell_programs: u32,
    pub cell_code: u32,
    pub cell_outside: u32,
    pub cell_outside_len: u32,
    pub pad: u32,
}

/// One pixel of the output buffer, 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct GpuPixel {
    /// Linear colour after exposure.
    pub color: [f32; 3],
    /// Camera-space depth, +∞ on a miss.
    pub depth: f32,
    /// World normal, zero on a miss.
    pub normal: [f32; 3],
    /// Sphere-tracing steps of the AOV ray.
    pub steps: u32,
}

fn v4(v: glam::Vec3, w: f32) -> [f32; 4] {
    [v.x, v.y, v.z, w]
}

/// The uniform block for rendering `scene` (compiled as `sdf`) with `settings`.
pub fn params(scene: &Scene, sdf: &CompiledSdf, settings: &RenderSettings) -> Params {
    let cam = &scene.camera;
    let f = cam.frame();
    let (angle, size) = cam.pixel_footprint(settings.height);
    let env = &scene.environment;
    let n = settings.samples;
    let cols = (n as f32).sqrt().ceil() as u32;
    let l = sdf.lipschitz();
    let bounds = sdf.bounds();
    let march = bounds.inflate(1e-3);
    let mut flags = 0;
    if settings.shadows {
        flags |= P_SHADOWS;
    }
    if settings.ao {
        flags |= P_AO;
    }

    if settings.refine {
        flags |= P_REFINE;
    }
    let ortho = cam.projection == Projection::Orthographic;
    let mut p = Params {
        cam_pos: v4(cam.position, if ortho { 1.0 } else { 0.0 }),
        cam_fwd: v4(f.forward, (cam.fov_y.to_radians() * 0.5).tan()),
        cam_right: v4(f.right, settings.width as f32 / settings.height as f32),
        cam_up: v4(f.up, cam.height * 0.5),
        march_min: v4(march.min, 0.0),
        march_max: v4(march.max, 0.0),
        scene_min: v4(bounds.min, 0.0),
        scene_max: v4(bounds.max, 0.0),
        zenith: v4(env.zenith, env.ambient),
        horizon: v4(env.horizon, env.fog_density),
        fog_color: v4(env.fog_color.unwrap_or(env.horizon), settings.exposure),
        march: [
            angle * settings.hit_scale,
            size * settings.hit_scale,
            settings.max_distance,
            settings.over_relaxation,
        ],
        misc: [if l > 1.0 { 1.0 / l } else { 1.0 }, 0.0, 0.0, 0.0],
        cell_origin: [0.0; 4],
        cell_size: [0.0; 4],
        cell_finite_min: [0.0; 4],
        cell_finite_max: [0.0; 4],
        approach_min: [0.0; 4],
        approach_max: [0.0; 4],
        ground: [0.0; 4],
        width: settings.width,
        height: settings.height,
        samples: n,
        cols,
        rows: n.div_ceil(cols),
        max_steps: settings.max_steps,
        flags,
        root: 0,
        n_lights: scene.lights.len() as u32,
        row_offset: 0,
        always_base: 0,
        items_base: 0,
        slots: 0,
        round: 0,
        budget: i32::MAX,
        code_len: 0,
        spans_base: 0,
        cell_levels: 0,
        cell_entries: 0,
        cell_programs: 0,
        cell_code: 0,
        cell_outside: 0,
        cell_outside_len: 0,
        pad: 0,
    };
    set_program(&mut p, sdf);
    p
}

/// Sets the fields of `p` that say where the compiled scene's parts lie in
/// the buffers (the root, the always lists, BVH items and spans in
/// `indices`, the program and the cells in `program`) and whether the
/// shader walks the BVHs.
pub fn set_program(p: &mut Params, sdf: &CompiledSdf) {
    p.root = sdf.root;
    p.always_base = sdf.links.len() as u32;
    p.items_base = (sdf.links.len() + sdf.accels.always.len()) as u32;
    p.spans_base = spans_base(sdf);
    p.code_len = sdf.program.code.len() as u32;
    if raymarch::field::interval::bounded(sdf, &sdf.program) {
        p.flags |= P_CLEAR;
    } else {
        p.flags &= !P_CLEAR;
    }
    if walks_bvh(sdf) {
        p.flags |= P_ACCEL;
    } else {
        p.flags &= !P_ACCEL;
    }
    let pl = program_layout(sdf);
    let none = Cells::default();
    let c = cells(sdf).unwrap_or(&none);
    p.cell_origin = v4(c.origin, c.outside_reach);
    // The constant term of the outside test's margin (field/cells.rs outside_run).
    p.cell_size = v4(c.size, 1e-6 * c.size.length());
    p.cell_finite_min = v4(c.finite.min, 0.0);
    p.cell_finite_max = v4(c.finite.max, 0.0);
    // The march's start in a grounded scene (render::march::Approach).
    let a = Approach::of(sdf);
    p.approach_min = a.map_or([0.0; 4], |a| v4(a.near.min, 1.0));
    p.approach_max = a.map_or([0.0; 4], |a| v4(a.near.max, 0.0));
    p.ground = a.map_or([0.0; 4], |a| v4(a.ground.0, a.ground.1));
    p.cell_levels = if cells(sdf).is_some() { c.levels } else { 0 };
    p.cell_entries = pl.entries;
    p.cell_programs = pl.programs;
    p.cell_code = pl.cell_code;
    p.cell_outside = pl.outside;
    p.cell_outside_len = pl.outside_len;
}
