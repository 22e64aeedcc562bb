//! Authoring light fields (thesis 3.1): procedural patches ray traced into light slabs,
//! and light fields of objects.

pub mod capture;
pub mod noise;
pub mod patch;
pub mod request;
