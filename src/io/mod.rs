//! Files: configurations as extended XYZ.

pub mod xyz;
