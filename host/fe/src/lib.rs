//! `recd-fe`: the REC damper's finite-element model, so that the reduced-order model is
//! calibrated from FE results computed with open solvers (gmsh meshes, GetDP solves).
//!
//! The geometry is axisymmetric and parametrised in one TOML file (`data/rec-damper.toml`, every
//! dimension with its source: the paper, or a documented choice). [`damper`] turns it into a
//! [`model::Model`] of rectangles; [`gmsh`] and [`getdp`] write the mesh and problem files;
//! [`solver`] runs the two programs as child processes and reads what they print; [`problems`]
//! are the damper's FE problems (flux linkage over the piston position, the inductance matrix,
//! the eddy-current force over speed); [`run`] is `recd fe`. The physics on the results is the
//! reduced model's, in `models`: [`table`] (`models::fe_reduction`) reduces them, through the
//! per-phase circuit and a time-domain damper model, to the table `recd calibrate` reads, and
//! [`analytic`] (`models::em_analytic`) holds the closed-form references the tests check the FE
//! against.
//!
//! What it must never do: write outside the output folder it is given (each solve works in a
//! scratch folder inside it), or report a number from a solve whose program failed or whose
//! Newton loop did not converge (each is an error naming the folder, kept for inspection).

pub mod damper;
pub mod error;
pub mod getdp;
pub mod gmsh;
pub mod materials;
pub mod model;
pub mod problems;
mod report;
pub mod run;
pub mod solver;

pub use error::FeError;
pub use models::em_analytic as analytic;
pub use models::fe_reduction as table;
