//! What the window remembers between launches (eframe storage).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::colour::{ColourField, ColourMap, Colouring};

/// The persisted settings. Unknown or missing fields take their defaults, so
/// an old settings file never stops the window from opening.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// [`ColourField::name`].
    pub colour_field: String,
    /// [`ColourMap::name`].
    pub colour_map: String,
    pub log: bool,
    pub fixed: Option<(f64, f64)>,
    pub show_mesh: bool,
    pub show_arrows: bool,
    /// Isotherms over the view (scenes with temperature).
    pub show_isotherms: bool,
    /// Factor on the particles' quads, each its share of its element's
    /// lattice at 1 (a little over 1 hides the seams between moved particles).
    pub point_scale: f32,
    pub steps_per_frame: u32,
    /// Steps per second at most (0: as fast as the solver goes).
    pub max_rate: f64,
    /// The last scene opened from a file.
    pub scene: Option<PathBuf>,
    pub record_path: String,
    pub show_plot: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            colour_field: ColourField::SqrtJ2.name().into(),
            colour_map: ColourField::SqrtJ2.default_map().name().into(),
            log: false,
            fixed: None,
            show_mesh: false,
            show_arrows: false,
            show_isotherms: false,
            point_scale: 1.1,
            steps_per_frame: 1,
            max_rate: 0.0,
            scene: None,
            record_path: "vepic-recording.rrd".into(),
            show_plot: true,
        }
    }
}

impl Settings {
    pub fn colouring(&self) -> Colouring {
        let field = ColourField::parse(&self.colour_field).unwrap_or(ColourField::SqrtJ2);
        Colouring {
            field,
            map: ColourMap::parse(&self.colour_map).unwrap_or(field.default_map()),
            fixed: self.fixed.filter(|(a, b)| a.is_finite() && b.is_finite() && a < b),
            log: self.log,
        }
    }

    pub fn set_colouring(&mut self, c: &Colouring) {
        self.colour_field = c.field.name().into();
        self.colour_map = c.map.name().into();
        self.log = c.log;
        self.fixed = c.fixed;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_round_trip_and_tolerate_old_files() {
        let mut s = Settings {
            show_mesh: true,
            ..Default::default()
        };
        let c = Colouring {
            field: ColourField::Pressure,
            map: ColourMap::Magma,
            fixed: Some((-1.0, 2.0)),
            log: false,
        };
        s.set_colouring(&c);
        let text = toml::to_string(&s).expect("serialise");
        let back: Settings = toml::from_str(&text).expect("parse");
        assert_eq!(back.colouring(), c);
        assert!(back.show_mesh);
        // A file from another version: unknown names and missing fields.
        let old: Settings = toml::from_str("colour_field = \"no_such_field\"\nshow_arrows = true\n").expect("parse");
        assert_eq!(old.colouring().field, ColourField::SqrtJ2);
        assert!(old.show_arrows && !old.show_mesh);
        // Inverted fixed limits are dropped rather than used.
        let bad = Settings {
            fixed: Some((3.0, 1.0)),
            ..Default::default()
        };
        assert_eq!(bad.colouring().fixed, None);
    }
}
