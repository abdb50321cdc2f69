//! Changes to the running model between steps (the window's sliders), each
//! keeping the derived tables consistent with it.

use super::{MaterialChange, Model};
use crate::error::{Error, Result};

impl Model {
    /// sliders) and keeps the coefficient table and the yield laws
    /// consistent with them, so the change acts on the next step. Which terms
    /// exist is decided when the model is built: a shear modulus or a
    /// cohesion for a material that has none is refused (that needs a new
    /// model). Values must be finite, the viscosity and modulus positive,
    /// the cohesion non-negative.
    pub fn change_material(&mut self, index: usize, change: MaterialChange) -> Result<()> {
        let bad = |message: String| Err(Error::Parameter(message));
        let Some(m) = self.materials.get(index) else {
            return bad(format!(
                "there is no material {index} ({} in the scene)",
                self.materials.len()
            ));
        };
        let name = &m.name;
        if let Some(eta) = change.viscosity
            && !(eta.is_finite() && eta > 0.0)
        {
            return bad(format!("viscosity of `{name}` must be positive and finite, not {eta}"));
        }
        if let Some(mu) = change.shear_modulus {
            if m.shear_modulus.is_none() {
                return bad(format!("`{name}` has no shear modulus: elasticity needs a new model"));
            }
            if !(mu.is_finite() && mu > 0.0) {
                return bad(format!(
                    "shear modulus of `{name}` must be positive and finite, not {mu}"
                ));
            }
        }
        if let Some(c) = change.cohesion {
            if m.yield_law.is_none() {
                return bad(format!("`{name}` has no yield law: yield needs a new model"));
            }
            if !(c.is_finite() && c >= 0.0) {
                return bad(format!("cohesion of `{name}` must be non-negative and finite, not {c}"));
            }
        }
        let m = &mut self.materials[index];
        if let Some(eta) = change.viscosity {
            m.viscosity = eta;
        }
        if let (Some(mu), Some(old)) = (change.shear_modulus, m.shear_modulus.as_mut()) {
            *old = mu;
        }
        if let (Some(c), Some(law)) = (change.cohesion, m.yield_law.as_mut()) {
            law.cohesion = c;
        }
        self.materials_changed();
        Ok(())
    }

    /// Changes the elastic observation interval `dt_e` (paper §3) between
    /// steps; refused in a scene without elasticity.
    pub fn set_dt_e(&mut self, dt_e: f64) -> Result<()> {
        let Some(e) = self.elastic.as_mut() else {
            return Err(Error::Parameter("the scene has no elasticity, so no dt_e".into()));
        };
        if !(dt_e.is_finite() && dt_e > 0.0) {
            return Err(Error::Parameter(format!(
                "dt_e must be positive and finite, not {dt_e}"
            )));
        }
        e.dt_e = dt_e;
        self.materials_changed();
        Ok(())
    }

    /// Changes the cap on the time step (None: the Courant limit alone).
    pub fn set_dt_max(&mut self, dt_max: Option<f64>) -> Result<()> {
        if let Some(dt) = dt_max
            && !(dt.is_finite() && dt > 0.0)
        {
            return Err(Error::Parameter(format!(
                "dt_max must be positive and finite, not {dt}"
            )));
        }
        self.time_control.dt_max = dt_max;
        Ok(())
    }

    /// Changes the Rayleigh number between steps (the window's slider);
    /// refused where the scene has none.
    pub fn set_rayleigh(&mut self, ra: f64) -> Result<()> {
        let Some(t) = self.thermal.as_mut() else {
            return Err(Error::Parameter(
                "the scene has no temperature, so no Rayleigh number".into(),
            ));
        };
        t.set_rayleigh(ra).map_err(Error::Parameter)?;
        self.velocity_history = None;
        self.pressure_history.clear();
        Ok(())
    }

    /// Rebuilds what depends on the materials: the coefficient table (also
    /// rebuilt every step) and the yield laws.
    pub(super) fn materials_changed(&mut self) {
        self.set_particle_viscosity();
        self.table = self.material_table(self.table.interval);
        self.plasticity.laws = self.materials.iter().map(|m| m.yield_law.clone()).collect();
        // A changed parameter changes the flow at once: no extrapolation across it.
        self.velocity_history = None;
        self.pressure_history.clear();
    }
}
