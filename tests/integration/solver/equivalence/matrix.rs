//! The matrix of cases: the coarse settings of each scene, the
//! equivalences as constants, and one line per scene and equivalence.

use super::*;

/// Coarse settings, one per scene: few elements, so that the matrix runs
/// in seconds.
pub(super) const COMPRESSION: &[&str] = &["mesh.nx=10", "mesh.nz=10"];
pub(super) const SQUARE_8: &[&str] = &["mesh.nx=8", "mesh.nz=8"];
pub(super) const SQUARE_16: &[&str] = &["mesh.nx=16", "mesh.nz=16"];
/// Plate flexure at 40 × 14.
pub(super) const FLEXURE: &[&str] = &["mesh.nx=40", "mesh.nz=14"];
pub(super) const HALF_SPACE: &[&str] = &["mesh.nz=16"];
pub(super) const LID: &[&str] = &["mesh.nx=16", "mesh.nz=8"];
pub(super) const BANDS: &[&str] = &["mesh.nx=32", "mesh.nz=8"];
/// The shear bands with the nonlinear loop converged far below the scene's
/// 1e-4 (where a run that starts its loop from a better iterate stops
/// elsewhere: 8.3e-3 in the yielding fraction).
pub(super) const BANDS_TIGHT: &[&str] = &["mesh.nx=32", "mesh.nz=8", "solver.nonlinear_tolerance=1e-8"];
pub(super) const SUBDUCTION: &[&str] = &["mesh.nx=32", "mesh.nz=16"];
pub(super) const SPIEGELMAN: &[&str] = &["mesh.nx=24", "mesh.nz=6"];
/// Crameri's relaxation at 28 × 14 (50 km rows: the lid's base on an
/// element edge).
pub(super) const CRAMERI: &[&str] = &["mesh.nx=28", "mesh.nz=14"];
/// The §4 variant with a stiffer sample and dt_e = dt (relaxation time
/// 1e6/1e5 = 10 s, 1e4 steps).
pub(super) const STIFF_SAMPLE: &[&str] = &[
    "mesh.nx=32",
    "mesh.nz=32",
    "materials.sample.mu=1e5",
    "elasticity.dt_e=1e-3",
];

pub(super) const MIRROR: Equivalence = Equivalence::Affine(AffineMap::Mirror);
pub(super) const SHIFT: Equivalence = Equivalence::Affine(AffineMap::Shift);
pub(super) const GEOLOGICAL: Equivalence = Equivalence::Affine(AffineMap::Geological);
pub(super) const MANTLE_SI: Equivalence = Equivalence::Affine(AffineMap::MantleSi);
pub(super) const NEVER: Equivalence = Equivalence::Material(MaterialEdit::NeverYield(None));
pub(super) const NEVER_ON_BACKGROUND: Equivalence = Equivalence::Material(MaterialEdit::NeverYield(Some("background")));

/// A shear modulus `μ = η/α`, `α = 1e-6 dt` (the history factor
/// `e^{−1e6}` underflows to 0) on every viscous material, or on the one
/// named.
pub(super) const fn fast(material: Option<&'static str>, dt: f64) -> Equivalence {
    Equivalence::Material(MaterialEdit::FastRelaxation {
        material,
        ratio: 1e-6,
        dt,
        first_order: false,
    })
}

/// `α = dt/700`: the history factor `e^{−700}` = 1e-304 is still not zero.
pub(super) const fn nearly_fast(material: Option<&'static str>, dt: f64) -> Equivalence {
    Equivalence::Material(MaterialEdit::FastRelaxation {
        material,
        ratio: 1.0 / 700.0,
        dt,
        first_order: false,
    })
}

/// `α = 1e-3 dt` on every material with the first-order history scheme,
/// whose effective viscosity departs from η by O(α/dt).
pub(super) const fn first_order(dt: f64) -> Equivalence {
    Equivalence::Material(MaterialEdit::FastRelaxation {
        material: None,
        ratio: 1e-3,
        dt,
        first_order: true,
    })
}

macro_rules! case {
    ($scene:expr, $eq:expr, $set:expr, $steps:expr, $measured:expr, $bound:expr) => {
        case!($scene, $eq, $set, $steps, $measured, $bound, None)
    };
    ($scene:expr, $eq:expr, $set:expr, $steps:expr, $measured:expr, $bound:expr, $defect:expr) => {
        Case {
            scene: $scene,
            equivalence: $eq,
            set: $set,
            steps: $steps,
            measured: $measured,
            bound: $bound,
            known_defect: $defect,
        }
    };
}

/// The matrix: scene × equivalence, with the difference measured in a
/// release build and its bound.
#[rustfmt::skip]
pub(super) const MATRIX: &[Case] = &[
    // Mirroring the box in x: every side, shape, probe site and flow mapped
    // by x ↦ x0 + x1 − x; v_x and τ_xz change sign. The particles start on
    // a mirror-symmetric lattice (no shipped scene jitters them), so the
    // runs agree to round-off and the solver tolerances.
    case!("compression-viscous.toml", MIRROR, COMPRESSION, 10, 2.2e-11, 6.7e-11),
    case!("compression-compressible.toml", MIRROR, COMPRESSION, 10, 5.3e-15, 1.6e-14),
    case!("compression-viscoelastic.toml", MIRROR, COMPRESSION, 10, 1.5e-13, 4.6e-13),
    case!("rayleigh-taylor.toml", MIRROR, SQUARE_16, 5, 3.5e-12, 1.1e-11),
    case!("maxwell-shear.toml", MIRROR, SQUARE_8, 10, 2.0e-15, 6.0e-15),
    case!("deborah.toml", MIRROR, SQUARE_8, 10, 1.1e-15, 3.5e-15),
    case!("stress-buildup.toml", MIRROR, SQUARE_8, 10, 0.0, 1e-15),
    case!("layered-buildup.toml", MIRROR, SQUARE_8, 10, 2.1e-13, 6.5e-13),
    case!("rotation.toml", MIRROR, SQUARE_8, 10, 3.3e-11, 9.9e-11),
    case!("stress-relaxation.toml", MIRROR, &[], 10, 0.0, 1e-15),
    case!("plate-flexure.toml", MIRROR, FLEXURE, 5, 3.8e-9, 1.2e-8),
    case!("crameri-relaxation.toml", MIRROR, CRAMERI, 5, 7.6e-12, 2.3e-11),
    case!("half-space-cooling.toml", MIRROR, HALF_SPACE, 10, 0.0, 1e-15),
    case!("blankenbach-1a.toml", MIRROR, SQUARE_16, 10, 4.1e-15, 1.3e-14),
    case!("tosi-stagnant-lid.toml", MIRROR, SQUARE_16, 10, 4.1e-12, 1.3e-11),
    case!("lid-regimes.toml", MIRROR, LID, 5, 5.0e-12, 1.5e-11),
    case!("shear-bands.toml", MIRROR, BANDS, 2, 0.0, 1e-15),
    case!("subduction-initiation.toml", MIRROR, SUBDUCTION, 3, 1.4e-9, 4.3e-9),
    case!("spiegelman.toml", MIRROR, SPIEGELMAN, 1, 0.0, 1e-15),

    // Shifting the box two widths right and three quarters of its height
    // down, with everything in it: the runs agree to the round-off of the
    // larger coordinates and the solver tolerances.
    case!("compression-viscous.toml", SHIFT, COMPRESSION, 10, 1.3e-11, 4.0e-11),
    case!("compression-compressible.toml", SHIFT, COMPRESSION, 10, 7.5e-15, 2.3e-14),
    case!("compression-viscoelastic.toml", SHIFT, COMPRESSION, 10, 4.3e-13, 1.3e-12),
    case!("rayleigh-taylor.toml", SHIFT, SQUARE_16, 5, 2.0e-12, 6.2e-12),
    case!("maxwell-shear.toml", SHIFT, SQUARE_8, 10, 1.4e-15, 4.3e-15),
    case!("deborah.toml", SHIFT, SQUARE_8, 10, 2.1e-15, 6.4e-15),
    case!("stress-buildup.toml", SHIFT, SQUARE_8, 10, 7.7e-16, 2.4e-15),
    case!("layered-buildup.toml", SHIFT, SQUARE_8, 10, 1.5e-13, 4.5e-13),
    case!("rotation.toml", SHIFT, SQUARE_8, 10, 7.8e-16, 2.4e-15),
    case!("stress-relaxation.toml", SHIFT, &[], 10, 0.0, 1e-15),
    case!("half-space-cooling.toml", SHIFT, HALF_SPACE, 10, 0.0, 1e-15),
    case!("blankenbach-1a.toml", SHIFT, SQUARE_16, 10, 2.9e-13, 8.8e-13),
    case!("tosi-stagnant-lid.toml", SHIFT, SQUARE_16, 10, 6.5e-12, 2.0e-11),
    case!("lid-regimes.toml", SHIFT, LID, 5, 6.0e-12, 1.8e-11),
    case!("shear-bands.toml", SHIFT, BANDS, 2, 8.0e-11, 2.4e-10),
    case!("subduction-initiation.toml", SHIFT, SUBDUCTION, 3, 4.7e-9, 1.5e-8),
    case!("spiegelman.toml", SHIFT, SPIEGELMAN, 1, 7.9e-11, 2.4e-10),
    // Plate flexure shifted: a floating box (free surface over an
    // open-hydrostatic base) has a rigid vertical mode in the solve without
    // the surface's weight, so its first step starts at the cap instead of
    // from that solve (`Model::estimate_step`); from a singular solve the
    // shifted box's first step was 4.1e-9 long and its probes 4.8 of their
    // largest value off.
    case!("plate-flexure.toml", SHIFT, FLEXURE, 5, 5.1e-9, 1.6e-8),
    case!("crameri-relaxation.toml", SHIFT, CRAMERI, 5, 6.1e-12, 1.9e-11),

    // The same scene in two systems of units, a dimensional and a
    // nondimensional form: the answers agree to the solver tolerances (the
    // pressure iteration's and the nonlinear loop's tolerances are
    // relative).
    case!("compression-viscous.toml", GEOLOGICAL, COMPRESSION, 10, 2.2e-11, 6.6e-11),
    case!("compression-compressible.toml", GEOLOGICAL, COMPRESSION, 10, 7.0e-15, 2.1e-14),
    case!("compression-viscoelastic.toml", GEOLOGICAL, COMPRESSION, 10, 3.2e-13, 9.7e-13),
    case!("rayleigh-taylor.toml", MANTLE_SI, SQUARE_16, 5, 2.0e-12, 6.0e-12),
    case!("maxwell-shear.toml", MANTLE_SI, SQUARE_8, 10, 3.3e-15, 1.0e-14),
    case!("stress-buildup.toml", MANTLE_SI, SQUARE_8, 10, 9.7e-16, 2.9e-15),
    case!("stress-relaxation.toml", Equivalence::Affine(AffineMap::YearsToSeconds), &[], 10, 0.0, 1e-15),
    case!("plate-flexure.toml", MANTLE_SI, FLEXURE, 5, 1.4e-8, 4.2e-8),
    case!("shear-bands.toml", MANTLE_SI, BANDS, 2, 5.8e-11, 1.8e-10),
    case!("subduction-initiation.toml", MANTLE_SI, SUBDUCTION, 3, 1.2e-9, 3.7e-9),
    case!("spiegelman.toml", Equivalence::Affine(AffineMap::SpiegelmanScales), SPIEGELMAN, 1, 2.4e-10, 7.2e-10),

    // A yield law that never acts (cohesion 1e30 on every material without
    // one) changes no probe beyond the solver tolerances.
    case!("compression-viscous.toml", NEVER, COMPRESSION, 2, 5.2e-11, 1.6e-10),
    case!("compression-compressible.toml", NEVER, COMPRESSION, 2, 2.3e-15, 7.0e-15),
    case!("rayleigh-taylor.toml", NEVER, SQUARE_16, 2, 2.0e-9, 6.1e-9),
    case!("maxwell-shear.toml", NEVER, SQUARE_8, 10, 1.4e-15, 4.3e-15),
    case!("deborah.toml", NEVER, SQUARE_8, 10, 1.1e-15, 3.5e-15),
    case!("stress-buildup.toml", NEVER, SQUARE_8, 10, 1.5e-15, 4.7e-15),
    case!("layered-buildup.toml", NEVER, SQUARE_8, 10, 9.2e-11, 2.8e-10),
    case!("rotation.toml", NEVER, SQUARE_8, 10, 2.0e-10, 6.1e-10),
    case!("stress-relaxation.toml", NEVER, &[], 10, 0.0, 1e-15),
    case!("plate-flexure.toml", NEVER, FLEXURE, 5, 4.1e-9, 1.3e-8),
    case!("crameri-relaxation.toml", NEVER, CRAMERI, 5, 8.1e-10, 2.5e-9),
    case!("shear-bands.toml", NEVER, BANDS, 2, 0.0, 1e-15),
    case!("subduction-initiation.toml", NEVER, SUBDUCTION, 3, 0.0, 1e-15),
    case!("spiegelman.toml", NEVER, SPIEGELMAN, 1, 0.0, 1e-15),
    // Over more steps: the advection's midpoint stage reads the law the
    // solve used (`Model::extrapolation_eligible`: no memory, no particle at
    // yield), so a law that does not act keeps the second-order advection
    // (when it tested the presence of a law, 4.0e-6, 2.3e-6 and 7.6e-3).
    case!("compression-viscous.toml", NEVER, COMPRESSION, 10, 1.2e-9, 3.6e-9),
    case!("compression-compressible.toml", NEVER, COMPRESSION, 10, 5.6e-15, 1.7e-14),
    case!("rayleigh-taylor.toml", NEVER, SQUARE_16, 5, 2.7e-9, 8.2e-9),
    // Blankenbach 1a: without a yield law, a scene with one material and
    // no history integrates at fixed 2 × 2 Gauss points; with one, at its
    // particles (which carry the plastic strain). The two quadratures
    // differ by 2.6e-4 in vrms over the first two steps at 16², 6.9e-4 by
    // step 10: the difference of two integration rules, not of the law
    // (0.14 when the advection also switched to first order).
    case!("blankenbach-1a.toml", NEVER, SQUARE_16, 2, 2.6e-4, 7.8e-4),
    case!("blankenbach-1a.toml", NEVER, SQUARE_16, 10, 6.9e-4, 2.1e-3),
    // The §4 visco-elastic compression with a yield law that never acts on
    // the background: the mixed elements' share reads each particle's
    // memory m = max(λa, b) (`particle_pass.rs`), and λ = 1 leaves it as it
    // was. Measured 8.9e-14 for the shipped sample (μ = 1e4, dt_e = 1e-2) at
    // 10², 10 steps, and 2.2e-11 for the stiff sample (μ = 1e5,
    // dt_e = dt = 1e-3) at 32² over 50 steps (a rule that switched on "the
    // scene has a yield law" gave 8.6e-3 and 1.8e-2).
    case!("compression-viscoelastic.toml", NEVER_ON_BACKGROUND, COMPRESSION, 10, 2.3e-13, 6.9e-13),
    case!("compression-viscoelastic.toml", NEVER_ON_BACKGROUND, STIFF_SAMPLE, 50, 5.4e-11, 1.7e-10),

    // A shear modulus whose relaxation time α is far below the step: on
    // every material of a viscous scene (and dt_e = dt), or on the viscous
    // materials of a visco-elastic one. With the exponential history scheme
    // (the default) η_eff = η (1 − e^{−dt_e/α}) and a = e^{−dt_e/α}: at
    // α = 1e-6 dt both are η and 0 exactly, so what is left is the code
    // path's and the solver tolerances (at α = dt/700, a = 1e-304, the
    // differences are the same). With the first-order scheme (eq. 13)
    // η_eff = η dt_e/(α + dt_e) = η (1 − r + O(r²)) and a = r/(1 + r),
    // r = α/dt_e: the first solve's viscosity is a fraction r low, and the
    // difference is O(r), measured at r = 1e-3 (the `first_order` lines).
    case!("compression-viscous.toml", fast(None, 1e-3), COMPRESSION, 2, 0.0, 1e-15),
    case!("compression-compressible.toml", fast(None, 1e-3), COMPRESSION, 2, 0.0, 1e-15),
    case!("rayleigh-taylor.toml", fast(None, 5.0), SQUARE_16, 2, 0.0, 1e-15),
    case!("shear-bands.toml", fast(None, 5e-3), BANDS_TIGHT, 2, 0.0, 1e-15),
    case!("subduction-initiation.toml", fast(Some("mantle"), 0.5), SUBDUCTION, 3, 0.0, 1e-15),
    case!("compression-viscous.toml", nearly_fast(None, 1e-3), COMPRESSION, 2, 0.0, 1e-15),
    case!("rayleigh-taylor.toml", nearly_fast(None, 5.0), SQUARE_16, 2, 0.0, 1e-15),
    case!("compression-viscoelastic.toml", nearly_fast(Some("background"), 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("spiegelman.toml", fast(None, 3.156e10), SPIEGELMAN, 1, 0.0, 1e-15),
    case!("compression-viscoelastic.toml", fast(Some("background"), 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("plate-flexure.toml", fast(Some("mantle"), 0.2), FLEXURE, 5, 0.0, 1e-15),
    case!("compression-viscous.toml", first_order(1e-3), COMPRESSION, 2, 1.0e-3, 3.0e-3),
    case!("compression-compressible.toml", first_order(1e-3), COMPRESSION, 2, 8.0e-4, 2.4e-3),
    case!("rayleigh-taylor.toml", first_order(5.0), SQUARE_16, 2, 9.4e-4, 2.9e-3),
    case!("shear-bands.toml", first_order(5e-3), BANDS_TIGHT, 2, 2.1e-2, 6.5e-2),
    case!("spiegelman.toml", first_order(3.156e10), SPIEGELMAN, 1, 3.2e-5, 9.7e-5),
    // Over more steps: a history factor of 0 is a viscous law, so the
    // advection's midpoint velocity is the viscous scene's (with a test for
    // a shear modulus instead: 4.0e-6, 2.3e-6, 7.6e-3).
    case!("compression-viscous.toml", fast(None, 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("compression-compressible.toml", fast(None, 1e-3), COMPRESSION, 10, 0.0, 1e-15),
    case!("rayleigh-taylor.toml", fast(None, 5.0), SQUARE_16, 5, 0.0, 1e-15),
    // A relaxation time of dt/700 on the background beside the stiff §4
    // sample (μ_background = 7e5 MPa at dt_e = dt = 1e-3): its history
    // factor e^{−700} = 1e-304 is not zero, and enters the mixed elements'
    // share as the particle's memory m, continuously: the runs agree bit
    // for bit (a rule that tested a ≠ 0 gave 1.8e-2 in vx_I).
    case!("compression-viscoelastic.toml", nearly_fast(Some("background"), 1e-3), STIFF_SAMPLE, 50, 0.0, 1e-15),

    // κ = 0 temperature is carried by the flow: a tracer keeps its starting
    // temperature (of ΔT = 1) to the advection's error. The initial fields
    // are linear, so the Q1 field holds them exactly and, in the linear
    // flows (pure shear, rotation, simple shear), would keep holding the
    // exact solution; what is left is the scheme's: its SUPG term is the
    // streamline diffusion τ (u·∇N)(u·∇T) of the steady residual (the
    // lumped mass leaves out the ∂T/∂t part), which a linear field in a
    // rotation feels (3.1e-2 in 20 steps at 16²) and one along a simple
    // shear does not. Where walls move, the mesh moves with them; the
    // fields here vary across that motion only (T = x beside a wall moving
    // in z, T = z beside one moving in x), so the mesh's motion does not
    // enter.
    case!("stress-buildup.toml", Equivalence::Carried { initial: Some("0.5 + x + 0.5*z"), tracers: &[[0.2, 0.1], [-0.3, 0.25]] }, SQUARE_8, 20, 4.0e-4, 1.3e-3),
    case!("layered-buildup.toml", Equivalence::Carried { initial: Some("0.5 + 0.5*x + z"), tracers: &[[0.2, 0.1], [-0.1, -0.3]] }, SQUARE_8, 20, 5.3e-4, 1.7e-3),
    case!("rotation.toml", Equivalence::Carried { initial: Some("x"), tracers: &[[0.7, 0.5], [0.5, 0.3]] }, SQUARE_16, 20, 3.1e-2, 9.4e-2),
    case!("maxwell-shear.toml", Equivalence::Carried { initial: Some("z"), tracers: &[[0.3, 0.6], [0.7, 0.2]] }, SQUARE_8, 10, 5.6e-16, 1.7e-15),
    case!("rayleigh-taylor.toml", Equivalence::Carried { initial: Some("z"), tracers: &[[0.1, 0.25], [0.8, 0.5]] }, SQUARE_16, 10, 3.6e-4, 1.1e-3),
    case!("blankenbach-1a.toml", Equivalence::Carried { initial: None, tracers: &[[0.2, 0.3], [0.7, 0.6]] }, SQUARE_16, 20, 4.3e-2, 1.4e-1),
    case!("compression-viscous.toml", Equivalence::Carried { initial: Some("x"), tracers: &[[0.25, 0.5], [0.1, 0.3]] }, COMPRESSION, 20, 9.3e-4, 2.8e-3),
    case!("subduction-initiation.toml", Equivalence::Carried { initial: Some("z"), tracers: &[[1.5, 0.75], [3.0, 0.4]] }, SUBDUCTION, 5, 2.5e-3, 7.4e-3),
    // Where walls move and the field varies along their motion: the energy
    // equation advects with u − w, w the mesh velocity (ALE). The §4
    // compression's column is compressed homogeneously, so with T = z the
    // mesh moves with the material and the advection is exact: round-off
    // (advected with u it was 9.9e-3 off). The subduction's right wall moves
    // in x, where T = x/4 varies (2.4e-2 advected with u).
    case!("compression-viscous.toml", Equivalence::Carried { initial: Some("z"), tracers: &[[0.25, 0.5], [0.1, 0.3]] }, COMPRESSION, 20, 3.0e-15, 9.0e-15),
    case!("subduction-initiation.toml", Equivalence::Carried { initial: Some("x/4"), tracers: &[[1.5, 0.75], [3.0, 0.4]] }, SUBDUCTION, 5, 7.0e-4, 2.1e-3),

    // Self-convergence where no closed form exists. The design's orders
    // are for the velocity in L2: second order for smooth viscosity
    // (`stokes_convergence`), first order where material interfaces cross
    // elements (`viscosity_jump`), and the frozen-field advection of
    // elastic and yielding scenes is first order in time; the least order
    // accepted is the design's first order (with a margin of 0.2 where the
    // measured order is well above it), and the finer difference is
    // bounded by 3× its value.
    //
    // The lid regimes (a Frank-Kamenetskii lid with yield and elasticity
    // over convection) at 16 × 8, 32 × 16, 64 × 32 with steps 2e-5, 1e-5,
    // 5e-6 to t = 1e-4: order 1.73 (differences 7.9e-2, 2.37e-2).
    case!("lid-regimes.toml", Equivalence::Converges { nx: 16, nz: 8, dt: 2e-5, radius: None, order: 1.73, least: 1.2 }, &[], 5, 2.37e-2, 7.1e-2),
    // Subduction initiation at 32 × 8, 64 × 16, 128 × 32 with steps 1,
    // 0.5, 0.25 to t = 2 (a plate 0.8 elements thick on the coarsest
    // mesh): order 1.22 (differences 1.23e-1, 5.25e-2).
    case!("subduction-initiation.toml", Equivalence::Converges { nx: 32, nz: 8, dt: 1.0, radius: None, order: 1.22, least: 1.0 }, &[], 2, 5.25e-2, 0.158),
    // The shear bands at 32 × 8, 64 × 16, 128 × 32, steps 2e-3, 1e-3,
    // 5e-4 to t = 4e-3, the nonlinear loop to 1e-8, with the seed's radius
    // 0.25 (two elements of the coarsest mesh). A von Mises band has the
    // width of the mesh (nothing regularises it), so the velocity's jump
    // across it is smeared over O(h) and its L2 error is O(h^{1/2}): the
    // least order accepted is 1/2. Measured: order 0.726 (differences
    // 2.90e-2, 1.756e-2). With the shipped seed (radius 0.1, 0.8 elements
    // of the coarsest mesh) the runs are not yet in the asymptotic range:
    // order −0.41 from 32 × 8 (4.03e-3, 5.36e-3) and 0.56 from 64 × 16;
    // Tosi's composite viscosity (0.1 or 1) does not change that (−0.64,
    // −0.62): what converges slowly is the unresolved seed, not the band.
    case!("shear-bands.toml", Equivalence::Converges { nx: 32, nz: 8, dt: 2e-3, radius: Some(0.25), order: 0.726, least: 0.5 }, &["solver.nonlinear_tolerance=1e-8"], 2, 1.756e-2, 5.3e-2),
];
