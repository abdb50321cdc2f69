//! What a [`Model`](super::Model) is built from: the scene's settings as the
//! model takes them, and the parameter changes it accepts while running.

use crate::boundary::Boundary;
use crate::geometry::Region;
use crate::material::Material;
use crate::mesh::Mesh;
use crate::nonlinear::NonlinearSettings;
use crate::probe::{Probe, Profile};
use crate::rheology::{ElasticSettings, Terms};
use crate::stokes::StokesSettings;
use crate::swarm::Population;
use crate::thermal::ThermalSpec;

/// Time control.
#[derive(Clone, Debug)]
pub struct TimeControl {
    /// Courant number: `dt ≤ courant · h_min / |v|_max`.
    pub courant: f64,
    /// Upper bound on the step (the user's cap).
    pub dt_max: Option<f64>,
    /// End of the run in model time.
    pub end: Option<f64>,
    /// Free-surface stabilisation θ ∈ [0, 1] (0: off); see
    /// [`crate::stokes::ElementCoefficients::surface_stiffness`].
    pub stabilization: f64,
    /// Stop at steady state ([`SteadyStop`]): when the chosen probes have
    /// all changed by less than a rate per unit time over a window of
    /// steps, and the top and bottom Nusselt numbers agree where the scene
    /// asks for it.
    pub steady: Option<SteadyStop>,
}

/// The steady-state stop ([`TimeControl::steady`]).
///
/// A probe `v` is calm over the step from its last reading when its change
/// per unit of model time is under the rate,
///
/// ```text
///   |v_n − v_{n−1}| ≤ rate · |v_n| · (t_n − t_{n−1})
/// ```
///
/// (`t` the probes' output times, module docs): the change per step alone
/// shrinks with the step, so a run of short steps would pass it while the
/// state still drifts at a finite rate.
///
/// Where the scene asks for it, the top and bottom Nusselt numbers must
/// also agree. The energy equation (eq. 30) integrated over a box with
/// insulating, impermeable sides gives
///
/// ```text
///   d/dt ∫T dV = q_bottom − q_top + ∫ T ∇·u dV,
/// ```
///
/// (`∫ u·∇T = ∮ T u·n − ∫ T ∇·u`, and `u·n = 0` on the walls), so at a
/// steady state the fluxes agree only as far as the last term vanishes. The
/// Q1–P0 flow is divergence-free only on average over each element, so that
/// term is a discretisation error: measured, the fluxes agree to 1e-9 in
/// the isoviscous Blankenbach 1a at 64², but differ by 25 % in case 2a (a
/// viscosity contrast of 1000) at 16², at a steady state where ⟨T⟩ is
/// constant to 1e-10. The agreement is therefore a check that the mesh
/// resolves the heat balance, asked for per scene
/// ([`SteadyStop::nusselt`]), not part of the test for steadiness.
#[derive(Clone, Debug, PartialEq)]
pub struct SteadyStop {
    /// Indices into [`ModelSpec::probes`] of the probes watched.
    pub probes: Vec<usize>,
    /// Largest relative change per unit model time,
    /// `|v_n − v_{n−1}| / (|v_n| (t_n − t_{n−1}))`.
    pub rate: f64,
    /// Consecutive steps every watched probe must stay under it.
    pub window: usize,
    /// The top–bottom Nusselt agreement, where the scene asks for it.
    pub nusselt: Option<NusseltBalance>,
}

/// The top and bottom Nusselt probes of a steady-state stop ([`SteadyStop`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NusseltBalance {
    /// Index into [`ModelSpec::probes`] of the top's Nusselt number.
    pub top: usize,
    /// Index of the bottom's.
    pub bottom: usize,
    /// Largest relative difference `|Nu_top − Nu_bottom| / |Nu_top|`.
    pub tolerance: f64,
}

/// Particle layout and population limits.
#[derive(Clone, Copy, Debug)]
pub struct ParticleSettings {
    pub population: Population,
    /// Random displacement of the initial regular layout, in sub-cells (0 = regular).
    pub jitter: f64,
    pub seed: u64,
}

/// Everything needed to build a [`Model`](super::Model).
#[derive(Clone, Debug)]
pub struct ModelSpec {
    pub mesh: Mesh,
    pub materials: Vec<Material>,
    pub regions: Vec<Region>,
    pub boundary: Boundary,
    pub gravity: [f64; 2],
    pub particles: ParticleSettings,
    pub time: TimeControl,
    pub stokes: StokesSettings,
    pub probes: Vec<Probe>,
    /// Quantities sampled along lines or the surface each step.
    pub profiles: Vec<Profile>,
    /// Elastic time control, when some material has a shear or bulk modulus.
    pub elastic: Option<ElasticSettings>,
    /// The Picard loop, used only when some material can yield.
    pub nonlinear: NonlinearSettings,
    /// Temperature and its equation (None: no temperature is modelled).
    pub thermal: Option<ThermalSpec>,
    /// A free-surface top's initial displacement at each top node (None: flat).
    pub initial_topography: Option<Vec<f64>>,
}

/// Where the element integrals are taken (paper eq. 19).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegrationPoints {
    /// Lagrangian particles, advected with the flow, carrying material and history.
    Particles,
    /// Fixed 2 × 2 Gauss points in every element: where the particles would
    /// carry nothing (one material, no history, no yield, fixed walls: open
    /// or periodic sides and a free surface lose nothing either) they
    /// are not advected, and a constant viscosity gives a constant matrix.
    Gauss,
}

impl IntegrationPoints {
    /// Gauss points where nothing is carried ([`IntegrationPoints::Gauss`]).
    pub fn for_scene(materials: &[Material], boundary: &Boundary) -> Self {
        let terms = Terms::from_materials(materials);
        let carried = materials.len() > 1 || terms.elastic || terms.bulk_elastic || terms.plastic;
        if !carried && !boundary.moves() {
            IntegrationPoints::Gauss
        } else {
            IntegrationPoints::Particles
        }
    }

    /// One line for `vepic check` and the run log.
    pub fn describe(self) -> &'static str {
        match self {
            IntegrationPoints::Particles => "Lagrangian particles as integration points (eq. 19), advected by RK2",
            IntegrationPoints::Gauss => {
                "fixed 2 × 2 Gauss points (one material, no history, no yield: nothing for particles to carry)"
            }
        }
    }
}

/// A change to one material on the running model ([`Model::change_material`](super::Model::change_material));
/// `None` leaves a parameter as it is.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MaterialChange {
    pub viscosity: Option<f64>,
    pub shear_modulus: Option<f64>,
    pub cohesion: Option<f64>,
}
