//! The paper's measurements on one state, knowing no store and no pipeline file: the
//! relaxation after the shear stops and what is measured from it.

pub mod relax;
