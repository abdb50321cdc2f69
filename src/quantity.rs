//! The quantities a probe, a profile, a colouring or an output column can
//! read, by name. It depends on nothing: the analytic solutions, the scene
//! checks and the outputs name quantities without the model.

/// What a probe reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    Vx,
    Vz,
    Speed,
    /// Pressure (element value).
    Pressure,
    /// Deviatoric strain-rate invariant `sqrt(½ D̂_ij D̂_ij)`.
    StrainRate,
    /// Deviatoric stress `τ_xx` (the particles' stress; viscous: `2 η D̂_xx`).
    TauXx,
    /// Deviatoric stress `τ_xz`.
    TauXz,
    /// Stress invariant `sqrt(J2) = sqrt(½ τ_ij τ_ij)`.
    SqrtJ2,
    /// Root-mean-square velocity over the box (`Domain` site only).
    Vrms,
    /// Accumulated plastic strain (particles).
    PlasticStrain,
    /// Plastic fraction `1 − η_vep/η_ve` of the last step (particles).
    PlasticFraction,
    /// Position of the site (a tracer's, to follow material).
    X,
    Z,
    /// Free-surface displacement `h` at a point of the surface.
    Topography,
    /// Largest `h` over a range of the surface (a forebulge's height).
    TopographyMax,
    /// Where that maximum lies (x; parabolic through the three nodes around it).
    TopographyArgmax,
    /// Temperature (nodal field; over the domain, its mean).
    Temperature,
    /// Nusselt number through the top / the bottom (consistent boundary flux,
    /// [`crate::thermal`]; `Domain` site only).
    NusseltTop,
    NusseltBottom,
    /// rms of `v_x` along the top of the box, and its largest `|v_x|`.
    SurfaceVrms,
    SurfaceVmax,
    /// Surface rms velocity over the whole box's rms velocity (Tackley 2000):
    /// ≈ 0 under a stagnant lid, ≈ 1 and above for mobile plates.
    Mobility,
}

impl Quantity {
    pub const ALL: [(&'static str, Quantity); 22] = [
        ("vx", Quantity::Vx),
        ("vz", Quantity::Vz),
        ("speed", Quantity::Speed),
        ("p", Quantity::Pressure),
        ("strain_rate", Quantity::StrainRate),
        ("tau_xx", Quantity::TauXx),
        ("tau_xz", Quantity::TauXz),
        ("sqrt_j2", Quantity::SqrtJ2),
        ("vrms", Quantity::Vrms),
        ("plastic_strain", Quantity::PlasticStrain),
        ("plastic_fraction", Quantity::PlasticFraction),
        ("x", Quantity::X),
        ("z", Quantity::Z),
        ("topography", Quantity::Topography),
        ("topography_max", Quantity::TopographyMax),
        ("topography_argmax", Quantity::TopographyArgmax),
        ("temperature", Quantity::Temperature),
        ("nusselt_top", Quantity::NusseltTop),
        ("nusselt_bottom", Quantity::NusseltBottom),
        ("surface_vrms", Quantity::SurfaceVrms),
        ("surface_vmax", Quantity::SurfaceVmax),
        ("mobility", Quantity::Mobility),
    ];
    pub fn parse(s: &str) -> Option<Quantity> {
        Self::ALL.iter().find(|(n, _)| *n == s).map(|&(_, q)| q)
    }
    /// Whole-box quantities, read without a site.
    pub fn is_global(self) -> bool {
        matches!(
            self,
            Quantity::Vrms
                | Quantity::NusseltTop
                | Quantity::NusseltBottom
                | Quantity::SurfaceVrms
                | Quantity::SurfaceVmax
                | Quantity::Mobility
        )
    }
    /// Quantities that need the scene's temperature.
    pub fn needs_temperature(self) -> bool {
        matches!(
            self,
            Quantity::Temperature | Quantity::NusseltTop | Quantity::NusseltBottom
        )
    }
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, q)| *q == self)
            .map(|(n, _)| *n)
            .unwrap_or("?")
    }
}
