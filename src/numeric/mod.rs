//! Small numerical kernels shared by the physics and the analysis: eigenvalues and
//! eigenvectors of the symmetric tridiagonal matrices that Lanczos iterations produce.

pub mod tridiagonal;
