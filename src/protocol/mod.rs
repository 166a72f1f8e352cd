//! The paper's measurements on one state, knowing no store and no pipeline file: steady
//! shear with sampling, the relaxation after the shear stops and what is measured from it,
//! and the canonical form in which states are kept between segments.

pub mod canonical;
pub mod collisions;
pub mod defaults;
pub mod jamming;
pub mod relax;
pub mod shear;
pub mod summary;
