//! Validated newtypes: one rule of one field each, checked while the file
//! is read. A type's `TryFrom` error is the message the reader sees, and
//! `toml` puts the value's span on it, so it names the file, line, column
//! and field. Quantities are named in Moresi, Dufour & Mühlhaus (2001)'s
//! words: η the shear viscosity, μ the shear modulus, Δt_e the elastic
//! interval, and so on.

use std::marker::PhantomData;

use serde::Deserialize;

use super::MAX_MAGNITUDE;
use crate::colour::ColourField;

use crate::probe::Quantity;
use crate::rheology::HistoryScheme;

/// What a quantity is called in its error message.
pub trait Named {
    const NAME: &'static str;
    /// Whether its value lies within [[`MIN_MAGNITUDE`], [`MAX_MAGNITUDE`]]:
    /// the quantities of the model, which the solve multiplies and divides;
    /// not the stopping thresholds (a tolerance or a rate of 1e-300 asks
    /// for a loop or a run that never stops early).
    const BOUNDED: bool = true;
}

macro_rules! named {
    ($($(#[$doc:meta])* $marker:ident = $name:literal $(($unbounded:ident))?;)*) => {
        $(
            $(#[$doc])*
            #[derive(Debug, Clone, Copy, PartialEq)]
            pub struct $marker;
            impl Named for $marker {
                const NAME: &'static str = $name;
                $(const BOUNDED: bool = { let _ = stringify!($unbounded); false };)?
            }
        )*
    };
}

named! {
    /// ρ, the density.
    Density = "density";
    /// η, the shear viscosity.
    Viscosity = "viscosity";
    /// ξ, the bulk viscosity.
    BulkViscosity = "bulk viscosity";
    /// μ, the elastic shear modulus.
    ShearModulus = "the shear modulus";
    /// K, the elastic bulk modulus.
    BulkModulus = "the bulk modulus";
    /// C, the cohesion of the yield criterion (τ_yield of von Mises).
    Cohesion = "the cohesion";
    /// The Courant number of the advection step.
    Courant = "the Courant number";
    /// The largest time step Δt.
    DtMax = "dt_max";
    /// The end of the run.
    EndTime = "the end time";
    /// Δt_e, the elastic observation interval of the stress history.
    ElasticStep = "dt_e";
    /// The penalty λ of the pressure iteration.
    Penalty = "the penalty";
    /// A convergence tolerance.
    Tolerance = "the tolerance" (unbounded);
    /// The steady-state stop's largest relative change per unit model time.
    SteadyRate = "time.steady.rate" (unbounded);
    /// The lower bound on effective viscosities at yield.
    ViscosityFloor = "the viscosity floor";
    /// κ, the thermal diffusivity.
    Diffusivity = "the thermal diffusivity";
    /// Ra, the Rayleigh number.
    Rayleigh = "the Rayleigh number";
    /// α, the thermal expansivity.
    Expansivity = "the thermal expansivity";
}

/// The smallest positive value a [`Positive`] or [`NonNegative`] field
/// takes, 1/[`MAX_MAGNITUDE`]: with it, the ratio of two of them (η/μ, a
/// relaxation time) and their product stay normal doubles.
pub const MIN_MAGNITUDE: f64 = 1.0 / MAX_MAGNITUDE;

/// The message of a value outside [`MIN_MAGNITUDE`, `MAX_MAGNITUDE`].
fn out_of_range(name: &str, v: f64) -> String {
    format!(
        "{name} must lie between {MIN_MAGNITUDE:e} and {MAX_MAGNITUDE:e} (so that products and ratios of two such values stay normal doubles), got {v:e}"
    )
}

/// A value that must be positive and finite (η, ξ, μ, K, C, Δt, …), within
/// [[`MIN_MAGNITUDE`], [`MAX_MAGNITUDE`]] where [`Named::BOUNDED`]; `N` names it.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(try_from = "f64", bound = "N: Named")]
pub struct Positive<N>(f64, PhantomData<N>);

impl<N> Positive<N> {
    /// A default known to be valid.
    pub(super) fn new(v: f64) -> Self {
        Positive(v, PhantomData)
    }
    pub fn get(self) -> f64 {
        self.0
    }
}

impl<N: Named> TryFrom<f64> for Positive<N> {
    type Error = String;
    fn try_from(v: f64) -> std::result::Result<Self, String> {
        if !(v.is_finite() && v > 0.0) {
            Err(format!("{} must be positive and finite, got {v}", N::NAME))
        } else if N::BOUNDED && !(MIN_MAGNITUDE..=MAX_MAGNITUDE).contains(&v) {
            Err(out_of_range(N::NAME, v))
        } else {
            Ok(Positive::new(v))
        }
    }
}

/// A value that must be zero or positive and finite (ρ); `N` names it.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(try_from = "f64", bound = "N: Named")]
pub struct NonNegative<N>(f64, PhantomData<N>);

impl<N> NonNegative<N> {
    /// A default known to be valid.
    pub(super) fn new(v: f64) -> Self {
        NonNegative(v, PhantomData)
    }
    pub fn get(self) -> f64 {
        self.0
    }
}

impl<N> Default for NonNegative<N> {
    fn default() -> Self {
        NonNegative(0.0, PhantomData)
    }
}

impl<N: Named> TryFrom<f64> for NonNegative<N> {
    type Error = String;
    fn try_from(v: f64) -> std::result::Result<Self, String> {
        if !(v.is_finite() && v >= 0.0) {
            Err(format!("{} must be zero or positive and finite, got {v}", N::NAME))
        } else if N::BOUNDED && v != 0.0 && !(MIN_MAGNITUDE..=MAX_MAGNITUDE).contains(&v) {
            Err(out_of_range(N::NAME, v))
        } else {
            Ok(NonNegative(v, PhantomData))
        }
    }
}

/// A pair `[min, max]` of finite numbers with `min < max` (the box's extent, a region's).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "Exact<2>")]
pub struct Interval([f64; 2]);

impl Interval {
    pub fn get(self) -> [f64; 2] {
        self.0
    }
}

impl TryFrom<Exact<2>> for Interval {
    type Error = String;
    fn try_from(Exact(r): Exact<2>) -> std::result::Result<Self, String> {
        if let Some(v) = r.iter().find(|v| !v.is_finite()) {
            Err(format!("must be finite, got {v}"))
        } else if let Some(v) = r.iter().find(|v| v.abs() > MAX_MAGNITUDE) {
            Err(format!("must be at most {MAX_MAGNITUDE:e} in magnitude, got {v:e}"))
        } else if r[1] > r[0] {
            Ok(Interval(r))
        } else {
            Err(format!(
                "must be an increasing pair [min, max], got [{}, {}]",
                r[0], r[1]
            ))
        }
    }
}

/// A pair of finite numbers, at most [`MAX_MAGNITUDE`] (the gravity vector `(g_x, g_z)`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(try_from = "Exact<2>")]
pub struct FinitePair([f64; 2]);

impl FinitePair {
    pub fn get(self) -> [f64; 2] {
        self.0
    }
}

impl TryFrom<Exact<2>> for FinitePair {
    type Error = String;
    fn try_from(Exact(r): Exact<2>) -> std::result::Result<Self, String> {
        match r.iter().find(|v| !v.is_finite()) {
            Some(v) => Err(format!("must be finite, got {v}")),
            None => match r.iter().find(|v| v.abs() > MAX_MAGNITUDE) {
                Some(v) => Err(format!("must be at most {MAX_MAGNITUDE:e} in magnitude, got {v:e}")),
                None => Ok(FinitePair(r)),
            },
        }
    }
}

/// Elements along one side of the mesh: at least 1, at most 2¹⁵ (what the mesh indexes).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "i64")]
pub struct ElementCount(usize);

impl ElementCount {
    pub fn get(self) -> usize {
        self.0
    }
}

impl TryFrom<i64> for ElementCount {
    type Error = String;
    fn try_from(n: i64) -> std::result::Result<Self, String> {
        if n < 1 {
            Err(format!("the number of elements must be at least 1, got {n}"))
        } else if n > 1 << 15 {
            Err(format!(
                "{n} elements along one side is beyond what vepic can index; use at most 32768"
            ))
        } else {
            Ok(ElementCount(n as usize))
        }
    }
}

/// The particles seeded per cell: between 1 and 1024 (default 16).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "i64")]
pub struct ParticlesPerCell(usize);

impl ParticlesPerCell {
    pub fn get(self) -> usize {
        self.0
    }
}

impl Default for ParticlesPerCell {
    fn default() -> Self {
        ParticlesPerCell(16)
    }
}

impl TryFrom<i64> for ParticlesPerCell {
    type Error = String;
    fn try_from(n: i64) -> std::result::Result<Self, String> {
        if (1..=1024).contains(&n) {
            Ok(ParticlesPerCell(n as usize))
        } else {
            Err(format!("must be between 1 and 1024, got {n}"))
        }
    }
}

/// The random offset of seeded particles, in sub-cells: in [0, 1].
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(try_from = "f64")]
pub struct Jitter(f64);

impl Jitter {
    pub fn get(self) -> f64 {
        self.0
    }
}

impl TryFrom<f64> for Jitter {
    type Error = String;
    fn try_from(v: f64) -> std::result::Result<Self, String> {
        if (0.0..=1.0).contains(&v) {
            Ok(Jitter(v))
        } else {
            Err(format!("must be in [0, 1] (sub-cells), got {v}"))
        }
    }
}

/// The free-surface stabilisation θ (Kaus, Mühlhaus & May 2010): in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "f64")]
pub struct Stabilization(f64);

impl Stabilization {
    pub fn get(self) -> f64 {
        self.0
    }
}

impl TryFrom<f64> for Stabilization {
    type Error = String;
    fn try_from(t: f64) -> std::result::Result<Self, String> {
        if t.is_finite() && (0.0..=1.0).contains(&t) {
            Ok(Stabilization(t))
        } else {
            Err(format!("θ must lie in [0, 1], got {t}"))
        }
    }
}

/// The friction angle φ of the Drucker–Prager yield criterion, in degrees: in [0, 90).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(try_from = "f64")]
pub struct FrictionAngle(f64);

impl FrictionAngle {
    pub fn radians(self) -> f64 {
        self.0.to_radians()
    }
}

impl TryFrom<f64> for FrictionAngle {
    type Error = String;
    fn try_from(v: f64) -> std::result::Result<Self, String> {
        if (0.0..90.0).contains(&v) {
            Ok(FrictionAngle(v))
        } else {
            Err(format!("the friction angle must be in [0, 90) degrees, got {v}"))
        }
    }
}

/// A largest number of iterations: at least 1.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "i64")]
pub struct Iterations(pub(super) usize);

impl Iterations {
    pub fn get(self) -> usize {
        self.0
    }
}

impl TryFrom<i64> for Iterations {
    type Error = String;
    fn try_from(n: i64) -> std::result::Result<Self, String> {
        if n >= 1 {
            Ok(Iterations(n as usize))
        } else {
            Err("must be at least 1".into())
        }
    }
}

/// A probe's name, which becomes a CSV column: non-empty, no comma, quote or newline.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "String")]
pub struct ProbeName(String);

impl ProbeName {
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl TryFrom<String> for ProbeName {
    type Error = String;
    fn try_from(name: String) -> std::result::Result<Self, String> {
        if name.is_empty() || name.contains([',', '"', '\n']) {
            Err(
                "a probe name must be non-empty and contain no comma, quote or newline (it becomes a CSV column)"
                    .into(),
            )
        } else {
            Ok(ProbeName(name))
        }
    }
}

/// What a probe reads: one of the names of [`Quantity::ALL`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "String")]
pub struct QuantityName {
    pub quantity: Quantity,
    pub name: String,
}

impl TryFrom<String> for QuantityName {
    type Error = String;
    fn try_from(name: String) -> std::result::Result<Self, String> {
        match Quantity::parse(&name) {
            Some(quantity) => Ok(QuantityName { quantity, name }),
            None => {
                let known: Vec<&str> = Quantity::ALL.iter().map(|(n, _)| *n).collect();
                Err(format!("unknown quantity `{name}`; known: {}", known.join(", ")))
            }
        }
    }
}

/// A string choice of the file: its spellings, and what its message calls it.
trait Choice: Copy + 'static {
    const WHAT: &'static str;
    const ALL: &'static [(&'static str, Self)];
}

/// The choice spelled `s`, or a message that lists the known spellings.
fn choose<C: Choice>(s: String) -> std::result::Result<C, String> {
    match C::ALL.iter().find(|(name, _)| *name == s) {
        Some(&(_, c)) => Ok(c),
        None => {
            let known: Vec<&str> = C::ALL.iter().map(|(name, _)| *name).collect();
            Err(format!("unknown {} `{s}`; known: {}", C::WHAT, known.join(", ")))
        }
    }
}

/// How the stress history is integrated over Δt_e (see [`HistoryScheme`]):
/// `"exponential"` or `"first_order"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(try_from = "String")]
pub enum SchemeName {
    /// The exact solution of the Maxwell relation over a step of constant rate.
    Exponential,
    /// The paper's first-order backward difference.
    FirstOrder,
}

impl Choice for SchemeName {
    const WHAT: &'static str = "history scheme";
    const ALL: &'static [(&'static str, Self)] = &[
        ("exponential", SchemeName::Exponential),
        ("first_order", SchemeName::FirstOrder),
    ];
}

impl TryFrom<String> for SchemeName {
    type Error = String;
    fn try_from(s: String) -> std::result::Result<Self, String> {
        choose(s)
    }
}

impl From<SchemeName> for HistoryScheme {
    fn from(s: SchemeName) -> HistoryScheme {
        match s {
            SchemeName::Exponential => HistoryScheme::Exponential,
            SchemeName::FirstOrder => HistoryScheme::FirstOrder,
        }
    }
}

/// The iteration of the nonlinear (yield) loop (see
/// [`crate::nonlinear::NonlinearMethod`]): `"picard"`, `"anderson"` or `"newton"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(try_from = "String")]
pub enum MethodName {
    Picard,
    /// Anderson-accelerated Picard.
    Anderson,
    /// Picard–Newton with a backtracking line search.
    Newton,
}

impl Choice for MethodName {
    const WHAT: &'static str = "method";
    const ALL: &'static [(&'static str, Self)] = &[
        ("picard", MethodName::Picard),
        ("anderson", MethodName::Anderson),
        ("newton", MethodName::Newton),
    ];
}

impl TryFrom<String> for MethodName {
    type Error = String;
    fn try_from(s: String) -> std::result::Result<Self, String> {
        choose(s)
    }
}

/// The colour field a scene opens with (`[view] colour`): one of
/// [`ColourField`]'s names (`"material"`, `"sqrt_j2"`, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(try_from = "String")]
pub struct ColourName(pub ColourField);

impl TryFrom<String> for ColourName {
    type Error = String;
    fn try_from(s: String) -> std::result::Result<Self, String> {
        ColourField::parse(&s).map(ColourName).ok_or_else(|| {
            let known: Vec<&str> = ColourField::ALL.iter().map(|f| f.name()).collect();
            format!("unknown colour field `{s}`; known: {}", known.join(", "))
        })
    }
}

// Fixed-length arrays. serde's `[f64; N]` reads N elements and toml drops
// the rest without a word, so `x = [0, 1, 2]` would quietly be `[0, 1]`:
// these read the whole array and refuse any other length (toml puts the
// array's line and column on the error).

/// An array of exactly `N` numbers.
pub struct Exact<const N: usize>(pub(super) [f64; N]);

impl<'de, const N: usize> Deserialize<'de> for Exact<N> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        let len = v.len();
        let expected = format!("an array of {N} numbers");
        v.try_into()
            .map(Exact)
            .map_err(|_| serde::de::Error::invalid_length(len, &expected.as_str()))
    }
}
