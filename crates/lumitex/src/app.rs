//! One function per `lumitex` subcommand: the CLI parses flags and calls exactly one of
//! these, so everything a command does is available (and tested) as library code.

use std::path::{Path, PathBuf};

use glam::{Vec3, Vec4};

use crate::error::{Error, Result};
use crate::lightfield::{self, grid, info, Camera, Filter};
use crate::output::{save_png, save_png_rgba8};

/// `lumitex info FILE`.
pub fn info(path: &Path) -> Result<info::FileInfo> {
    info::file_info(path)
}

/// What `lumitex view` renders.
#[derive(Clone, Debug)]
pub struct ViewRequest {
    pub input: PathBuf,
    pub camera: Camera,
    pub filter: Filter,
    /// Opaque background colour (sRGB 0..1), or transparent when `None`.
    pub background: Option<Vec3>,
    pub output: PathBuf,
}

/// `lumitex view FILE ... -o OUT.png`.
pub fn view(req: &ViewRequest) -> Result<()> {
    req.camera.rays()?;
    let lf = lightfield::load(&req.input)?;
    let frame = lightfield::Viewer::new(&lf).render(&req.camera, req.filter, Vec4::ZERO)?;
    let frame = match req.background {
        Some(c) => {
            if !c.is_finite() || c.min_element() < 0.0 || c.max_element() > 1.0 {
                return Err(Error::param("background", format!("{c} must be in [0, 1]")));
            }
            frame.over(c.map(crate::color::srgb_to_linear))
        }
        None => frame,
    };
    save_png(&req.output, &frame)
}

/// `lumitex import DIR -o OUT`.
pub fn import(
    dir: &Path,
    format: Option<grid::GridFormat>,
    geometry: grid::GridGeometry,
    output: &Path,
) -> Result<lightfield::LightField> {
    lightfield::FileKind::of(output)?;
    let lf = grid::import_grid(dir, format, geometry)?;
    lightfield::save(output, &lf)?;
    Ok(lf)
}

/// `lumitex export FILE DIR`.
pub fn export(input: &Path, dir: &Path) -> Result<Vec<PathBuf>> {
    let lf = lightfield::load(input)?;
    grid::export_grid(&lf, dir)
}

/// `lumitex sheet FILE -o OUT.png`.
pub fn sheet(input: &Path, slab: usize, max_side: u32, output: &Path) -> Result<(u32, u32)> {
    let lf = lightfield::load(input)?;
    let s = lf.slabs.get(slab).ok_or_else(|| {
        Error::param(
            "slab",
            format!(
                "{slab} is past the {} slab(s) of {}",
                lf.slabs.len(),
                input.display()
            ),
        )
    })?;
    let (w, h, px) = grid::contact_sheet(s, max_side);
    save_png_rgba8(output, w, h, &px)?;
    Ok((w, h))
}

/// `lumitex convert IN OUT` (format by extension, or a folder for an image grid).
pub fn convert(input: &Path, output: &Path) -> Result<()> {
    let lf = lightfield::load(input)?;
    if output.extension().is_none() {
        grid::export_grid(&lf, output)?;
        return Ok(());
    }
    lightfield::save(output, &lf)
}
