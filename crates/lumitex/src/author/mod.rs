//! Authoring light fields (thesis 3.1): rendering every ST camera's image of the UV plane.

pub mod capture;
pub mod noise;
