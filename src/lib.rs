//! # vepic
//!
//! A visco-elasto-plastic particle-in-cell finite-element sandbox for plate
//! tectonics, after Moresi, Dufour & Mühlhaus (2001), "Viscoelastic
//! formulation for modelling of plate tectonics".
//!
//! Q1 velocity and P0 pressure on a deformable rectilinear mesh
//! ([`mesh`]); Lagrangian particles as the integration points ([`swarm`],
//! paper eq. 19); the pressure eliminated element by element with an
//! augmented-Lagrangian iteration for incompressible materials and a sparse
//! Cholesky factorisation whose symbolic part is computed once ([`stokes`]).
//! Scenes are TOML files ([`scene`]); [`model::Model::step`] advances one
//! time step. The library has no GUI dependency; the Rerun recorder
//! ([`record`]) is behind the `rerun` feature.

pub mod analytic;
pub mod boundary;
pub mod checkpoint;
pub mod colour;
pub mod error;
pub mod expression;
pub mod geometry;
pub mod history;
pub mod material;
pub mod memory;
pub mod mesh;
pub mod model;
pub mod nonlinear;
pub mod output;
pub mod particle_pass;
pub mod plasticity;
pub mod probe;
pub mod quantity;
#[cfg(feature = "rerun")]
pub mod record;
pub mod rheology;
pub mod scene;
pub mod stability;
pub mod stokes;
pub mod swarm;
pub mod sweep;
pub mod thermal;
pub mod threads;
pub mod timing;

pub use error::{Error, Result};
pub use model::{Model, ModelSpec, StepReport};
pub mod bench;
// The window (feature `gui`); nothing in the core imports it (its own module
// doc, not an outer one here, so that its links resolve inside `gui`).
#[cfg(feature = "gui")]
pub mod gui;
