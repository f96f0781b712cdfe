//! The path-space core shared by every bidirectional and Metropolis estimator.
//!
//! A path x̄ = x_0 … x_{n−1} runs from an emitter (x_0) to the camera (x_{n−1}); each inner
//! vertex lies on a surface (area measure) or inside a medium (volume measure). Its measurement
//! contribution is
//!
//! f_j(x̄) = L_e(x_0→x_1) · Π_k G(x_k↔x_{k+1}) · Π_{0<k<n−1} ρ(x_k) · W_e(x_{n−2}→x_{n−1}),
//!
//! with G(x↔y) = V(x↔y)·D_x·D_y/|x−y|² · τ(x↔y) (D = |cos θ| on a surface, 1 in a medium) and
//! the scattering factor ρ = f_s on a surface and σ_s·f_p in a medium. Technique (s, t) builds
//! the path from s light-subpath and t camera-subpath vertices; its density p_{s,t}(x̄) is the
//! product of the vertices' forward densities on each side.
//!
//! * [`vertex`]: vertices, scattering factors, directional densities and their conversion to
//!   the area / volume measure, emitter and sensor densities at the ends.
//! * [`segment`]: transmittance and visibility through null interfaces, free-flight factors.
//! * [`walk`]: camera and light subpath sampling, storing forward and reverse densities.
//! * [`mis`]: power-heuristic weights over the techniques from the stored densities.
//! * [`measure`]: f_j and every p_{s,t} recomputed from the vertex positions alone, the
//!   reference the stored values are checked against (tests, and every path under the `verify`
//!   feature).

pub mod measure;
pub mod mis;
pub mod segment;
pub mod vertex;
pub mod walk;

pub use vertex::{Vertex, VertexKind};
