//! What `lumitex author` and `lumitex capture` do: build a patch or load a mesh, ray trace
//! every ST camera's image, and return the light field with its parameters recorded in
//! the metadata.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};

use super::capture::{
    capture_slab_aa, edge_geometry, hemisphere_slope, hemisphere_texture_geometry, texture_geometry,
};
use super::noise::{octaves_for_width, LatticeNoise};
use super::patch::{self, FurParams, GrassParams, Lighting, WickerParams};
use crate::error::{Error, Limits, Result};
use crate::lightfield::{Counts, LightField, Plane, SlabGeometry};
use crate::trace::{ColourSpline, Light, Material, Mesh, SceneBuilder};

/// Which patch to author.
#[derive(Clone, Debug, PartialEq)]
pub enum PatchKind {
    Fur(FurParams),
    Wicker(WickerParams),
    Grass(GrassParams),
    /// The edge light field of the fur (4.4): hairs rooted within `depth` of the edge,
    /// lit from the viewer's side (`back_lit` = false) or from behind.
    FurEdge {
        fur: FurParams,
        depth: f32,
        back_lit: bool,
    },
}

impl PatchKind {
    /// A patch by name with its default parameters.
    pub fn named(name: &str) -> Result<PatchKind> {
        Ok(match name {
            "fur" => PatchKind::Fur(FurParams::default()),
            "wicker" => PatchKind::Wicker(WickerParams::default()),
            "grass" => PatchKind::Grass(GrassParams::default()),
            "fur-edge" => PatchKind::FurEdge {
                fur: FurParams::default(),
                depth: 0.2,
                back_lit: false,
            },
            _ => {
                return Err(Error::param(
                    "patch",
                    format!("unknown patch '{name}' (fur, wicker, grass, fur-edge)"),
                ))
            }
        })
    }

    /// Every parameter as space-separated `key=value` pairs, the syntax of `set` and of
    /// `lumitex author --set` (recorded as the `parameters` metadata of authored fields).
    pub fn describe(&self) -> String {
        match self {
            PatchKind::Fur(p) => p.describe(),
            PatchKind::Wicker(p) => p.describe(),
            PatchKind::Grass(p) => p.describe(),
            PatchKind::FurEdge {
                fur,
                depth,
                back_lit,
            } => format!(
                "{} depth={depth} lit={}",
                fur.describe(),
                if *back_lit { "back" } else { "front" }
            ),
        }
    }

    /// Sets a `key=value` parameter.
    pub fn set(&mut self, key: &str, value: &str) -> Result<()> {
        match self {
            PatchKind::Fur(p) => p.set(key, value),
            PatchKind::Wicker(p) => p.set(key, value),
            PatchKind::Grass(p) => p.set(key, value),
            PatchKind::FurEdge {
                fur,
                depth,
                back_lit,
            } => match key {
                "depth" => {
                    let d: f32 = value
                        .parse()
                        .map_err(|_| Error::param(key, format!("'{value}' is not a number")))?;
                    if !(d > 0.0 && d <= 1.0) {
                        return Err(Error::param(key, format!("{d} is outside (0, 1]")));
                    }
                    *depth = d;
                    Ok(())
                }
                "lit" => {
                    *back_lit = match value {
                        "front" => false,
                        "back" => true,
                        _ => {
                            return Err(Error::param(
                                key,
                                format!("'{value}' is not front or back"),
                            ))
                        }
                    };
                    Ok(())
                }
                _ => fur
                    .set(key, value)
                    .map_err(|e| Error::param(key, format!("{e}; fur-edge also takes depth, lit"))),
            },
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            PatchKind::Fur(_) => "fur",
            PatchKind::Wicker(_) => "wicker",
            PatchKind::Grass(_) => "grass",
            PatchKind::FurEdge { .. } => "fur-edge",
        }
    }
}

/// How a light texture parameterises its views: the ST part of its slab.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ViewParam {
    /// Every direction of the hemisphere above the patch, to grazing, evenly in angle
    /// ([`crate::lightfield::PlaneKind::Hemisphere`]): the same directions for every UV
    /// point, so tiles meet without seams at any view angle. The default (chosen by the
    /// seam measure and the reference comparison: ARCHITECTURE.md).
    #[default]
    Hemisphere,
    /// The thesis's camera plane at `height` above the patch, spreading
    /// [`ST_SPREAD`] beyond it (4.1): views steeper than the plane covers clamp at its
    /// border, at a different angle for each UV point.
    Plane,
}

impl std::str::FromStr for ViewParam {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "hemisphere" => Ok(ViewParam::Hemisphere),
            "plane" => Ok(ViewParam::Plane),
            _ => Err(Error::param(
                "st",
                format!("'{s}' is not hemisphere or plane"),
            )),
        }
    }
}

impl ViewParam {
    /// The name `FromStr` reads.
    pub fn name(self) -> &'static str {
        match self {
            ViewParam::Hemisphere => "hemisphere",
            ViewParam::Plane => "plane",
        }
    }
}

/// A patch capture.
#[derive(Clone, Debug, PartialEq)]
pub struct AuthorRequest {
    pub patch: PatchKind,
    pub counts: Counts,
    /// Height of the ST plane above the patch (light textures; with the hemisphere
    /// parameterisation, of the plane that warps displace) or distance of the ST plane
    /// from the edge (edge fields).
    pub height: f32,
    /// The light texture's view parameterisation (not used by edge fields).
    pub st: ViewParam,
    /// Stratified samples per axis per light field sample (n×n rays).
    pub spp: u32,
    pub seed: u64,
    pub lighting: Lighting,
    /// Crop margin: capture only [crop, 1 − crop]² of the patch (thesis 4.2; for patches
    /// made with `periodic=false`). 0 for periodic patches.
    pub crop: f32,
    /// Relightable capture under this many key light directions (an octahedral
    /// [`crate::relight::LightSet`], K = 4m² + 2), plus one ambient-only slab; 0 = lit
    /// once by `lighting` (the thesis's baked light texture).
    pub lights: u32,
}

impl AuthorRequest {
    pub fn new(patch: PatchKind) -> Self {
        AuthorRequest {
            patch,
            counts: Counts::new(128, 128, 16, 16),
            height: DEFAULT_HEIGHT,
            st: ViewParam::default(),
            spp: 2,
            seed: 1,
            lighting: Lighting::default(),
            crop: 0.0,
            lights: 0,
        }
    }
}

/// Spread of the ST plane beyond the patch on each side (light textures).
pub const ST_SPREAD: f32 = 0.5;

/// Default height of the ST plane over the patch. A view at angle θ from the normal
/// reaches the ST plane h·tan θ away from its UV point; with the ST plane spreading 0.5
/// beyond the patch, every UV point has views up to atan(0.5/h) and the luckiest ones up to
/// atan(1.5/h) — h = 0.4 gives 51° and 75° (h = 1 gave only 27° and 56°, and views
/// between those clamp near one tile edge and not the other: a visible seam on oblique
/// surfaces, thesis 4.1's "clamp to the most oblique captured view").
pub const DEFAULT_HEIGHT: f32 = 0.4;

impl AuthorRequest {
    /// Checks the request's ranges (height, crop, spp, sample counts against [`Limits`]);
    /// the error names the field.
    pub fn check(&self) -> Result<()> {
        if !(self.height.is_finite() && self.height > 0.0 && self.height <= 100.0) {
            return Err(Error::param(
                "height",
                format!("{} is outside (0, 100]", self.height),
            ));
        }
        if !(0.0..0.5).contains(&self.crop) {
            return Err(Error::param(
                "crop",
                format!("{} is outside [0, 0.5)", self.crop),
            ));
        }
        if !(1..=16).contains(&self.spp) {
            return Err(Error::param(
                "spp",
                format!("{} is outside 1..=16", self.spp),
            ));
        }
        if self.lights != 0 {
            crate::relight::LightSet::with_count(self.lights)?;
        }
        Limits::default()
            .check_counts(
                Path::new(""),
                "samples",
                self.counts.as_array().map(u64::from),
            )
            .map_err(|e| e.into_param("res"))?;
        Ok(())
    }
}

/// How capture rays find the patch's primitives: the same hits either way
/// ([`crate::trace::Scene::with_grid`]); the BVH is the reference the grid is tested
/// against.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Traversal {
    /// Each ST camera at infinity sorts the patch's primitives once along its direction
    /// and bins them over the patch's image across it (`trace::parallel`); its rays walk
    /// their bin front to back, stopping where opaque. Cameras at a point (an edge field's ST plane) march
    /// the grid.
    #[default]
    Bins,
    /// A uniform grid marched front to back, each ray stopping where it is opaque.
    Grid,
    /// The BVH's any-hit traversal: every hit along the ray, sorted, then composited.
    Bvh,
}

impl std::str::FromStr for Traversal {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "bins" => Ok(Traversal::Bins),
            "grid" => Ok(Traversal::Grid),
            "bvh" => Ok(Traversal::Bvh),
            _ => Err(Error::param(
                "traversal",
                format!("'{s}' is not bins, grid or bvh"),
            )),
        }
    }
}

/// How a patch's self-shadowing is computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Shadows {
    /// A shadow ray per shaded layer (the reference).
    Traced,
    /// A deep opacity map of the periodic fur patch (`trace::shadowmap`), read per layer:
    /// 1.4–1.6× faster authoring, within 42 dB of the traced shadows (tested). Periodic fur
    /// lit once; every other patch (wicker and grass: opaque strands, whose shadow rays
    /// are cheap and whose maps measured 37 and 32 dB), edge fields, relightable and
    /// cropped captures keep traced shadows.
    #[default]
    Map,
}

impl std::str::FromStr for Shadows {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "traced" => Ok(Shadows::Traced),
            "map" => Ok(Shadows::Map),
            _ => Err(Error::param(
                "shadows",
                format!("'{s}' is not traced or map"),
            )),
        }
    }
}

/// How [`author_with`] traces (neither changes the request, nor its cache key).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AuthorOptions {
    pub traversal: Traversal,
    pub shadows: Shadows,
}

/// Ray traces a patch into a one-slab light field (K + 1 slabs when relightable), with the
/// default [`AuthorOptions`].
pub fn author(
    req: &AuthorRequest,
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<LightField> {
    author_with(req, progress, AuthorOptions::default())
}

/// UV samples per bin of a camera's view (`Traversal::Bins`), on average over the
/// window. Measured at 96×96×16×16 (seconds, min of 3): 2 → 6.27, 4 → 6.37, 8 → 6.05,
/// 16 → 5.96, 32 → 6.12; at 64×64×32×32, 4 → 13.1, 8 → 12.6, 16 → 12.7.
const SAMPLES_PER_BIN: f32 = 8.0;

/// Samples of the deep opacity map per unit of the patch (x, y) and along its height.
const SHADOW_MAP_RES: [usize; 3] = [192, 192, 24];

/// [`author`] with the given traversal and shadows.
pub fn author_with(
    req: &AuthorRequest,
    progress: Option<&(dyn Fn(usize) + Sync)>,
    opts: AuthorOptions,
) -> Result<LightField> {
    let traversal = opts.traversal;
    req.check()?;
    // The texture's slab, and the steepest slope (sideways per unit of height) of its
    // capture rays: how far around the patch its wrapped copies must reach.
    let (texture, slope) = match req.st {
        ViewParam::Plane => (
            texture_geometry(req.height, ST_SPREAD),
            (1.0 + ST_SPREAD) / req.height,
        ),
        ViewParam::Hemisphere => (
            hemisphere_texture_geometry(req.height, ST_SPREAD),
            hemisphere_slope(req.counts),
        ),
    };
    let (geometry, builder) = match &req.patch {
        PatchKind::Fur(p) => (
            texture,
            patch::fur_scene(p, &req.lighting, patch::wrap_margin(p.top(), slope)),
        ),
        PatchKind::Wicker(p) => (
            texture,
            patch::wicker_scene(p, &req.lighting, patch::wrap_margin(p.top(), slope)),
        ),
        PatchKind::Grass(p) => (
            texture,
            patch::grass_scene(p, &req.lighting, patch::wrap_margin(p.top(), slope)),
        ),
        PatchKind::FurEdge {
            fur,
            depth,
            back_lit,
        } => {
            let mut light = req.lighting;
            // Front-lit: the texture's own light, turned to the viewer's side (−y), so the
            // fringe continues the shading of the fur it grows from (a light pushed further
            // round, as before, lit the hairs' sides and made the fringe ~25 % brighter than
            // the reference renderer's); back-lit: behind the fur.
            let l = light.to_light;
            light.to_light = Vec3::new(
                l.x,
                if *back_lit {
                    l.y.abs() + 0.5
                } else {
                    -l.y.abs()
                },
                l.z,
            )
            .normalize();
            let top = fur.top() * 1.05;
            (
                edge_geometry(top, req.height, 0.25),
                patch::fur_edge_scene(fur, &light, *depth, 0.5),
            )
        }
    };
    // Crop (thesis 4.2): capture only the inner [crop, 1 − crop]² of the patch, avoiding
    // its real edges; the UV plane shrinks, the ST plane stays.
    let geometry = if req.crop > 0.0 && !matches!(req.patch, PatchKind::FurEdge { .. }) {
        let c = req.crop;
        let uv = geometry.uv;
        SlabGeometry {
            uv: Plane::new(
                uv.point(c, c),
                uv.edge_a * (1.0 - 2.0 * c),
                uv.edge_b * (1.0 - 2.0 * c),
            ),
            st: geometry.st,
        }
    } else {
        geometry
    };
    let mut scene = match traversal {
        Traversal::Bins | Traversal::Grid => builder.build().with_grid(),
        Traversal::Bvh => builder.build(),
    };
    scene.shadows = req.lighting.shadows;
    // The deep opacity map: periodic patches lit once by their distant light; the map
    // is read 1.75 of the thickest hair's radii towards the light (measured on the default
    // fur at 64×64×16×16 against traced shadows, with the map's columns along the light:
    // 1.25 radii 40.4 dB and 0.7 codes too dark, 1.5 radii 41.4 dB and 0.14 too dark,
    // 1.75 radii 41.6 dB and 0.28 too bright, 2 radii 41.3 dB, 2.5 radii 40.3 dB and 1.1
    // codes too bright; the earlier map of vertical columns, 884 736 shadow rays to
    // build against 36 864: 41.8 dB at 1.5 radii; no shadows at all: 35.3 dB).
    let map = match (&req.patch, opts.shadows, req.lights, scene.shadows) {
        (PatchKind::Fur(p), Shadows::Map, 0, true) if p.periodic => {
            Some((p.top(), 1.75 * p.radius * (1.0 + p.radius_var)))
        }
        _ => None,
    };
    // A light below the patch gets no map (its shadow rays are traced).
    let map = map.and_then(|(top, bias)| {
        crate::trace::shadowmap::ShadowMap::build(
            &scene,
            req.lighting.to_light,
            top * 1.05,
            SHADOW_MAP_RES,
            bias,
        )
    });
    let mapped = map.is_some();
    if let Some(map) = map {
        scene = scene.with_shadow_map(map);
    }
    // Each camera at infinity's view of the patch (`Traversal::Bins`): bins of about
    // SAMPLES_PER_BIN UV samples over the UV window, a little wider than the patch so
    // that rounding keeps every ray in.
    let samples = [req.counts.nu, req.counts.nv];
    let window = (glam::Vec2::splat(-1e-3), glam::Vec2::splat(1.0 + 1e-3));
    let view_of = |dir: Option<Vec3>| match (traversal, dir) {
        (Traversal::Bins, Some(d)) => {
            scene.parallel_view(d, &geometry.uv, window, samples, SAMPLES_PER_BIN)
        }
        _ => None,
    };
    let (slabs, set) = if req.lights == 0 {
        let slab = crate::author::capture::capture_cameras(
            geometry,
            req.counts,
            req.spp,
            Some(req.seed),
            progress,
            1,
            view_of,
            |view, rays, out| scene.radiance_batch(view.as_ref(), rays, out),
        )?
        .remove(0);
        (vec![slab], None)
    } else {
        // Relightable (thesis ch. 6): the key light from every direction of the set, in the
        // patch's own frame (the edge strip's too: no turning towards the viewer), one
        // camera ray per sample shared by all of them.
        let set = crate::relight::LightSet::with_count(req.lights)?;
        let keys: Vec<Light> = set
            .directions()
            .iter()
            .map(|&d| Light::Distant {
                to_light: d,
                colour: Vec3::splat(req.lighting.intensity),
            })
            .collect();
        let slabs = crate::author::capture::capture_cameras(
            geometry,
            req.counts,
            req.spp,
            Some(req.seed),
            progress,
            keys.len() + 1,
            view_of,
            |view, rays, out| {
                for (ray, o) in rays.iter().zip(out.chunks_exact_mut(keys.len() + 1)) {
                    scene.radiance_relit_in(view.as_ref(), ray, &keys, o);
                }
            },
        )?;
        (slabs, Some(set))
    };
    let mut lf = LightField::new(slabs);
    lf.metadata.push(("patch".into(), req.patch.name().into()));
    lf.metadata
        .push(("parameters".into(), req.patch.describe()));
    lf.metadata.push((
        "capture".into(),
        format!(
            "res {} spp {}x{} seed {} height {} st {} shadows {}{}",
            req.counts,
            req.spp,
            req.spp,
            req.seed,
            req.height,
            if matches!(req.patch, PatchKind::FurEdge { .. }) {
                "plane"
            } else {
                req.st.name()
            },
            req.lighting.shadows,
            if mapped { " (map)" } else { "" }
        ),
    ));
    if let Some(set) = &set {
        lf.metadata.extend(crate::relight::metadata(set));
    }
    Ok(lf)
}

/// Reads a triangle mesh — OBJ (via `tobj`) or glTF 2.0 (`.gltf` with external buffers, or
/// `.glb`, via `gltf`) — with positions, UVs and normals when present.
pub fn load_mesh(path: &Path) -> Result<Mesh> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    // Each loader reads the file once through `input::read` (regular files only, at
    // most MAX_MESH_BYTES).
    let mesh = match ext.as_str() {
        "obj" => load_obj(path)?,
        "gltf" | "glb" => load_gltf(path)?,
        _ => {
            return Err(Error::format(
                path,
                "extension",
                "expected an .obj, .gltf or .glb mesh",
            ))
        }
    };
    check_mesh(path, mesh)
}

/// The largest mesh file or glTF buffer lumitex reads: 4 GiB.
pub const MAX_MESH_BYTES: u64 = 4 << 30;

/// The largest vertex coordinate a mesh may have (its square stays far below f32::MAX).
pub const MAX_COORDINATE: f32 = 1e15;

fn check_mesh(path: &Path, mut mesh: Mesh) -> Result<Mesh> {
    if mesh.uvs.len() != mesh.positions.len() {
        mesh.uvs.clear();
    }
    if mesh.normals.len() != mesh.positions.len() {
        mesh.normals.clear();
    }
    if mesh.triangles.is_empty() {
        return Err(Error::format(path, "faces", "the mesh has no triangles"));
    }
    if let Some((i, p)) = mesh
        .positions
        .iter()
        .enumerate()
        .find(|(_, p)| !p.is_finite())
    {
        return Err(Error::format(
            path,
            "positions",
            format!("vertex {i} ({p}) is not finite"),
        ));
    }
    // Bounding boxes, their surface areas and ray distances square coordinates: keep
    // them far from f32's 3.4e38 so that no BVH builder or intersector overflows.
    if let Some((i, p)) = mesh
        .positions
        .iter()
        .enumerate()
        .find(|(_, p)| p.abs().max_element() > MAX_COORDINATE)
    {
        return Err(Error::format(
            path,
            "positions",
            format!("vertex {i} ({p}) lies beyond ±{MAX_COORDINATE:e}, the largest coordinate lumitex accepts"),
        ));
    }
    if mesh
        .triangles
        .iter()
        .flatten()
        .any(|&i| i as usize >= mesh.positions.len())
    {
        return Err(Error::format(path, "faces", "vertex index out of range"));
    }
    if mesh.triangles.len() > 50_000_000 {
        return Err(Error::limit(
            path,
            "faces",
            mesh.triangles.len() as u128,
            50_000_000,
        ));
    }
    Ok(mesh)
}

fn load_gltf(path: &Path) -> Result<Mesh> {
    let bytes = crate::input::read(path, "file size", MAX_MESH_BYTES)?;
    // GLB framing (glTF 2.0 §4.4.3): the declared length includes the 12-byte header (a
    // smaller one made the gltf crate's length arithmetic underflow).
    if bytes.starts_with(b"glTF") {
        let declared = bytes
            .get(8..12)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        if declared.is_none_or(|n| n < 12) {
            return Err(Error::format(
                path,
                "glb header.length",
                format!(
                    "{} is shorter than the 12-byte header it includes",
                    declared.map_or("missing".into(), |n| n.to_string())
                ),
            ));
        }
    }
    let g = gltf::Gltf::from_slice_without_validation(&bytes)
        .map_err(|e| Error::format(path, "gltf", e.to_string()))?;
    validate_gltf(path, g.document.as_json())?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for b in g.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => g.blob.clone().ok_or_else(|| {
                Error::format(
                    path,
                    format!("buffers[{}]", b.index()),
                    "refers to a binary chunk the file does not have",
                )
            })?,
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                return Err(Error::format(
                    path,
                    format!("buffers[{}].uri", b.index()),
                    "embedded data: URIs are not supported; use .glb or an external .bin",
                ))
            }
            gltf::buffer::Source::Uri(uri) => {
                let p = gltf_buffer_path(path, dir, b.index(), uri)?;
                crate::input::read(&p, "file size", MAX_MESH_BYTES)?
            }
        };
        if data.len() < b.length() {
            return Err(Error::format(
                path,
                format!("buffers[{}]", b.index()),
                format!("{} bytes, the file declares {}", data.len(), b.length()),
            ));
        }
        buffers.push(data);
    }
    let mut mesh = Mesh::default();
    let mut visit: Vec<(gltf::Node, glam::Mat4)> =
        match g.default_scene().or_else(|| g.scenes().next()) {
            Some(s) => s.nodes().map(|n| (n, glam::Mat4::IDENTITY)).collect(),
            None => Vec::new(),
        };
    // glTF 2.0 §3.5.3: the node hierarchy is a set of disjoint trees, so no node is
    // reached twice; one that is (a cycle, or a node with two parents) is an error rather
    // than an endless walk.
    let mut seen = vec![false; g.nodes().len()];
    while let Some((node, parent)) = visit.pop() {
        if std::mem::replace(&mut seen[node.index()], true) {
            return Err(Error::format(
                path,
                format!("nodes[{}]", node.index()),
                "is reached twice in the node hierarchy (a cycle, or two parents); glTF nodes form trees",
            ));
        }
        let m = parent * glam::Mat4::from_cols_array_2d(&node.transform().matrix());
        visit.extend(node.children().map(|c| (c, m)));
        let Some(gm) = node.mesh() else { continue };
        let normal_m = glam::Mat3::from_mat4(m).inverse().transpose();
        for prim in gm.primitives() {
            if prim.mode() != gltf::mesh::Mode::Triangles {
                continue;
            }
            check_layouts(path, &gm, &prim)?;
            let r = prim.reader(|b| buffers.get(b.index()).map(|d| d.as_slice()));
            let Some(pos) = r.read_positions() else {
                continue;
            };
            let field = format!("meshes[{}].primitives[{}]", gm.index(), prim.index());
            let base = mesh.positions.len() as u32;
            mesh.positions
                .extend(pos.map(|p| m.transform_point3(Vec3::from(p))));
            let n = mesh.positions.len() - base as usize;
            if let Some(a) = prim.get(&gltf::Semantic::Positions) {
                check_accessor(path, &format!("{field}.POSITION"), a.count(), n)?;
            }
            if let Some(t) = r.read_tex_coords(0) {
                mesh.uvs
                    .extend(t.into_f32().map(|t| Vec2::new(t[0], 1.0 - t[1])).take(n));
            }
            if let Some(no) = r.read_normals() {
                mesh.normals.extend(
                    no.map(|v| (normal_m * Vec3::from(v)).normalize_or_zero())
                        .take(n),
                );
            }
            let idx: Vec<u32> = match r.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..n as u32).collect(),
            };
            if let Some(a) = prim.indices() {
                check_accessor(path, &format!("{field}.indices"), a.count(), idx.len())?;
            }
            if idx.iter().any(|&i| i as usize >= n) {
                return Err(Error::format(
                    path,
                    format!("{field}.indices"),
                    "vertex index out of range",
                ));
            }
            mesh.triangles.extend(
                idx.chunks_exact(3)
                    .map(|t| [base + t[0], base + t[1], base + t[2]]),
            );
        }
    }
    Ok(mesh)
}

/// glTF 2.0 validation (the `gltf` crate's own rules), preceded by the one check its
/// validator assumes: a POSITION attribute that names an accessor which does not exist
/// made the validator index past the accessor list (found by the `mesh` fuzz target).
fn validate_gltf(path: &Path, root: &gltf::json::Root) -> Result<()> {
    use gltf::json::validation::Validate;
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            for (sem, index) in &prim.attributes {
                if index.value() >= root.accessors.len() {
                    return Err(Error::format(
                        path,
                        format!(
                            "meshes[{m}].primitives[{p}].attributes.{}",
                            match sem {
                                gltf::json::validation::Checked::Valid(s) => s.to_string(),
                                gltf::json::validation::Checked::Invalid => "?".into(),
                            }
                        ),
                        format!(
                            "names accessor {} of the {} the file has",
                            index.value(),
                            root.accessors.len()
                        ),
                    ));
                }
            }
        }
    }
    let mut first: Option<(String, String)> = None;
    let mut count = 0usize;
    root.validate(root, gltf::json::Path::new, &mut |at, e| {
        count += 1;
        if first.is_none() {
            first = Some((at().to_string(), e.to_string()));
        }
    });
    match first {
        None => Ok(()),
        Some((at, e)) => Err(Error::format(
            path,
            at,
            if count > 1 {
                format!("{e} (and {} more validation errors)", count - 1)
            } else {
                e
            },
        )),
    }
}

/// The accessors a primitive's reader will use must have the types glTF 2.0 §3.7.2.1
/// prescribes (the reader assumes them), a byte stride no smaller than one element, and
/// no sparse storage (which lumitex does not read).
fn check_layouts(path: &Path, gm: &gltf::Mesh, prim: &gltf::Primitive) -> Result<()> {
    use gltf::accessor::{DataType as D, Dimensions as N};
    let field = |what: &str| format!("meshes[{}].primitives[{}].{what}", gm.index(), prim.index());
    let mut uses: Vec<(String, gltf::Accessor, &[D], N)> = Vec::new();
    for (sem, a) in prim.attributes() {
        let (types, dims): (&[D], N) = match sem {
            gltf::Semantic::Positions | gltf::Semantic::Normals => (&[D::F32], N::Vec3),
            gltf::Semantic::TexCoords(0) => (&[D::F32, D::U8, D::U16], N::Vec2),
            _ => continue,
        };
        uses.push((field(&sem.to_string()), a, types, dims));
    }
    if let Some(a) = prim.indices() {
        uses.push((field("indices"), a, &[D::U8, D::U16, D::U32], N::Scalar));
    }
    for (name, a, types, dims) in uses {
        let bad = |msg: String| {
            Err(Error::format(
                path,
                format!("{name} (accessors[{}])", a.index()),
                msg,
            ))
        };
        if !types.contains(&a.data_type()) || a.dimensions() != dims {
            return bad(format!(
                "is {:?} {:?}; glTF requires {dims:?} of {types:?}",
                a.dimensions(),
                a.data_type()
            ));
        }
        if a.sparse().is_some() {
            return bad("is sparse; lumitex reads dense accessors only".into());
        }
        if let Some(stride) = a.view().and_then(|v| v.stride()) {
            if stride < a.size() {
                return bad(format!(
                    "its buffer view's byteStride {stride} is smaller than one element ({} bytes)",
                    a.size()
                ));
            }
        }
    }
    Ok(())
}

/// An accessor that claims more elements than its buffer view holds is refused (the
/// reader would silently stop at the view's end).
fn check_accessor(path: &Path, field: &str, claimed: usize, read: usize) -> Result<()> {
    if claimed == read {
        return Ok(());
    }
    Err(Error::format(
        path,
        field,
        format!("the accessor claims {claimed} elements but its buffer view holds {read}"),
    ))
}

/// Where an external glTF buffer lives: a relative path inside the model's own folder.
/// Absolute paths, `..`, URL schemes and symbolic links leading out of the folder are
/// refused, so a model can never make lumitex read files elsewhere (as the image-grid
/// sidecar's paths are confined too).
fn gltf_buffer_path(path: &Path, dir: &Path, index: usize, uri: &str) -> Result<PathBuf> {
    let field = format!("buffers[{index}].uri");
    let refuse = |why: &str| {
        Err(Error::format(
            path,
            field.clone(),
            format!("{uri:?} {why}; buffers must be relative paths inside the model's folder"),
        ))
    };
    let rel = Path::new(uri);
    if uri.contains("://") {
        return refuse("is a URL");
    }
    if rel.is_absolute() || uri.starts_with('/') || uri.starts_with('\\') {
        return refuse("is an absolute path");
    }
    if rel.components().any(|c| {
        !matches!(
            c,
            std::path::Component::Normal(_) | std::path::Component::CurDir
        )
    }) {
        return refuse("leaves the model's folder");
    }
    let p = dir.join(rel);
    if let (Ok(real), Ok(root)) = (p.canonicalize(), dir.canonicalize()) {
        if !real.starts_with(&root) {
            return refuse("links outside the model's folder");
        }
    }
    Ok(p)
}

/// Checks every face's `v/vt/vn` indices against the counts the file declares before
/// tobj reads them: tobj multiplies indices unchecked (`vt * 2`), so a huge one overflowed
/// (found by the `mesh` fuzz target). OBJ indices are 1-based, or negative (relative).
fn check_obj_indices(path: &Path, text: &str) -> Result<()> {
    // tobj resolves indices as it reads, against the entries read so far.
    let (mut nv, mut nvt, mut nvn) = (0i64, 0i64, 0i64);
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => nv += 1,
            Some("vt") => nvt += 1,
            Some("vn") => nvn += 1,
            Some("f") | Some("l") | Some("p") => {
                for w in words {
                    for (k, part) in w.split('/').enumerate().take(3) {
                        if part.is_empty() {
                            continue;
                        }
                        let (n, what) = [(nv, "v"), (nvt, "vt"), (nvn, "vn")][k];
                        let ok = part
                            .parse::<i64>()
                            .is_ok_and(|x| x != 0 && x.unsigned_abs() <= n as u64);
                        if !ok {
                            return Err(Error::format(
                                path,
                                format!("line {}", i + 1),
                                format!(
                                    "face index '{}' is not one of the {n} {what} entries before it",
                                    part.chars().take(24).collect::<String>()
                                ),
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// Reads an OBJ once: its indices are checked on the text, which tobj then parses from
/// memory. Materials are never opened (lumitex does not use them), so an OBJ's `mtllib`
/// cannot make lumitex read files elsewhere.
fn load_obj(path: &Path) -> Result<Mesh> {
    let bytes = crate::input::read(path, "file size", MAX_MESH_BYTES)?;
    let text = String::from_utf8_lossy(&bytes);
    check_obj_indices(path, &text)?;
    let (models, _) = tobj::load_obj_buf(
        &mut text.as_bytes(),
        &tobj::LoadOptions {
            triangulate: true,
            single_index: true,
            ignore_points: true,
            ignore_lines: true,
        },
        |_| Err(tobj::LoadError::OpenFileFailed),
    )
    .map_err(|e| Error::format(path, "obj", e.to_string()))?;
    let mut mesh = Mesh::default();
    for m in models {
        let mm = &m.mesh;
        let base = mesh.positions.len() as u32;
        let n = mm.positions.len() / 3;
        mesh.positions.extend(
            mm.positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        if mm.texcoords.len() == n * 2 {
            mesh.uvs
                .extend(mm.texcoords.chunks_exact(2).map(|t| Vec2::new(t[0], t[1])));
        }
        if mm.normals.len() == n * 3 {
            mesh.normals.extend(
                mm.normals
                    .chunks_exact(3)
                    .map(|p| Vec3::new(p[0], p[1], p[2])),
            );
        }
        for tri in mm.indices.chunks_exact(3) {
            if tri.iter().any(|&i| i as usize >= n) {
                return Err(Error::format(
                    path,
                    format!("object '{}' face", m.name),
                    "vertex index out of range",
                ));
            }
            mesh.triangles
                .push([base + tri[0], base + tri[1], base + tri[2]]);
        }
    }
    Ok(mesh)
}

/// The `k`-th of Levoy's 6 slabs around a bounding cube (centre `c`, half-size `r`): the
/// UV plane is the cube face on side ±axis; with [`ViewParam::Plane`] the ST plane is
/// parallel at `distance` further out, 3× wider (Levoy's: lines more than ~45° off the
/// face's normal miss it, and oblique eyes see holes); with [`ViewParam::Hemisphere`] the
/// ST is every direction leaving the face outwards, so every line that enters the cube
/// is served by the face it enters through. Normals point outwards.
pub fn cube_slab(c: Vec3, r: f32, k: usize, distance: f32, st: ViewParam) -> SlabGeometry {
    let axis = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z][k % 6];
    let (a, b) = axis.any_orthonormal_pair();
    let (a, b) = if a.cross(b).dot(axis) > 0.0 {
        (a, b)
    } else {
        (b, a)
    };
    let face = c + axis * r;
    let uv = Plane::new(face - (a + b) * r, a * 2.0 * r, b * 2.0 * r);
    match st {
        ViewParam::Plane => {
            let st = face + axis * distance;
            SlabGeometry {
                uv,
                st: Plane::new(st - (a + b) * 3.0 * r, a * 6.0 * r, b * 6.0 * r),
            }
        }
        ViewParam::Hemisphere => SlabGeometry {
            uv,
            st: Plane::hemisphere(axis * distance, a * 6.0 * r, b * 6.0 * r),
        },
    }
}

/// The scene [`capture_mesh`] captures: the mesh shaded plastic under `lighting`'s key
/// light (a direct ray trace of it is the ground truth of its light field's views).
pub fn object_scene(mesh: Mesh, lighting: &Lighting) -> crate::trace::Scene {
    let mut b = SceneBuilder::default();
    b.lights.push(crate::trace::Light::Distant {
        to_light: lighting.to_light,
        colour: Vec3::splat(lighting.intensity),
    });
    b.ambient = Vec3::splat(lighting.ambient);
    let m = b.material(Material::plastic(Vec3::new(0.55, 0.6, 0.45)));
    b.add_mesh(mesh, m);
    let mut scene = b.build();
    scene.shadows = lighting.shadows;
    scene
}

/// What [`capture_mesh`] captures: `slabs` (1..=6) faces of the bounding cube, their
/// views parameterised by `st` ([`cube_slab`]), `counts` samples each, `spp`×`spp`
/// stratified rays per sample jittered by `seed`.
#[derive(Clone, Copy, Debug)]
pub struct ObjectCapture {
    pub slabs: usize,
    pub st: ViewParam,
    pub counts: Counts,
    pub spp: u32,
    pub seed: u64,
}

/// An object light field (Levoy's cube, thesis Fig 3.8): `slabs` (1..=6) slabs around a
/// mesh, shaded plastic under a key light, their views parameterised by `st`
/// ([`cube_slab`]).
pub fn capture_mesh(
    mesh: Mesh,
    req: &ObjectCapture,
    lighting: &Lighting,
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<LightField> {
    let ObjectCapture {
        slabs,
        st,
        counts,
        spp,
        seed,
    } = *req;
    if !(1..=6).contains(&slabs) {
        return Err(Error::param("slabs", format!("{slabs} is outside 1..=6")));
    }
    let (lo, hi) = mesh.positions.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(l, h), p| (l.min(*p), h.max(*p)),
    );
    let c = (lo + hi) * 0.5;
    let r = ((hi - lo).max_element() * 0.5 * 1.05).max(1e-6);
    let scene = object_scene(mesh, lighting);
    let mut lf = LightField::default();
    for k in 0..slabs {
        let g = cube_slab(c, r, k, 2.0 * r, st);
        lf.slabs.push(capture_slab_aa(
            g,
            counts,
            spp,
            seed + k as u64,
            progress,
            |ray| scene.radiance(ray),
        )?);
    }
    lf.metadata.push((
        "object".into(),
        format!("{slabs} slabs around a mesh, cube centre {c} half-size {r}"),
    ));
    Ok(lf)
}

/// The thesis's noise pictures: Catmull-Rom lattice noise (Fig 3.1), turbulence
/// (Fig 3.2) and the flame colour texture of the hairs. RGBA8.
pub fn noise_picture(
    kind: &str,
    width: u32,
    height: u32,
    scale: f32,
    seed: u64,
) -> Result<Vec<u8>> {
    if width == 0 || height == 0 || width > 8192 || height > 8192 {
        return Err(Error::param(
            "size",
            format!("{width}x{height} is outside 1..=8192 per side"),
        ));
    }
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::param("scale", format!("{scale} must be positive")));
    }
    let noise = LatticeNoise::new(seed);
    let spline = ColourSpline(vec![
        Vec3::new(0.03, 0.012, 0.004),
        Vec3::new(0.2, 0.09, 0.025),
        Vec3::new(0.68, 0.45, 0.2),
    ]);
    let octaves = octaves_for_width(scale / width as f32);
    let f: Box<dyn Fn(f32, f32) -> Vec3 + Sync> = match kind {
        "lattice" => Box::new(|x, y| Vec3::splat(noise.noise(Vec3::new(x, y, 0.37)) + 0.5)),
        "turbulence" => Box::new(|x, y| {
            Vec3::splat((noise.turbulence(Vec3::new(x, y, 0.37), octaves) * 2.0).min(1.0))
        }),
        "flame" => Box::new(|x, y| {
            spline
                .at(1.0 - y / scale
                    + 0.8 * (noise.turbulence(Vec3::new(x, y, 0.37), octaves) - 0.15))
        }),
        _ => {
            return Err(Error::param(
                "kind",
                format!("unknown noise '{kind}' (lattice, turbulence, flame)"),
            ))
        }
    };
    use rayon::prelude::*;
    let mut px = vec![0u8; (width * height * 4) as usize];
    px.par_chunks_mut(width as usize * 4)
        .enumerate()
        .for_each(|(row, line)| {
            for (col, p) in line.chunks_exact_mut(4).enumerate() {
                let (x, y) = (
                    (col as f32 + 0.5) / width as f32 * scale,
                    (row as f32 + 0.5) / height as f32 * scale,
                );
                let c = f(x, y);
                let lin = if kind == "flame" {
                    c
                } else {
                    c.map(crate::color::srgb_to_linear)
                };
                p.copy_from_slice(&crate::color::linear_premul_to_rgba8(lin.extend(1.0)));
            }
        });
    Ok(px)
}

#[cfg(test)]
mod tests {

    #[test]
    fn patch_descriptions_read_back_through_set() {
        for name in ["fur", "wicker", "grass", "fur-edge"] {
            let mut p = PatchKind::named(name).unwrap();
            if name != "wicker" {
                p.set("seed", "7").unwrap();
            }
            let text = p.describe();
            assert!(!text.contains('{') && !text.contains("Vec3"), "{text}");
            let mut q = PatchKind::named(name).unwrap();
            for kv in text.split_whitespace() {
                let (k, v) = kv.split_once('=').unwrap();
                q.set(k, v).unwrap_or_else(|e| panic!("{name}: {kv}: {e}"));
            }
            // Colours pass through 4-decimal sRGB text: equal to within that rounding.
            assert_eq!(q.describe(), text, "{name}");
        }
    }

    use super::*;

    /// A quad (2 triangles) with UVs in a buffer, under a node translated by (0, 0, 5).
    fn quad_buffer() -> Vec<u8> {
        let pos: [f32; 12] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0];
        let uv: [f32; 8] = [0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
        let idx: [u16; 6] = [0, 1, 2, 0, 2, 3];
        let mut b: Vec<u8> = pos
            .iter()
            .chain(uv.iter())
            .flat_map(|f| f.to_le_bytes())
            .collect();
        b.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
        b
    }

    fn quad_json(uri: Option<&str>, len: usize) -> String {
        let buffer = match uri {
            Some(u) => format!(r#"{{"byteLength":{len},"uri":"{u}"}}"#),
            None => format!(r#"{{"byteLength":{len}}}"#),
        };
        format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0,"translation":[0,0,5]}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1}},"indices":2}}]}}],
"buffers":[{buffer}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":32}},{{"buffer":0,"byteOffset":80,"byteLength":12}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
{{"bufferView":1,"componentType":5126,"count":4,"type":"VEC2"}},{{"bufferView":2,"componentType":5123,"count":6,"type":"SCALAR"}}]}}"#
        )
    }

    #[test]
    fn gltf_and_glb_meshes_load_with_node_transforms() {
        let dir = tempfile::tempdir().unwrap();
        let buf = quad_buffer();
        std::fs::write(dir.path().join("q.bin"), &buf).unwrap();
        std::fs::write(
            dir.path().join("q.gltf"),
            quad_json(Some("q.bin"), buf.len()),
        )
        .unwrap();
        let m = load_mesh(&dir.path().join("q.gltf")).unwrap();
        assert_eq!(
            (m.positions.len(), m.triangles.len(), m.uvs.len()),
            (4, 2, 4)
        );
        assert!((m.positions[2] - Vec3::new(1.0, 1.0, 5.0)).length() < 1e-6);
        // glTF's v runs down the texture: lumitex flips it so v increases up the image.
        assert_eq!(m.uvs[0], Vec2::new(0.0, 0.0));
        // The same as .glb: 12-byte header, JSON chunk, BIN chunk (4-byte aligned).
        let mut json = quad_json(None, buf.len()).into_bytes();
        while json.len() % 4 != 0 {
            json.push(b' ');
        }
        let mut bin = buf.clone();
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        let total = 12 + 8 + json.len() + 8 + bin.len();
        let mut glb = Vec::new();
        glb.extend(b"glTF");
        glb.extend(2u32.to_le_bytes());
        glb.extend((total as u32).to_le_bytes());
        glb.extend((json.len() as u32).to_le_bytes());
        glb.extend(b"JSON");
        glb.extend(&json);
        glb.extend((bin.len() as u32).to_le_bytes());
        glb.extend(b"BIN\0");
        glb.extend(&bin);
        std::fs::write(dir.path().join("q.glb"), &glb).unwrap();
        let g = load_mesh(&dir.path().join("q.glb")).unwrap();
        assert_eq!(g.positions, m.positions);
        // Broken: missing buffer file, truncated glb.
        std::fs::remove_file(dir.path().join("q.bin")).unwrap();
        assert!(load_mesh(&dir.path().join("q.gltf"))
            .unwrap_err()
            .to_string()
            .contains("q.bin"));
        std::fs::write(dir.path().join("t.glb"), &glb[..glb.len() / 2]).unwrap();
        assert!(load_mesh(&dir.path().join("t.glb"))
            .unwrap_err()
            .to_string()
            .contains("t.glb"));
    }
}
#[cfg(test)]
mod far_rays {
    use super::*;

    /// Cameras at infinity start their rays 100 units out; the fur they see must be the
    /// fur a ray started just above it sees (it was 30 % brighter: hairs missed for the
    /// precision of a far origin).
    #[test]
    fn a_ray_from_far_away_sees_the_fur_a_near_one_sees() {
        let PatchKind::Fur(p) = PatchKind::named("fur").unwrap() else {
            unreachable!()
        };
        let light = Lighting::default();
        let scene = patch::fur_scene(&p, &light, 2.0).build();
        let d = -Vec3::new(1.0, 0.2, 1.0).normalize();
        let mean = |distance: f32| {
            (0..400)
                .map(|k| {
                    let at = Vec3::new(
                        0.3 + (k % 20) as f32 * 0.02,
                        0.3 + (k / 20) as f32 * 0.02,
                        0.0,
                    );
                    scene.radiance(&crate::lightfield::Ray::new(at - d * distance, d))
                })
                .sum::<glam::Vec4>()
                / 400.0
        };
        let (near, far) = (mean(0.5), mean(100.0));
        assert!(near.w > 0.99, "{near}");
        assert!((near - far).abs().max_element() < 1e-4, "{near} vs {far}");
    }
}
