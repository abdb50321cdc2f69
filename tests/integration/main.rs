//! vepic's integration tests, one crate (like nalgebra's) so they link once.
//!
//! Every bound is a measured error with a margin; each test's comment says
//! what was measured.

mod cli;
mod common;
mod compression;
mod elasticity;
#[cfg(feature = "gui")]
mod gui;
mod plasticity;
mod rayleigh_taylor;
mod scene_errors;
mod stokes_convergence;
mod viscosity_jump;
