//! vepic's integration tests, one crate (like nalgebra's) so they link once.
//!
//! Every bound is a measured error with a margin; each test's comment says
//! what was measured. Grouped by what they check: the benchmarks, each
//! named by its section of docs/benchmarks.md; the solver and the time
//! step; input and output (the binary, scenes, checkpoints, ParaView files,
//! recordings, the bench report); the window.

mod common;

mod benchmarks {
    mod b10_crameri;
    mod b1_compression;
    mod b2_maxwell;
    mod b3_flexure;
    mod b4_b8_convection;
    mod b5_rayleigh_taylor;
    mod b6_b11_yield;
    mod b7_nonlinear;
    mod b8_lid_regimes;
    mod b9_profiles;
}

mod solver {
    mod equivalence;
    mod factor_reuse;
    mod jaumann;
    mod mixing;
    mod nonlinear_convergence;
    mod paint;
    mod pressure_guess;
    mod push;
    mod stokes_convergence;
    mod time_step;
    mod viscosity_jump;
}

mod io {
    mod bench;
    mod checkpoint;
    mod checkpoint_folder;
    mod cli;
    mod lesson;
    mod mutation;
    #[cfg(feature = "rerun")]
    mod record;
    #[cfg(all(feature = "rerun", feature = "gui"))]
    mod record_edits;
    mod scene_errors;
    mod scene_limits;
    mod sweep;
    mod vtk;
}

#[cfg(feature = "gui")]
mod window {
    mod gui;
    mod gui_lessons;
    mod gui_paint;
}
