//! Parametric surfaces a light texture is tiled over (thesis 4.1: "for parametrically
//! defined objects, the parameterization is produced as a natural byproduct of the
//! surface construction"). So far: bicubic Bezier patches and the Newell teapot; the
//! light texture issue adds the hat, sphere, torus, plane and the (O_u, O_v) layouts.

pub mod bezier;
pub mod teapot;
mod teapot_data;

pub use bezier::BicubicPatch;
pub use teapot::{teapot_patches, tessellate, Tessellation};
