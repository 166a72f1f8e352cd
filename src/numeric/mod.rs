//! Small numerical kernels shared by the physics and the analysis: eigenvalues and
//! eigenvectors of the symmetric tridiagonal matrices that Lanczos iterations produce, and
//! the lowest eigenvalue of an operator by Lanczos.

pub mod lanczos;
pub mod tridiagonal;
