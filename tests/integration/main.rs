//! vepic's integration tests, one crate (like nalgebra's) so they link once.
//!
//! Every bound is a measured error with a margin; each test's comment says
//! what was measured.

mod bench;
mod checkpoint;
mod checkpoint_folder;
mod cli;
mod common;
mod compression;
mod crameri;
mod elasticity;
mod equivalence;
mod factor_reuse;
mod flexure;
#[cfg(feature = "gui")]
mod gui;
mod jaumann;
mod lid_map;
mod mixing;
mod mutation;
mod nonlinear;
mod plasticity;
mod pressure_guess;
mod profiles;
mod rayleigh_taylor;
#[cfg(feature = "rerun")]
mod record;
mod scene_errors;
mod scene_limits;
mod stokes_convergence;
mod thermal;
mod time_step;
mod viscosity_jump;
mod vtk;
