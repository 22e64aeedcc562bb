//! # lumitex — dynamic light textures
//!
//! A toolkit for the method of Brooks, *Dynamic Light Textures* (UBC, 1999): two-plane
//! light fields (UV focal plane on a surface patch, ST camera plane above it) that are
//! authored, stored, rendered from new views, animated by displacing their ST
//! coordinates and tiled over ordinary geometry.
//!
//! Data flows one way: scene → [`author`] → [`lightfield::LightField`] → storage
//! ([`lightfield::container`], [`lightfield::lif`], [`lightfield::grid`]) → views
//! ([`lightfield::view`]) → [`frame::Frame`] → [`output`].

pub mod animate;
pub mod app;
pub mod author;
pub mod bench;
pub mod color;
pub mod compare;
pub mod demo;
pub mod error;
pub mod frame;
pub mod frames;
pub mod input;
pub mod lightfield;
pub mod output;
pub mod reference;
pub mod relight;
pub mod rng;
pub mod scene;
pub mod surface;
pub mod synth;
pub mod texture;
pub mod trace;
pub mod viewer;

pub use error::{Error, Limits, Result};
pub use glam;
