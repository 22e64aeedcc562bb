//! `lumitex`: a thin command line over the `lumitex` library. Each subcommand parses its
//! flags and calls one function of `lumitex::app` (or `lumitex::demo`).
//!
//! Exit status: 0 success, 1 failure while rendering or writing, 2 bad input (flags,
//! files, scenes).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod viewer;
use lumitex::frames::FrameRange;
use lumitex::glam::Vec3;
use lumitex::lightfield::grid::{Align as GridAlign, GridFormat, GridGeometry};
use lumitex::lightfield::{Camera, Counts, Filter};

#[derive(Parser)]
#[command(
    name = "lumitex",
    version,
    about = "Dynamic light textures: author, store, view, animate and tile 4D light fields (Brooks 1999)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Clone)]
struct CameraArgs {
    /// Eye position X,Y,Z.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    eye: Vec3,
    /// Point looked at X,Y,Z.
    #[arg(long = "look-at", value_parser = parse_vec3, allow_hyphen_values = true)]
    look_at: Vec3,
    /// Up vector X,Y,Z.
    #[arg(long, value_parser = parse_vec3, default_value = "0,1,0", allow_hyphen_values = true)]
    up: Vec3,
    /// Vertical field of view in degrees.
    #[arg(long, default_value_t = 40.0, allow_hyphen_values = true)]
    fov: f32,
    /// Image size WxH.
    #[arg(long, value_parser = parse_size, default_value = "512x512")]
    size: (u32, u32),
}

impl CameraArgs {
    fn camera(&self) -> Camera {
        Camera {
            eye: self.eye,
            look_at: self.look_at,
            up: self.up,
            fov_deg: self.fov,
            width: self.size.0,
            height: self.size.1,
        }
    }
}

#[derive(clap::Args, Clone)]
struct WarpArgs {
    /// Displacement field: turbulence, wind, spline, slider or repulse.
    #[arg(long)]
    warp: Option<String>,
    /// Amplitude of the --warp field.
    #[arg(long, allow_hyphen_values = true)]
    amplitude: Option<f32>,
    /// Speed of the --warp field (noise cells or helix turns per second).
    #[arg(long, allow_hyphen_values = true)]
    speed: Option<f32>,
    /// Further parameters of the --warp field, key=value (repeatable), e.g. frequency=6.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// TOML file of [[warp]] and [[vortex]] tables with keyframes (see docs/warps.md).
    #[arg(long)]
    warps: Option<PathBuf>,
}

impl WarpArgs {
    /// The warps of a command that renders one time.
    fn load(&self) -> lumitex::Result<lumitex::animate::config::Warps> {
        self.load_looped(None)
    }

    /// The warps of an animation `length` seconds long (what `loop = true` loops over).
    fn load_looped(&self, length: Option<f32>) -> lumitex::Result<lumitex::animate::config::Warps> {
        use lumitex::animate::config;
        let mut w = match &self.warps {
            Some(p) => config::load_warps_looped(p, length)?,
            None => config::parse_warps(std::path::Path::new("<none>"), "")?,
        };
        if let Some(kind) = &self.warp {
            let f = config::warp_from_flags_looped(
                kind,
                self.amplitude,
                self.speed,
                &self.set,
                length,
            )?;
            w.field.0.extend(f.field.0);
        } else if self.amplitude.is_some() || self.speed.is_some() || !self.set.is_empty() {
            return Err(lumitex::Error::Param {
                field: "warp".into(),
                message: "--amplitude, --speed and --set need --warp KIND".into(),
            });
        }
        if w.is_empty() {
            return Err(lumitex::Error::Param {
                field: "warp".into(),
                message: "give --warp KIND or --warps FILE".into(),
            });
        }
        Ok(w)
    }
}

#[derive(Subcommand)]
enum Command {
    /// Slabs, sample counts, bytes raw and on disk, codec, checksum status.
    Info {
        /// The light field: .lfz, .lif or an image-grid folder.
        file: PathBuf,
    },
    /// Render a new view of a light field (lightpack's lifview).
    View {
        /// The light field: .lfz, .lif or an image-grid folder.
        file: PathBuf,
        #[command(flatten)]
        camera: CameraArgs,
        /// Reconstruction filter: nearest, uv, st or quadrilinear.
        #[arg(long, default_value = "quadrilinear")]
        filter: Filter,
        /// Opaque background R,G,B in 0..1 (sRGB); transparent when absent.
        #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
        background: Option<Vec3>,
        /// Light direction X,Y,Z in the field's frame (relightable fields only; default the
        /// authoring light 0.35,0.45,1).
        #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
        light: Option<Vec3>,
        /// The PNG to write.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Import a folder of camera images (Stanford archive, HCI benchmark, a naming pattern) as one slab.
    Import {
        /// The folder of camera images (and parameters.cfg or lumitex-grid.txt).
        dir: PathBuf,
        /// stanford, hci, pattern or lumitex (detected when absent).
        #[arg(long)]
        format: Option<String>,
        /// File naming for --format pattern, e.g. 'cam_{t:02}_{s:02}.png' ({s}, {t}, {i}).
        #[arg(long)]
        pattern: Option<String>,
        /// Camera grid SxT for --format pattern.
        #[arg(long, value_parser = parse_size)]
        grid: Option<(u32, u32)>,
        /// Distance from the camera plane to the focal plane (stanford, pattern; HCI and
        /// lumitex grids carry their own and refuse it). Default: the ST plane's larger
        /// side.
        #[arg(long, allow_hyphen_values = true)]
        focus: Option<f32>,
        /// Camera (ST) plane size WxH (stanford, pattern). Default: stanford, the camera
        /// positions in the file names spread half a spacing beyond the outer cameras;
        /// pattern, one unit per camera (S x T).
        #[arg(long = "st-size", value_parser = parse_fsize, allow_hyphen_values = true)]
        st_size: Option<(f32, f32)>,
        /// Focal (UV) plane size WxH: the region the images cover there (stanford,
        /// pattern). Default: the ST plane's size.
        #[arg(long = "uv-size", value_parser = parse_fsize, allow_hyphen_values = true)]
        uv_size: Option<(f32, f32)>,
        /// Re-align the views (stanford, pattern): `auto` finds the disparity (px per
        /// camera) that best aligns them — the scene's dominant depth — and shifts each view
        /// to put that depth on the focal plane; a number uses that disparity. Default: the
        /// images as they are (their zero-disparity plane is the focal plane). The chosen
        /// disparity is printed and recorded in the file.
        #[arg(long, value_parser = parse_align, allow_hyphen_values = true)]
        align: Option<GridAlign>,
        /// Output .lfz or .lif.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Write one PNG per ST camera, a contact sheet and the geometry sidecar into DIR.
    Export {
        /// The light field to export.
        file: PathBuf,
        /// The folder to write (created if missing).
        dir: PathBuf,
    },
    /// Contact sheet of a slab's ST images (thesis Fig 3.4).
    Sheet {
        /// The light field.
        file: PathBuf,
        /// Which slab (0-based).
        #[arg(long, default_value_t = 0)]
        slab: usize,
        /// Largest side of the sheet in pixels (ST images are subsampled to fit).
        #[arg(long = "max-size", default_value_t = 2048)]
        max_size: u32,
        /// The PNG to write.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Compress a light field into an .lfz: vq (Levoy & Hanrahan's vector quantisation, lossy, rendered without inflating), avq (aligned VQ: each ST camera shifted onto its block's first camera first; better on fur at the same ratio), zstd or raw (lossless); prints the ratio against raw RGBA8 and the PSNR over all samples.
    Compress {
        /// The light field to read (.lfz, .lif or an image-grid folder).
        input: PathBuf,
        /// The .lfz to write.
        output: PathBuf,
        /// vq, avq, zstd or raw.
        #[arg(long, default_value = "vq")]
        codec: lumitex::app::CompressCodec,
        /// VQ codewords (1..=65536; 16384 as Levoy & Hanrahan).
        #[arg(long, default_value_t = lumitex::lightfield::vq::DEFAULT_CODEBOOK)]
        codebook: u32,
        /// VQ block UxVxSxT, each side 1, 2, 4 or 8 (2x2x2x2 as Levoy & Hanrahan).
        #[arg(long, value_parser = parse_res, default_value = "2x2x2x2")]
        block: Counts,
        /// Seed of the VQ training sample; same seed, same file.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// k-means iterations per codebook level.
        #[arg(long, default_value_t = 8)]
        iterations: u32,
        /// zstd level of the chunks (1..=22).
        #[arg(long, default_value_t = 9)]
        level: i32,
        /// Print {"ratio": …, "psnr": …, "seconds": …} (psnr null when exact) instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Convert between .lfz, .lif and image-grid folders (by extension; no extension = folder).
    Convert {
        /// The light field to read (.lfz, .lif or an image-grid folder).
        input: PathBuf,
        /// The file to write: .lfz, .lif, or a path without extension for an image grid.
        output: PathBuf,
        /// Vector-quantise the field (2x2x2x2 blocks) and write a VQ .lif (codebook and
        /// indices, gzipped whole as lightpack stored them) or a VQ .lfz.
        #[arg(long)]
        vq: bool,
        /// Codewords for --vq.
        #[arg(long, default_value_t = lumitex::lightfield::vq::DEFAULT_CODEBOOK)]
        codebook: u32,
    },
    /// Animate a light field by displacing its ST grid (thesis 3.2): a PNG per frame, GIF, APNG.
    Animate {
        /// The light field to animate.
        file: PathBuf,
        #[command(flatten)]
        warp: WarpArgs,
        /// Frames, half-open as in Rust: 0..48 is 48 frames; A..=B is inclusive.
        #[arg(long, default_value = "0..48")]
        frames: FrameRange,
        /// Frames per second: frame N shows time N / fps (GIF delays are whole
        /// hundredths of a second, so a GIF plays at the nearest such rate).
        #[arg(long, default_value_t = 24.0, allow_hyphen_values = true)]
        fps: f32,
        #[command(flatten)]
        camera: CameraArgs,
        /// Reconstruction filter: nearest, uv, st or quadrilinear.
        #[arg(long, default_value = "quadrilinear")]
        filter: Filter,
        /// Opaque background R,G,B in 0..1 (sRGB); transparent when absent.
        #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
        background: Option<Vec3>,
        /// Evaluate the field at every pixel (default: on a per-frame grid, bilinearly).
        #[arg(long)]
        exact: bool,
        /// Folder for frame_NNNN.png.
        #[arg(short, long)]
        output: PathBuf,
        /// Also write the sequence as an animated GIF here.
        #[arg(long)]
        gif: Option<PathBuf>,
        /// Also write the sequence as an animated PNG (APNG) here.
        #[arg(long)]
        apng: Option<PathBuf>,
    },
    /// Picture of a displacement field: a time slice (Fig 3.6) or the displaced ST grid (Fig 3.9-3.11).
    WarpPlot {
        #[command(flatten)]
        warp: WarpArgs,
        /// Time in seconds.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        time: f32,
        /// Picture size WxH.
        #[arg(long, value_parser = parse_size, default_value = "512x512")]
        size: (u32, u32),
        /// Component of a slice: s or t.
        #[arg(long, default_value = "s")]
        component: String,
        /// Slice grey mapping: thesis (Fig 3.6) or signed (mid grey at zero).
        #[arg(long, default_value = "thesis")]
        style: String,
        /// Draw the displaced ST grid instead of a slice.
        #[arg(long)]
        grid: bool,
        /// Grid lines per axis with --grid.
        #[arg(long, default_value_t = 17)]
        lines: u32,
        /// The PNG to write.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Ray trace a procedural patch into a light texture slab (fur, wicker, grass) or the fur's edge light field.
    Author {
        /// fur, wicker, grass or fur-edge.
        patch: String,
        /// Resolution UxVxSxT.
        #[arg(long, value_parser = parse_res, default_value = "128x128x16x16")]
        res: Counts,
        /// Height of the ST plane above the patch (edge fields: its distance from the edge).
        /// With `--st plane` lower heights capture steeper views (see
        /// `lumitex::author::request::DEFAULT_HEIGHT`); with `--st hemisphere` it only
        /// scales how far warps tilt the views.
        #[arg(long, default_value_t = lumitex::author::request::DEFAULT_HEIGHT, allow_hyphen_values = true)]
        height: f32,
        /// How a light texture's views are parameterised: hemisphere (every direction to
        /// grazing, evenly in angle; no seams at oblique views) or plane (the thesis's
        /// camera plane above the patch; views beyond its border clamp). Edge fields always
        /// use a plane.
        #[arg(long, default_value = "hemisphere")]
        st: lumitex::author::request::ViewParam,
        /// Stratified samples per axis per light field sample (N×N rays).
        #[arg(long, default_value_t = 2)]
        spp: u32,
        /// Random seed of the patch (hair placement, noise); same seed, same field.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Patch parameters key=value (repeatable), e.g. density=50, length=0.2, tip=0.9,0.8,0.6.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Skip shadow rays (faster; fur loses its self-shadowing).
        #[arg(long = "no-shadows")]
        no_shadows: bool,
        /// Crop margin: capture only [C, 1-C]² of the patch (thesis 4.2), e.g. with --set periodic=false.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        crop: f32,
        /// Relightable: capture under K key light directions over the whole sphere (K = 4m²+2:
        /// 6, 18, 38, 66, …) plus ambient only, K+1 slabs; renders then follow the scene's
        /// lights. 0 = lit once (baked).
        #[arg(long, default_value_t = 0)]
        lights: u32,
        /// How capture rays find the hairs: bins (each ST camera at infinity sorts the
        /// patch's hairs along its direction once and bins them over the patch; its rays
        /// walk their bin front to back, stopping once opaque; edge fields march the grid),
        /// grid (a uniform grid marched front to back per ray) or bvh (every hit through
        /// the BVH, then sorted: the slower reference). The same camera-ray hits each way.
        #[arg(long, default_value = "bins")]
        traversal: lumitex::author::request::Traversal,
        /// Self-shadowing: map (a deep opacity map of the periodic fur patch, read per
        /// layer: faster, within 42 dB of traced) or traced (a shadow ray per layer, the
        /// reference; other patches always trace).
        #[arg(long, default_value = "map")]
        shadows: lumitex::author::request::Shadows,
        /// The light field file to write (.lfz, .lif or an image-grid folder).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Capture a light field of a mesh (OBJ, glTF or GLB) in up to 6 slabs around it (Levoy's cube).
    Capture {
        /// The mesh: .obj, .gltf (external buffers beside it) or .glb.
        mesh: PathBuf,
        /// Slabs 1..=6: the faces of the bounding cube, +X, −X, +Y, −Y, +Z, −Z in turn.
        #[arg(long, default_value_t = 6)]
        slabs: usize,
        /// How each slab's views are parameterised: hemisphere (every direction leaving
        /// its face: every eye outside the cube is served) or plane (Levoy's ST plane,
        /// 3× the face at twice its half-size out: oblique eyes see holes).
        #[arg(long, default_value = "hemisphere")]
        st: lumitex::author::request::ViewParam,
        /// Resolution of each slab UxVxSxT.
        #[arg(long, value_parser = parse_res, default_value = "64x64x16x16")]
        res: Counts,
        /// Stratified samples per axis per light field sample (N×N rays).
        #[arg(long, default_value_t = 1)]
        spp: u32,
        /// Random seed of the sample jitter.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Skip shadow rays (faster; no self-shadowing).
        #[arg(long = "no-shadows")]
        no_shadows: bool,
        /// The light field file to write (.lfz or .lif).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Pictures of the procedural noise: lattice (Fig 3.1), turbulence (Fig 3.2), flame.
    Noise {
        /// lattice (Fig 3.1), turbulence (Fig 3.2) or flame.
        #[arg(long, default_value = "lattice")]
        kind: String,
        /// Picture size WxH.
        #[arg(long, value_parser = parse_size, default_value = "256x256")]
        size: (u32, u32),
        /// Lattice cells across the picture.
        #[arg(long, default_value_t = 8.0, allow_hyphen_values = true)]
        scale: f32,
        /// Random seed of the lattice.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The PNG to write.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Tile a light texture over a surface (thesis 4.1): a built-in one or a mesh with UVs; optional warp at --time.
    Texture {
        /// The light texture (a light field authored with `lumitex author`).
        file: PathBuf,
        /// plane, sheet, sphere, torus, hat, teapot (even tiles), teapot-bands (the first, banded layout), or a mesh file with UVs (.obj, .gltf, .glb).
        #[arg(long, default_value = "teapot")]
        surface: String,
        /// Tiles along O_u, O_v.
        #[arg(long, value_parser = parse_tiles, default_value = "8,6", allow_hyphen_values = true)]
        tiles: (f32, f32),
        /// Colour R,G,B (sRGB 0..1) of the surface under the fur, seen where it is sparse.
        #[arg(long, value_parser = parse_vec3, default_value = "0.24,0.14,0.07", allow_hyphen_values = true)]
        base: Vec3,
        /// Opaque background R,G,B in 0..1 (sRGB); transparent when absent.
        #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
        background: Option<Vec3>,
        /// Reconstruction filter: nearest, uv, st or quadrilinear.
        #[arg(long, default_value = "quadrilinear")]
        filter: Filter,
        /// Time in seconds for --warp/--warps.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        time: f32,
        #[command(flatten)]
        warp: WarpArgs,
        /// Direction towards the light X,Y,Z.
        #[arg(long, value_parser = parse_vec3, default_value = "0.4,0.8,0.5", allow_hyphen_values = true)]
        light: Vec3,
        /// Silhouette grafting (thesis 4.4): outer shell depth d in world units (needs --edge).
        #[arg(long, allow_hyphen_values = true)]
        shell: Option<f32>,
        /// Edge light field (`lumitex author fur-edge`), front-lit.
        #[arg(long)]
        edge: Option<PathBuf>,
        /// Back-lit edge light field, used where the light is behind the silhouette.
        #[arg(long)]
        edge_back: Option<PathBuf>,
        /// M_u from the surface coordinates: u:C, v:C, avg:C,K (thesis 4.4) or sum:C,K
        /// ((C·O_u + K·O_v) mod 1); default sum with C, K = the tiles.
        #[arg(long)]
        mu: Option<String>,
        /// M_v: visible (the height where the ray through the fur turns half opaque),
        /// height (its closest approach above the surface) or chord[:R] (1 − |P − Q|/R).
        #[arg(long, default_value = "visible")]
        mv: String,
        /// Varying silhouette size (Fig 4.12): noise:AMOUNT,FREQUENCY[,SEED] scales the shell
        /// depth and the texture's depth by 1 + AMOUNT·noise(P·FREQUENCY).
        #[arg(long)]
        scale: Option<String>,
        /// Seam filter width, a fraction of a tile (thesis 4.2; 0 = off).
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        seam_width: f32,
        /// Plain shading of the same surface (no light texture, no silhouettes).
        #[arg(long)]
        untextured: bool,
        /// Paint the ray classes of Table 3 (regular grey, silhouette white; tinted by a
        /// varying --scale) instead of the texture (thesis Fig 4.9, 4.12).
        #[arg(long)]
        classes: bool,
        /// Print the frame's statistics (Table 5) as one JSON line on standard output.
        #[arg(long)]
        stats: bool,
        /// Camera samples per pixel: N for N×N (stratum centres, box-filtered), for
        /// antialiased edges and silhouettes.
        #[arg(long, default_value_t = 1)]
        spp: u32,
        /// Mip-mapped light field look-ups: on (each pixel reads the UV levels its footprint
        /// covers; distant fur is filtered, not aliased), full (UV and ST levels) or off
        /// (one base look-up per pixel, as in the thesis).
        #[arg(long, default_value = "on")]
        lod: lumitex::texture::Lod,
        #[command(flatten)]
        camera: CameraArgs,
        /// The PNG to write.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Time whole frames: new views of the demo light field with every filter, as ratios to nearest.
    Bench {
        /// Light field resolution UxVxSxT [default: 256x256x32x32; --seams: 128x128x16x16,
        /// the authoring default].
        #[arg(long, value_parser = parse_res)]
        res: Option<Counts>,
        /// Frame size WxH (--seams: the width, square frames).
        #[arg(long, value_parser = parse_size, default_value = "500x500")]
        size: (u32, u32),
        /// Frames per filter.
        #[arg(long, default_value_t = 24)]
        frames: usize,
        /// Time the furry teapot instead (silhouettes + wind, texture only, untextured; Table 5).
        #[arg(long)]
        texture: bool,
        /// Rendering from a compressed field: the furry teapot (silhouettes + wind) with its
        /// fur field vector-quantised (plain VQ, then aligned VQ) against the same field raw (--field FILE, else
        /// authored at --res), frame times as a ratio, the codec's ratio and PSNR, memory
        /// and look-ups per second from each.
        #[arg(long)]
        codec: bool,
        /// The fur light field for --codec (e.g. one authored at 256x256x32x32).
        #[arg(long)]
        field: Option<PathBuf>,
        /// VQ codewords for --codec.
        #[arg(long, default_value_t = lumitex::lightfield::vq::DEFAULT_CODEBOOK)]
        codebook: u32,
        /// Time relighting: the furry teapot with relightable fields (18 light directions)
        /// under one and two lights, as ratios to the same frame with baked fields.
        #[arg(long)]
        relight: bool,
        /// Light texture against the reference renderer (PSNR, SSIM per region, speed) for
        /// the furry teapot (static and in wind), the fur hat, a furry sphere and the
        /// wicker teapot; side-by-side pictures into --output.
        #[arg(long)]
        fidelity: bool,
        /// Seams at oblique and grazing views: a 3×3 fur light texture on the plane at 0°,
        /// 45°, 60° and 75° from its normal, with the thesis's ST plane and with the
        /// hemisphere of directions — the seam measure and the PSNR against the reference;
        /// seams.png into --output.
        #[arg(long)]
        seams: bool,
        /// Repetition (thesis 4.3): a large plane of fur (12×12 tiles) from 45°, tiled
        /// with the patch and with 4×4 syntheses of it (De Bonet at thresholds 1, 2 and
        /// 3, quilting) — the correlation at one tile and at four; repetition.png into
        /// --output.
        #[arg(long)]
        repetition: bool,
        /// Reference samples for --fidelity and --seams: N for N×N per pixel.
        #[arg(long, default_value_t = 8)]
        spp: u32,
        /// Mip-maps: the furry teapot near, 3× and 10× as far, with and without mip-mapped
        /// look-ups against 4×4 samples per pixel (PSNR, shimmer of an orbit, frame time);
        /// a strip and an orbit GIF into --output.
        #[arg(long)]
        lod: bool,
        /// Folder for --fidelity's and --lod's pictures and light field cache.
        #[arg(short, long, default_value = "out/fidelity")]
        output: PathBuf,
        /// With --texture, only this row, alone: wind, silhouettes, texture, wind-only,
        /// still, fast-wind, fast-still, fast-wind-only, fast-texture, fast-untextured or
        /// untextured (for profilers and `scripts/count-texture.sh`).
        #[arg(long, requires = "texture")]
        variant: Option<String>,
        /// Light field cache for --texture and --relight: their fields are authored into
        /// it once and read back by later runs, so runs of two builds can alternate
        /// quickly (default: a temporary folder, authored afresh each run).
        #[arg(long)]
        cache: Option<PathBuf>,
    },
    /// Render a built-in demo with no input files: `teapot` (default: the furry teapot with
    /// grafted silhouettes in wind, thesis Fig 5.5); `--list` names the others.
    Demo {
        /// Which demo (default teapot); `lumitex demo --list` names them all.
        name: Option<String>,
        /// Folder to write into.
        #[arg(short, long, default_value = "out/demo")]
        output: PathBuf,
        /// Frames (half-open; default: the scene's).
        #[arg(long)]
        frames: Option<FrameRange>,
        /// List the built-in demos.
        #[arg(long)]
        list: bool,
        #[command(flatten)]
        progress: ProgressArgs,
    },
    /// Render a scene file's frames (docs/scene-format.md): shards for render farms, resume,
    /// cached light fields, PNG/EXR frames and GIF/APNG/MP4 sequences.
    Render {
        /// The scene file (TOML, docs/scene-format.md).
        scene: PathBuf,
        /// Output folder (overrides the scene's).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Frames A..B (half-open) or A..=B (overrides the scene's).
        #[arg(long)]
        frames: Option<FrameRange>,
        /// Render only frames I, I+N, … of the range (1-based I), e.g. --shard $SLURM_ARRAY_TASK_ID/8.
        #[arg(long, value_parser = parse_shard)]
        shard: Option<(u32, u32)>,
        /// Skip frames whose files are already written (whole: writes are atomic).
        #[arg(long)]
        resume: bool,
        /// Cache folder for authored light fields (default: OUTPUT/cache).
        #[arg(long)]
        cache: Option<PathBuf>,
        /// Re-author every procedural light field.
        #[arg(long)]
        no_cache: bool,
        /// Quick look: a quarter of the size, light fields at most 32×32×4×4.
        #[arg(long)]
        preview: bool,
        /// Only build the GIF/APNG/MP4 from frames already rendered (after a farm render).
        #[arg(long)]
        assemble: bool,
        /// Render the ground truth instead: the patches' own primitives (hairs, strands,
        /// blades) grown over the surfaces and ray traced, with a coverage mask
        /// (frame_NNNN.mask.png) beside each frame for `lumitex compare`.
        #[arg(long)]
        reference: bool,
        /// Camera samples per pixel, N for N×N: with --reference, its stratified samples
        /// (default 8); otherwise overrides the scene's `[output] spp` (default 1).
        #[arg(long)]
        spp: Option<u32>,
        /// Mip-mapped look-ups on, off or full (overrides the scene's `[output] lod`, default on).
        #[arg(long)]
        lod: Option<lumitex::texture::Lod>,
        /// The real-time path for every object it renders (the inner surface and the
        /// shell rasterised, attributes interpolated from the tessellation, one pass per
        /// band of rows; not yet: relightable textures, ray classes, `lod = "full"`), the
        /// exact path for the others. Held to the exact path by tests (the same pixels
        /// covered and classed, colours within a PSNR bound): see README "Speed".
        #[arg(long, conflicts_with = "reference")]
        fast: bool,
        /// Reference lighting: world (the scene's light) or baked (the authoring light
        /// through each strand's tangent frame, as the light texture assumes).
        #[arg(
            long = "reference-light",
            default_value = "world",
            requires = "reference"
        )]
        reference_light: String,
        #[command(flatten)]
        progress: ProgressArgs,
    },
    /// Synthesise a new, tileable texture from an image (--size), or a new periodic light
    /// texture of several patches from a light texture (--tiles), by De Bonet's
    /// multi-resolution sampling (thesis 4.3: each pixel drawn from the input's pixels
    /// whose coarser-level features match its own within the threshold) or, for light
    /// textures, by quilting whole view sets.
    Synthesize {
        /// The sample: a texture (PNG), or a light texture (.lfz, .lif, image grid).
        input: PathBuf,
        /// Output size WxH of an image synthesis (each a multiple of 2^levels of the
        /// input's pyramid).
        #[arg(long, value_parser = parse_size, conflicts_with = "tiles")]
        size: Option<(u32, u32)>,
        /// Output extent AxB of a light texture synthesis, in input patches: one
        /// periodic light texture A×B times the input's UV (same views).
        #[arg(long, value_parser = parse_block)]
        tiles: Option<(u32, u32)>,
        /// How a light texture is synthesised: debonet (thesis 4.3's multi-resolution
        /// sampling in 4D) or quilt (blocks of whole view sets with minimum-error cuts).
        #[arg(long, default_value = "debonet")]
        method: lumitex::synth::Method,
        /// De Bonet's swap threshold in standard deviations (of each feature in 2D, the
        /// RMS over a light field's features in 4D; default 2): 0 gives the input
        /// (shifted, repeated); larger values rearrange more (3 and up scramble a
        /// weave). Quilting's tolerance (default 0.1): blocks within 1 + it of the best.
        #[arg(long, allow_hyphen_values = true)]
        threshold: Option<f32>,
        /// Random seed of the draws (the same seed gives the same texture on any thread
        /// count).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output PNG (images) or light field (.lfz, .lif).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Compare an image with a reference: PSNR and SSIM for the whole image and, with the
    /// reference's coverage mask (frame_NNNN.mask.png beside it, or --mask), for the
    /// object, its interior, the silhouette band and the background.
    Compare {
        /// The image to judge (PNG).
        test: PathBuf,
        /// The reference image (PNG), e.g. a frame of `lumitex render --reference`.
        reference: PathBuf,
        /// Coverage mask (grey PNG, 255 = object); default: REFERENCE's .mask.png.
        #[arg(long)]
        mask: Option<PathBuf>,
        /// Write a heat map of the per-pixel error (black 0 → red → yellow → white at 64/255).
        #[arg(long)]
        diff: Option<PathBuf>,
        /// One JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Fly around a scene (or a bare light field) in a window, rendered live by the same
    /// renderer as `render`: mouse orbits, pans and zooms; keys play, scrub, change the
    /// wind and toggle silhouettes, ray classes, texture, filter and mip-maps; P writes a
    /// screenshot (the offline render at that camera and time), C prints the camera (`?`
    /// in the window lists the keys). Needs a display (DISPLAY or WAYLAND_DISPLAY).
    Viewer {
        /// A scene file (.toml) or a light field (.lfz, .lif, image-grid folder). Default:
        /// the built-in demo, the furry teapot in wind.
        input: Option<PathBuf>,
        /// A built-in demo instead of a file (see lumitex demo --list).
        #[arg(long, conflicts_with = "input")]
        demo: Option<String>,
        /// Window size WxH [default: the scene's frame size, doubled while under 640
        /// pixels wide; 512x512 for a light field].
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Frame time in ms to stay within while moving: frames are rendered smaller and
        /// upscaled to keep it, at full size once still.
        #[arg(long, default_value_t = 33.0, value_parser = parse_budget)]
        budget: f64,
        /// Run the actions in FILE, one per shown frame (orbit, zoom, frame, toggle,
        /// screenshot, grab, camera, wait, drag on|off, quit; docs/viewer.md), then go on
        /// interactively unless it quits.
        #[arg(long)]
        script: Option<PathBuf>,
        /// Write one JSON line per rendered frame into FILE when the viewer closes
        /// (atomically): the time to render and show it, the scale of the window's size it
        /// was rendered at (eighths of each side), whether the view was moving, the scene
        /// frame, and thesis Table 5's record (passes, pixel classes).
        #[arg(long, value_name = "FILE")]
        log: Option<PathBuf>,
        /// Folder for screenshots and the light field cache [default: the scene's output
        /// folder; the current folder for a light field].
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Start with the real-time path on (`T` toggles it): a frame from a new camera is
        /// `render --fast`'s, one from the same camera as the frame before (the wind
        /// playing at rest) the exact path's, which reuse their trace. Screenshots follow
        /// it.
        #[arg(long)]
        fast: bool,
    },
    /// Validate a scene file without rendering (every error, with line and column).
    Check {
        /// The scene file (TOML, docs/scene-format.md).
        scene: PathBuf,
    },
}

/// `n` numbers separated by `sep` (e.g. "1,2,3" or "64x48"), each passing `ok`.
fn parse_nums<T: std::str::FromStr + Copy>(
    s: &str,
    sep: char,
    n: usize,
    what: &str,
    ok: impl Fn(T) -> bool,
) -> Result<Vec<T>, String> {
    let v: Vec<T> = s
        .split(sep)
        .map(|x| x.trim().parse::<T>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("'{s}' is not {what}"))?;
    if v.len() != n || !v.iter().all(|&x| ok(x)) {
        return Err(format!("'{s}' is not {what}"));
    }
    Ok(v)
}

fn parse_vec3(s: &str) -> Result<Vec3, String> {
    let v = parse_nums(s, ',', 3, "three finite numbers X,Y,Z", f32::is_finite)?;
    Ok(Vec3::new(v[0], v[1], v[2]))
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let v = parse_nums(s, 'x', 2, "WxH with positive integers", |x: u32| x > 0)?;
    Ok((v[0], v[1]))
}

fn parse_block(s: &str) -> Result<(u32, u32), String> {
    let v = parse_nums(s, 'x', 2, "AxB with positive integers", |x: u32| x > 0)?;
    Ok((v[0], v[1]))
}

fn parse_tiles(s: &str) -> Result<(f32, f32), String> {
    let v = parse_nums(s, ',', 2, "two positive numbers U,V", |x: f32| {
        x.is_finite() && x > 0.0
    })?;
    Ok((v[0], v[1]))
}

fn parse_res(s: &str) -> Result<Counts, String> {
    let v = parse_nums(s, 'x', 4, "four positive integers UxVxSxT", |x: u32| x > 0)?;
    Ok(Counts::new(v[0], v[1], v[2], v[3]))
}

fn parse_align(v: &str) -> Result<GridAlign, String> {
    if v == "auto" {
        return Ok(GridAlign::Auto);
    }
    match v.parse::<f32>() {
        Ok(d) if d.is_finite() => Ok(GridAlign::Shift(d)),
        _ => Err(format!(
            "'{v}' is not auto or a disparity in pixels per camera"
        )),
    }
}

fn parse_budget(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("'{s}' is not a positive number of milliseconds")),
    }
}

fn parse_fsize(s: &str) -> Result<(f32, f32), String> {
    let v = parse_nums(s, 'x', 2, "WxH with positive numbers", |x: f32| {
        x.is_finite() && x > 0.0
    })?;
    Ok((v[0], v[1]))
}

fn run(cli: Cli) -> lumitex::Result<()> {
    use lumitex::app;
    match cli.command {
        Command::Info { file } => {
            let info = app::info(&file)?;
            print!("{info}");
            // The report is printed whole; a damaged file still ends with status 2.
            if let Some(bad) = info.bad_chunks.as_ref().filter(|b| !b.is_empty()) {
                return Err(lumitex::Error::Format {
                    file: file.clone(),
                    field: "checksums".into(),
                    message: format!("{} chunk(s) failed to decode or verify", bad.len()),
                });
            }
        }
        Command::View {
            file,
            camera,
            filter,
            background,
            light,
            output,
        } => {
            app::view(&app::ViewRequest {
                input: file,
                camera: camera.camera(),
                filter,
                background,
                light,
                output: output.clone(),
            })?;
            println!("wrote {}", output.display());
        }
        Command::Import {
            dir,
            format,
            pattern,
            grid,
            focus,
            st_size,
            uv_size,
            align,
            output,
        } => {
            let format = match format.as_deref() {
                None => None,
                Some("stanford") => Some(GridFormat::Stanford),
                Some("hci") => Some(GridFormat::Hci),
                Some("lumitex") => Some(GridFormat::Lumitex),
                Some("pattern") => {
                    let pattern = pattern.ok_or_else(|| lumitex::Error::Param {
                        field: "pattern".into(),
                        message: "--format pattern needs --pattern NAME".into(),
                    })?;
                    let (ns, nt) = grid.ok_or_else(|| lumitex::Error::Param {
                        field: "grid".into(),
                        message: "--format pattern needs --grid SxT".into(),
                    })?;
                    Some(GridFormat::Pattern { pattern, ns, nt })
                }
                Some(other) => {
                    return Err(lumitex::Error::Param {
                        field: "format".into(),
                        message: format!("'{other}' is not stanford, hci, pattern or lumitex"),
                    })
                }
            };
            let lf = app::import(
                &dir,
                format,
                GridGeometry {
                    focus,
                    st_size,
                    uv_size,
                    align,
                },
                &output,
            )?;
            let c = lf.slabs[0].counts();
            let g = lf.slabs[0].geometry;
            println!(
                "imported {} ST images of {}x{} (UxVxSxT {c}) -> {}\n\
                 geometry: focal plane {} from the cameras, ST plane {}x{}, UV plane {}x{}",
                c.st_len(),
                c.nu,
                c.nv,
                output.display(),
                (g.st.origin.z - g.uv.origin.z).abs(),
                g.st.edge_a.length(),
                g.st.edge_b.length(),
                g.uv.edge_a.length(),
                g.uv.edge_b.length()
            );
            if let Some((_, a)) = lf.metadata.iter().find(|(k, _)| k == "aligned") {
                println!("aligned: {a}");
            }
        }
        Command::Export { file, dir } => {
            let files = app::export(&file, &dir)?;
            println!("wrote {} files into {}", files.len(), dir.display());
        }
        Command::Sheet {
            file,
            slab,
            max_size,
            output,
        } => {
            let (w, h) = app::sheet(&file, slab, max_size, &output)?;
            println!("wrote {} ({w}x{h})", output.display());
        }
        Command::Compress {
            input,
            output,
            codec,
            codebook,
            block,
            seed,
            iterations,
            level,
            json,
        } => {
            let r = app::compress(&app::CompressRequest {
                input,
                output: output.clone(),
                codec,
                vq: lumitex::lightfield::vq::VqParams {
                    codebook,
                    block: block.as_array(),
                    seed,
                    iterations,
                    ..Default::default()
                },
                level,
            })?;
            let psnr = if r.psnr.is_finite() {
                format!("{:.2}", r.psnr)
            } else {
                "null".into()
            };
            if json {
                println!(
                    "{{\"ratio\": {:.2}, \"psnr\": {psnr}, \"seconds\": {:.2}}}",
                    r.ratio, r.seconds
                );
            } else {
                println!(
                    "wrote {}: {} bytes from {} raw RGBA8 ({:.1}:1), PSNR {} dB, {:.1} s",
                    output.display(),
                    r.file_bytes,
                    r.raw_bytes,
                    r.ratio,
                    if r.psnr.is_finite() {
                        psnr
                    } else {
                        "inf (exact)".into()
                    },
                    r.seconds
                );
            }
        }
        Command::Convert {
            input,
            output,
            vq,
            codebook,
        } => {
            let p = lumitex::lightfield::vq::VqParams {
                codebook,
                ..Default::default()
            };
            app::convert_with(&input, &output, vq.then_some(&p))?;
            println!("wrote {}", output.display());
        }
        Command::Animate {
            file,
            warp,
            frames,
            fps,
            camera,
            filter,
            background,
            exact,
            output,
            gif,
            apng,
        } => {
            let length = (frames.end - frames.start) as f32 / fps;
            let req = app::AnimateRequest {
                input: file,
                warps: warp.load_looped((length.is_finite() && length > 0.0).then_some(length))?,
                camera: camera.camera(),
                filter,
                background,
                frames,
                fps,
                output_dir: output.clone(),
                gif,
                apng,
                exact,
            };
            let files = app::animate(&req)?;
            println!(
                "wrote {} files ({} frames into {})",
                files.len(),
                frames.len(),
                output.display()
            );
            for f in files.iter().filter(|f| {
                f.extension().is_some_and(|e| e == "gif") || f.parent() != Some(output.as_path())
            }) {
                println!("  {}", f.display());
            }
        }
        Command::WarpPlot {
            warp,
            time,
            size,
            component,
            style,
            grid,
            lines,
            output,
        } => {
            use lumitex::animate::plot::{Component, SliceStyle};
            let component = match component.as_str() {
                "s" => Component::S,
                "t" => Component::T,
                o => {
                    return Err(lumitex::Error::Param {
                        field: "component".into(),
                        message: format!("'{o}' is not s or t"),
                    })
                }
            };
            let style = match style.as_str() {
                "thesis" => SliceStyle::Thesis,
                "signed" => SliceStyle::Signed,
                o => {
                    return Err(lumitex::Error::Param {
                        field: "style".into(),
                        message: format!("'{o}' is not thesis or signed"),
                    })
                }
            };
            app::warp_plot(&app::PlotRequest {
                warps: warp.load()?,
                time,
                width: size.0,
                height: size.1,
                component,
                style,
                grid: grid.then_some(lines),
                output: output.clone(),
            })?;
            println!("wrote {}", output.display());
        }
        Command::Author {
            patch,
            res,
            height,
            st,
            spp,
            seed,
            set,
            no_shadows,
            crop,
            lights,
            traversal,
            shadows,
            output,
        } => {
            use lumitex::author::request::{author_with, AuthorOptions, AuthorRequest, PatchKind};
            lumitex::lightfield::FileKind::of(&output)?;
            let mut kind = PatchKind::named(&patch)?;
            for kv in &set {
                let (k, v) = kv.split_once('=').ok_or_else(|| lumitex::Error::Param {
                    field: "set".into(),
                    message: format!("'{kv}' is not key=value"),
                })?;
                kind.set(k.trim(), v.trim())?;
            }
            let mut req = AuthorRequest::new(kind);
            req.counts = res;
            req.height = height;
            req.st = st;
            req.spp = spp;
            req.seed = seed;
            req.lighting.shadows = !no_shadows;
            req.crop = crop;
            req.lights = lights;
            req.check()?;
            let pb = progress(res.st_len() as u64, &format!("authoring {patch} {res}"));
            let t = std::time::Instant::now();
            let opts = AuthorOptions { traversal, shadows };
            let lf = author_with(&req, Some(&|d| pb.set_position(d as u64)), opts)?;
            pb.finish_and_clear();
            lumitex::lightfield::save(&output, &lf)?;
            let secs = t.elapsed().as_secs_f64();
            let samples = res.len() as f64;
            let rays = samples * f64::from(spp * spp);
            println!(
                "authored {patch} UxVxSxT {res} ({}x{} rays per sample{}) in {:.1} s -> {} \
                 ({:.2} M camera rays/s, {:.2} M samples/s)",
                spp,
                spp,
                if lights > 0 {
                    format!(", {lights} light directions + ambient")
                } else {
                    String::new()
                },
                secs,
                output.display(),
                rays / secs.max(1e-9) / 1e6,
                samples / secs.max(1e-9) / 1e6
            );
        }
        Command::Capture {
            mesh,
            slabs,
            st,
            res,
            spp,
            seed,
            no_shadows,
            output,
        } => {
            use lumitex::author::request::{capture_mesh, load_mesh};
            lumitex::lightfield::FileKind::of(&output)?;
            let m = load_mesh(&mesh)?;
            let tris = m.triangles.len();
            let lighting = lumitex::author::patch::Lighting {
                shadows: !no_shadows,
                ..Default::default()
            };
            let pb = progress(
                (res.st_len() * slabs) as u64,
                &format!("capturing {} ({tris} triangles)", mesh.display()),
            );
            let counter = std::sync::atomic::AtomicU64::new(0);
            let req = lumitex::author::request::ObjectCapture {
                slabs,
                st,
                counts: res,
                spp,
                seed,
            };
            let lf = capture_mesh(
                m,
                &req,
                &lighting,
                Some(&|_| {
                    pb.set_position(counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1)
                }),
            )?;
            pb.finish_and_clear();
            lumitex::lightfield::save(&output, &lf)?;
            println!(
                "captured {slabs} slabs of UxVxSxT {res} around {} ({tris} triangles) -> {}",
                mesh.display(),
                output.display()
            );
        }
        Command::Noise {
            kind,
            size,
            scale,
            seed,
            output,
        } => {
            let px = lumitex::author::request::noise_picture(&kind, size.0, size.1, scale, seed)?;
            lumitex::output::save_png_rgba8(&output, size.0, size.1, &px)?;
            println!("wrote {}", output.display());
        }
        Command::Texture {
            file,
            surface,
            tiles,
            base,
            background,
            filter,
            time,
            warp,
            light,
            shell,
            edge,
            edge_back,
            mu,
            mv,
            scale,
            seam_width,
            untextured,
            classes,
            stats,
            spp,
            lod,
            camera,
            output,
        } => {
            let warps = if warp.warp.is_some() || warp.warps.is_some() {
                Some(warp.load()?)
            } else {
                None
            };
            let silhouette = match (shell, edge) {
                (Some(shell), Some(edge)) => Some(app::SilhouetteRequest {
                    shell,
                    scale: match scale.as_deref() {
                        Some(text) => lumitex::scene::parse_scale(text)?,
                        None => lumitex::surface::ScaleMap::Constant,
                    },
                    edge,
                    edge_back,
                    mu: match &mu {
                        Some(m) => lumitex::texture::MuMode::parse(m)?,
                        None => lumitex::texture::MuMode::Sum(tiles.0, tiles.1),
                    },
                    mv: lumitex::texture::MvMode::parse(&mv)?,
                }),
                (None, None) if edge_back.is_none() && scale.is_none() && mu.is_none() => None,
                _ => {
                    return Err(lumitex::Error::Param {
                        field: "shell".into(),
                        message: "silhouette grafting needs both --shell D and --edge EDGE.lfz (--edge-back and --scale need them too)".into(),
                    })
                }
            };
            let st = app::texture(&app::TextureRequest {
                input: file,
                surface,
                tiles: lumitex::glam::Vec2::new(tiles.0, tiles.1),
                warps,
                time,
                camera: camera.camera(),
                filter,
                base,
                background,
                light,
                silhouette,
                seam_width,
                untextured,
                show_classes: classes,
                spp,
                lod,
                output: output.clone(),
            })?;
            if stats {
                // Standard output stays one JSON line; the note goes to standard error.
                println!("{}", st.to_json(None));
                eprintln!("wrote {}", output.display());
            } else {
                println!("wrote {}", output.display());
            }
        }
        Command::Bench {
            res,
            size,
            frames,
            texture,
            codec,
            field,
            codebook,
            relight,
            fidelity,
            seams,
            repetition,
            spp,
            lod,
            output,
            cache,
            variant,
        } => {
            if codec {
                let res = res.unwrap_or(Counts::new(128, 128, 16, 16));
                let p = lumitex::lightfield::vq::VqParams {
                    codebook,
                    ..Default::default()
                };
                print!(
                    "{}",
                    lumitex::bench::codec_bench(size.0, size.1, frames, field.as_deref(), res, p)?
                );
            } else if repetition {
                let res = res.unwrap_or(Counts::new(128, 128, 16, 16));
                let r = lumitex::bench::repetition_bench(res, size.0, &output, &mut |m| {
                    eprintln!("lumitex: {m}")
                })?;
                print!("{r}");
            } else if seams {
                let res = res.unwrap_or(Counts::new(128, 128, 16, 16));
                let r = lumitex::bench::seam_bench(res, size.0, spp, &output, &mut |m| {
                    eprintln!("lumitex: {m}")
                })?;
                print!("{r}");
            } else if lod {
                let r = lumitex::bench::lod_bench(size.0, size.1, frames, &output, &mut |m| {
                    eprintln!("lumitex: {m}")
                })?;
                print!("{r}");
            } else if relight {
                print!(
                    "{}",
                    lumitex::bench::relight_bench(size.0, size.1, frames, cache.as_deref())?
                )
            } else if fidelity {
                let r = lumitex::bench::fidelity_bench(size.0, size.1, spp, &output, &mut |m| {
                    eprintln!("lumitex: {m}")
                })?;
                print!("{r}");
            } else if texture {
                print!(
                    "{}",
                    lumitex::bench::texture_bench(
                        size.0,
                        size.1,
                        frames,
                        cache.as_deref(),
                        variant.as_deref()
                    )?
                )
            } else {
                print!(
                    "{}",
                    lumitex::bench::view_bench(
                        res.unwrap_or(Counts::new(256, 256, 32, 32)),
                        size.0,
                        size.1,
                        frames
                    )?
                )
            }
        }
        Command::Demo {
            name,
            output,
            frames,
            list,
            progress,
        } => {
            if list {
                for d in lumitex::demo::BUILTIN {
                    println!("{:<14} {}", d.name, d.about);
                }
                println!(
                    "{:<14} new views of an analytic scene's light field (no scene file)",
                    "lightfield"
                );
                return Ok(());
            }
            let name = name.as_deref().unwrap_or("teapot");
            if name == "lightfield" {
                let files = lumitex::demo::run(&output)?;
                println!(
                    "lumitex demo lightfield: wrote {} files into {}:",
                    files.len(),
                    output.display()
                );
                for f in &files {
                    println!("  {}", f.display());
                }
                return Ok(());
            }
            let demo = lumitex::demo::builtin(name)?;
            let scene = demo.scene()?;
            let t = std::time::Instant::now();
            let opts = lumitex::scene::render::RenderOptions {
                output: Some(output.clone()),
                frames,
                seam_stats: progress.stats,
                ..Default::default()
            };
            let files = render_scene(&scene, &opts, &progress, false)?;
            let is_frame = |f: &&PathBuf| {
                f.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("frame_"))
            };
            let n_frames = files.iter().filter(is_frame).count();
            println!(
                "lumitex demo {name}: wrote {} files into {} in {:.1} s:",
                files.len(),
                output.display(),
                t.elapsed().as_secs_f64()
            );
            for f in files.iter().filter(|f| !is_frame(f)) {
                println!("  {}", f.display());
            }
            if n_frames > 0 {
                println!("  {n_frames} frames: {}/frame_NNNN.png", output.display());
            }
            println!(
                "  light fields cached in {}",
                output.join("cache").display()
            );
        }
        Command::Render {
            scene,
            output,
            frames,
            shard,
            resume,
            cache,
            no_cache,
            preview,
            assemble,
            reference,
            spp,
            lod,
            fast,
            reference_light,
            progress,
        } => {
            let sc = lumitex::scene::load(&scene)?;
            let reference = if reference {
                let r = lumitex::reference::ReferenceOptions {
                    spp: spp.unwrap_or(8),
                    light: lumitex::reference::ReferenceLight::parse(&reference_light)?,
                };
                r.check()?;
                Some(r)
            } else {
                None
            };
            let opts = lumitex::scene::render::RenderOptions {
                output,
                frames,
                shard,
                resume,
                cache,
                no_cache,
                preview,
                spp: if reference.is_some() { None } else { spp },
                lod,
                reference,
                seam_stats: progress.stats,
                fast,
            };
            render_scene(&sc, &opts, &progress, assemble)?;
        }
        Command::Synthesize {
            input,
            size,
            tiles,
            method,
            threshold,
            seed,
            output,
        } => {
            let t0 = std::time::Instant::now();
            let done = app::synthesize(&input, size, tiles, method, threshold, seed, &output)?;
            let secs = t0.elapsed().as_secs_f64();
            let threshold = threshold.unwrap_or(method.default_threshold());
            match done {
                app::Synthesized::Image(img) => println!(
                    "wrote {} ({}x{}, threshold {threshold}, seed {seed}) in {secs:.2} s",
                    output.display(),
                    img.width,
                    img.height,
                ),
                app::Synthesized::Field(lf, memory) => {
                    let mb = |b: u64| b as f64 / 1e6;
                    println!(
                        "wrote {} ({}, {} patches, {}, threshold {threshold}, seed {seed}) in {secs:.2} s; held {:.1} MB at most (input {:.1}, pyramid {:.1}, features {:.1}, output {:.1}; Table 2's formula for the input: {:.1} MB)",
                        output.display(),
                        lf.slabs[0].counts(),
                        tiles.map_or(String::new(), |t| format!("{}x{}", t.0, t.1)),
                        method.name(),
                        mb(memory.peak()),
                        mb(memory.input),
                        mb(memory.gaussian),
                        mb(memory.features),
                        mb(memory.output),
                        mb(memory.table2),
                    );
                }
            }
        }
        Command::Compare {
            test,
            reference,
            mask,
            diff,
            json,
        } => {
            let (a, b, m) = lumitex::compare::open_pair(&test, &reference, mask.as_deref())?;
            let c = lumitex::compare::compare(&a, &b, m.as_deref())?;
            if let Some(d) = diff {
                let heat = lumitex::compare::heat_map(&a, &b, 64.0);
                lumitex::output::save_png_rgba8(&d, heat.width, heat.height, &heat.to_rgba8())?;
            }
            if json {
                println!("{}", c.to_json());
            } else {
                print!("{}", c.table());
            }
        }
        Command::Viewer {
            input,
            demo,
            size,
            budget,
            script,
            log,
            output,
            fast,
        } => viewer::run(viewer::Request {
            input,
            demo,
            size,
            budget_ms: budget,
            script,
            log,
            output,
            fast,
        })?,
        Command::Check { scene } => {
            let sc = lumitex::scene::load(&scene)?;
            let r = lumitex::scene::render::check(&sc)?;
            println!(
                "{}: ok — {} light fields ({} files read and verified, {} to author), {} objects, {} frames of {}x{} at {} fps -> {}",
                scene.display(),
                sc.fields.len(),
                r.files,
                r.authored,
                sc.objects.len(),
                sc.output.frames.len(),
                sc.output.width,
                sc.output.height,
                sc.output.fps,
                sc.output.folder.display()
            );
        }
    }
    Ok(())
}

/// Progress and statistics flags of `render` and `demo`.
#[derive(clap::Args, Debug, Clone)]
struct ProgressArgs {
    /// Plain log lines instead of progress bars.
    #[arg(long)]
    quiet: bool,
    /// Print each frame's statistics (thesis Table 5) as a JSON line on standard output.
    #[arg(long)]
    stats: bool,
}

/// Paths, comma-separated, for log lines.
fn list(files: &[PathBuf]) -> String {
    files
        .iter()
        .map(|f| f.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// `I/N` with 1 ≤ I ≤ N.
fn parse_shard(s: &str) -> Result<(u32, u32), String> {
    let v = parse_nums(s, '/', 2, "I/N with 1 ≤ I ≤ N", |x: u32| x > 0)?;
    if v[0] > v[1] {
        return Err(format!("'{s}': shard {} of {} does not exist", v[0], v[1]));
    }
    Ok((v[0], v[1]))
}

/// Renders a scene with progress bars on a terminal, or log lines.
fn render_scene(
    scene: &lumitex::scene::Scene,
    opts: &lumitex::scene::render::RenderOptions,
    p: &ProgressArgs,
    assemble_only: bool,
) -> lumitex::Result<Vec<PathBuf>> {
    use lumitex::scene::render::Event;
    use std::io::IsTerminal;
    let bars = !p.quiet && std::io::stderr().is_terminal() && std::env::var_os("CI").is_none();
    let t0 = std::time::Instant::now();
    let mut bar: Option<indicatif::ProgressBar> = None;
    let mut report = |e: Event| match e {
        Event::Field { name, how, path } => {
            let what = how.verb();
            if bars {
                let sp = indicatif::ProgressBar::new_spinner();
                sp.set_message(format!("{what} light field '{name}'"));
                sp.enable_steady_tick(std::time::Duration::from_millis(120));
                if let Some(b) = bar.replace(sp) {
                    b.finish_and_clear();
                }
            } else {
                eprintln!("lumitex: {what} light field '{name}' ({})", path.display());
            }
        }
        Event::Plan { frames, skipped } => {
            if let Some(b) = bar.take() {
                b.finish_and_clear();
            }
            if bars {
                let b = indicatif::ProgressBar::new(frames as u64);
                b.set_style(
                    indicatif::ProgressStyle::with_template(
                        "{msg} [{bar:40}] {pos}/{len}, ETA {eta}",
                    )
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                    .progress_chars("=> "),
                );
                b.set_message("frames");
                bar = Some(b);
            } else {
                eprintln!("lumitex: {frames} frames to render ({skipped} already written)");
            }
        }
        Event::Frame {
            frame,
            stats,
            files,
        } => {
            if p.stats {
                println!("{}", stats.to_json(Some(i64::from(frame))));
            }
            match &bar {
                Some(b) => b.inc(1),
                None => eprintln!(
                    "lumitex: frame {frame} in {:.0} ms -> {}",
                    stats.total_ms,
                    list(files)
                ),
            }
        }
        Event::Wrote(path) => {
            if bar.is_none() {
                eprintln!("lumitex: wrote {}", path.display());
            }
        }
        Event::Warning(w) => eprintln!("lumitex: warning: {w}"),
        Event::ReferenceFrame {
            frame,
            stats,
            files,
        } => {
            if p.stats {
                println!("{}", stats.to_json(Some(i64::from(frame))));
            }
            match &bar {
                Some(b) => b.set_message("frames"),
                None => eprintln!(
                    "lumitex: reference frame {frame} in {:.0} ms ({} strands, {} segments) -> {}",
                    stats.build_ms + stats.trace_ms,
                    stats.strands,
                    stats.segments,
                    list(files)
                ),
            }
        }
        Event::Rows { frame, done, rows } => match &bar {
            Some(b) => {
                b.set_length(rows as u64);
                b.set_position(done as u64);
                b.set_message(format!("reference frame {frame}, rows"));
            }
            None => {
                // Log lines at every tenth of the frame.
                if done * 10 / rows.max(1) != (done.saturating_sub(1)) * 10 / rows.max(1) {
                    eprintln!("lumitex: reference frame {frame}: {done}/{rows} rows");
                }
            }
        },
    };
    let out = if assemble_only {
        let range = opts.frames.unwrap_or(scene.output.frames);
        let folder = opts.output.clone().unwrap_or(scene.output.folder.clone());
        let size = lumitex::scene::render::frame_size(scene, opts);
        lumitex::scene::render::assemble(scene, &folder, size, range, &mut report)
    } else {
        lumitex::scene::render::run(scene, opts, &mut report)
    };
    if let Some(b) = bar.take() {
        b.finish_and_clear();
    }
    let out = out?;
    eprintln!(
        "lumitex: wrote {} files in {:.1} s",
        out.len(),
        t0.elapsed().as_secs_f64()
    );
    Ok(out)
}

/// A progress bar on a terminal (hidden otherwise, and under CI).
fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    let pb = if std::env::var_os("CI").is_some() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(len)
    };
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} ST images, ETA {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

fn main() -> ExitCode {
    // The last line of defence: a panic anywhere (a dependency's included) is reported as
    // an internal error with exit status 1, not a raw backtrace and status 101. Unwinding
    // still runs destructors, so temporary output files are removed on the way out.
    std::panic::set_hook(Box::new(|info| {
        let what = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        eprintln!(
            "lumitex: internal error: {what}{at}; this is a bug in lumitex, please report it with the command that caused it"
        );
    }));
    let cli = Cli::parse();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        lumitex::error::Limits::from_env()?;
        // Lets the test suite prove the hook above works without a real bug to trigger.
        if std::env::var_os("LUMITEX_TEST_INTERNAL_PANIC").is_some() {
            panic!("LUMITEX_TEST_INTERNAL_PANIC is set");
        }
        run(cli)
    }));
    match result {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            eprintln!("lumitex: error: {e}");
            ExitCode::from(if e.is_input() { 2 } else { 1 })
        }
        Err(_) => ExitCode::from(1),
    }
}

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::{CommandFactory, Parser};

    /// Every argument of every subcommand says what it is (not only its default).
    #[test]
    fn every_argument_has_help_text() {
        let cli = Cli::command();
        let mut bare = Vec::new();
        for sub in cli.get_subcommands() {
            for a in sub.get_arguments() {
                let id = a.get_id().as_str();
                if id == "help" || id == "version" {
                    continue;
                }
                if a.get_help().is_none_or(|h| h.to_string().trim().is_empty()) {
                    bare.push(format!("{} {id}", sub.get_name()));
                }
            }
        }
        assert!(bare.is_empty(), "arguments without help: {bare:?}");
    }

    /// Every `lumitex SUBCOMMAND … --flag` in the README names a subcommand and flags the
    /// binary has.
    #[test]
    fn readme_commands_match_the_binary() {
        let readme = include_str!("../../../README.md");
        let cli = Cli::command();
        let mut checked = 0;
        let mut wrong = Vec::new();
        for line in readme.lines() {
            let mut rest = line;
            while let Some(i) = rest.find("lumitex ") {
                let cmd = &rest[i + "lumitex ".len()..];
                rest = &rest[i + 1..];
                // Up to the end of a code span or the line; `\` continuations are rare.
                let cmd = cmd.split(['`', '&', ';', '|']).next().unwrap_or(cmd);
                let mut words = cmd.split_whitespace();
                let Some(name) = words.next() else { continue };
                // A flag after "lumitex" belongs to another program (`cargo bench -p lumitex
                // --bench kernels`).
                if !name.chars().all(|c| c.is_ascii_lowercase() || c == '-')
                    || name.is_empty()
                    || name.starts_with('-')
                {
                    continue;
                }
                let Some(sub) = cli.find_subcommand(name) else {
                    // Prose such as "lumitex renders": only words that could be commands.
                    if cmd.contains(" --") || cmd.contains(" -o ") {
                        wrong.push(format!("no subcommand '{name}': {line}"));
                    }
                    continue;
                };
                checked += 1;
                for w in words {
                    let Some(flag) = w.strip_prefix("--") else {
                        continue;
                    };
                    let flag = flag.split('=').next().unwrap_or(flag);
                    let flag: String = flag
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                        .collect();
                    if flag.is_empty() || flag == "help" {
                        continue;
                    }
                    if !sub
                        .get_arguments()
                        .any(|a| a.get_long() == Some(flag.as_str()))
                    {
                        wrong.push(format!("'{name}' has no --{flag}: {line}"));
                    }
                }
            }
        }
        assert!(checked > 20, "only {checked} README commands found");
        // Whole command lines parse, required flags included: those of the code blocks
        // (continuation lines joined) and inline `lumitex …` code spans.
        let mut commands = Vec::new();
        let mut block = false;
        let mut joined = String::new();
        for line in readme.lines() {
            if line.trim_start().starts_with("```") {
                block = !block;
                continue;
            }
            if !block {
                // Inline spans that only name a subcommand and flags (`lumitex render
                // --reference`) are prose; those with an argument are commands to run.
                let spans = line.split('`').skip(1).step_by(2);
                commands.extend(
                    spans
                        .filter(|s| s.split_whitespace().skip(2).any(|w| !w.starts_with('-')))
                        .map(str::to_string),
                );
                continue;
            }
            let l = line.trim();
            if !joined.is_empty() || l.starts_with("lumitex ") {
                joined.push_str(l.trim_end_matches('\\'));
                joined.push(' ');
                if l.ends_with('\\') {
                    continue;
                }
            }
            commands.push(std::mem::take(&mut joined));
        }
        let mut parsed = 0;
        for cmd in commands {
            for part in cmd.split("&&") {
                let part = part.split(['#', '>']).next().unwrap_or(part).trim();
                // Synopses ([optional], a|b, ...) and shell variables are not runnable.
                let synopsis = ["...", "$", "[", "|"].iter().any(|m| part.contains(m));
                if !part.starts_with("lumitex ") || synopsis {
                    continue;
                }
                // An elision (…) stands for a value: parse with a plausible one.
                let words: Vec<String> = part
                    .split_whitespace()
                    .map(|w| w.trim_matches(['"', '\'']).replace('…', "0,0,0"))
                    .collect();
                parsed += 1;
                if let Err(e) = Cli::try_parse_from(&words) {
                    if !matches!(e.kind(), clap::error::ErrorKind::DisplayHelp) {
                        wrong.push(format!("{part}: {}", e.kind()));
                    }
                }
            }
        }
        assert!(parsed > 10, "only {parsed} runnable README commands found");
        assert!(
            wrong.is_empty(),
            "README and --help disagree:\n{}",
            wrong.join("\n")
        );
    }
}
