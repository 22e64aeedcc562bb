//! Light textures (thesis chapter 4): a light field tiled across a parameterised surface
//! (4.1), filtered at its seams (4.2), with real fur edges grafted at silhouettes (4.4),
//! rendered in the three timed passes of the thesis's cost analysis (5.2).

pub mod edge;
pub mod render;
pub mod seams;
pub mod tile;

pub use crate::surface::{ScaleMap, Shell, Surface, SurfacePoint};
pub use edge::{EdgeTexture, EdgeView, MuMode, MvMode};
pub use render::{FrameStats, Graft, Lod, Placement, TextureRender, TraceReuse};
pub use tile::{LightTexture, TexelRay};
