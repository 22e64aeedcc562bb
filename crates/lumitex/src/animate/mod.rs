//! Dynamic light fields (thesis 3.2): animating the light field's parameter space — the
//! ST grid — instead of the captured object.

pub mod config;
pub mod fields;
pub mod grid;
pub mod keyframe;
pub mod plot;
pub mod view;
pub mod vortex;

pub use fields::{
    Axis, Bezier, DisplacementField, Periodic, Repulse, RepulsePoint, Slider, SplineDistortion,
    Stack, TurbulentWarp, Wind,
};
pub use keyframe::{Interp, Keyed};
pub use view::{render_dynamic, Motion};
pub use vortex::{rotate_about, ViewRotation, Vortex, VortexField};
