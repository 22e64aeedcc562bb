//! Light textures (thesis chapter 4): a light field tiled across a parameterised surface.
//! So far the tiling map of 4.1; surfaces, edge filtering, silhouettes and the renderer
//! follow (issue 5).

pub mod render;
pub mod tile;

pub use render::{Surface, SurfacePoint, TextureRender};
pub use tile::{LightTexture, TexelRay};
