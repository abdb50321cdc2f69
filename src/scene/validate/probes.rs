//! Probes: what each reads, where, and the analytic value it is compared with.

use std::collections::BTreeSet;

use crate::analytic::Analytic;
use crate::boundary::{Boundary, SideCondition};
use crate::error::Result;
use crate::geometry::{Region, material_at};
use crate::material::Material;
use crate::probe::{Probe, Profile, ProfilePath, Quantity, Site};
use crate::swarm::Swarm;

use super::{AnalyticFile, ProbeFile, Validator};
use crate::scene::file::ProfileFile;

/// What the probe rules check a probe against.
pub(super) struct ProbeContext<'a> {
    pub box_x: [f64; 2],
    pub box_z: [f64; 2],
    pub nx: usize,
    pub nz: usize,
    pub per_cell: usize,
    pub swarm: &'a Swarm,
    pub boundary: &'a Boundary,
    pub analytic: Option<&'a Analytic>,
    pub analytic_file: Option<&'a AnalyticFile>,
    pub regions: &'a [Region],
    pub materials: &'a [Material],
    /// The scene has a `[temperature]` table, with fixed, different top and
    /// bottom temperatures (what a Nusselt number needs).
    pub temperature: bool,
    pub temperature_contrast: bool,
}

impl Validator<'_> {
    /// Probes: unique names, each probe with its site and analytic value.
    pub(super) fn probes(&self, files: &[ProbeFile], cx: &ProbeContext) -> Result<Vec<Probe>> {
        let mut probes = Vec::new();
        let mut names = BTreeSet::new();
        let mut n_tracers = 0;
        for (k, pf) in files.iter().enumerate() {
            let base = format!("probes.{k}");
            self.unique_name(&base, "probe", pf.name.as_str(), &mut names)?;
            let quantity = pf.quantity.quantity;
            let site = self.probe_site(&base, pf, cx, &mut n_tracers)?;
            if quantity.is_global() && site != Site::Domain {
                return Err(self.err(
                    &format!("{base}.quantity"),
                    format!(
                        "{} is a whole-box quantity: use it without point, tracer or region",
                        pf.quantity.name
                    ),
                ));
            }
            self.temperature_available(&base, quantity, &pf.quantity.name, cx)?;
            if matches!(quantity, Quantity::NusseltTop | Quantity::NusseltBottom) && !cx.temperature_contrast {
                return Err(self.err(
                    &format!("{base}.quantity"),
                    "a Nusselt number needs fixed, different temperatures at the top and the bottom (temperature.top, temperature.bottom)",
                ));
            }
            if let Some(r) = pf.reference {
                if !r.is_finite() {
                    return Err(self.err(&format!("{base}.reference"), format!("must be finite, got {r}")));
                }
                if pf.analytic {
                    return Err(self.err(
                        &format!("{base}.reference"),
                        "give either analytic = true or a reference value, not both",
                    ));
                }
            }
            let analytic = match pf.analytic {
                true => Some(self.probe_analytic(&base, pf, &site, cx)?),
                false => None,
            };
            probes.push(Probe {
                name: pf.name.as_str().to_string(),
                quantity,
                site,
                analytic,
                reference: pf.reference,
            });
        }
        Ok(probes)
    }

    /// Profiles: unique names, one path each (a line inside the box, or the
    /// top; topography only along a free-surface top), a quantity a point
    /// can read, and the analytic curve where the scene's solution gives it.
    pub(super) fn profiles(&self, files: &[ProfileFile], cx: &ProbeContext) -> Result<Vec<Profile>> {
        let mut profiles = Vec::new();
        let mut names = BTreeSet::new();
        let (mx, mz) = (cx.box_x, cx.box_z);
        for (k, pf) in files.iter().enumerate() {
            let base = format!("profiles.{k}");
            self.unique_name(&base, "profile", pf.name.as_str(), &mut names)?;
            let quantity = pf.quantity.quantity;
            if quantity.is_global() || matches!(quantity, Quantity::TopographyMax | Quantity::TopographyArgmax) {
                return Err(self.err(
                    &format!("{base}.quantity"),
                    format!(
                        "{} is one number for the whole box or surface, not a profile",
                        pf.quantity.name
                    ),
                ));
            }
            self.temperature_available(&base, quantity, &pf.quantity.name, cx)?;
            let n_paths = pf.line.is_some() as u8 + pf.surface as u8 + pf.surface_range.is_some() as u8;
            if n_paths != 1 {
                return Err(self.err(
                    &base,
                    "give one of line = { from, to, points }, surface = true or surface_range = [x0, x1]",
                ));
            }
            let path = if let Some(l) = &pf.line {
                let inside = |q: [f64; 2]| q[0] >= mx[0] && q[0] <= mx[1] && q[1] >= mz[0] && q[1] <= mz[1];
                if !inside(l.from) || !inside(l.to) {
                    return Err(self.err(&format!("{base}.line"), "the line must lie inside the box"));
                }
                let points = l.points.get();
                if !(2..=100_000).contains(&points) {
                    return Err(self.err(
                        &format!("{base}.line.points"),
                        format!("needs 2 to 100000 points, got {points}"),
                    ));
                }
                if quantity == Quantity::Topography {
                    return Err(self.err(
                        &format!("{base}.quantity"),
                        "topography is read along the surface: use surface = true",
                    ));
                }
                ProfilePath::Line {
                    from: l.from,
                    to: l.to,
                    points,
                }
            } else {
                let [x0, x1] = pf.surface_range.map_or(mx, |r| r.get());
                if quantity == Quantity::Topography && cx.boundary.top != SideCondition::FreeSurface {
                    return Err(self.err(
                        &format!("{base}.quantity"),
                        "topography needs a free-surface top (boundary.top = \"free_surface\")",
                    ));
                }
                ProfilePath::Surface { x0, x1 }
            };
            let analytic = if pf.analytic {
                let Some(a) = cx.analytic else {
                    return Err(self.err(
                        &format!("{base}.analytic"),
                        "the profile asks for an analytic curve but the scene has no [analytic] section",
                    ));
                };
                if !a.provides().contains(&quantity) {
                    return Err(self.err(
                        &format!("{base}.quantity"),
                        format!("the {} solution does not give `{}`", a.name(), pf.quantity.name),
                    ));
                }
                Some(a.clone())
            } else {
                None
            };
            profiles.push(Profile {
                name: pf.name.as_str().to_string(),
                quantity,
                path,
                analytic,
            });
        }
        Ok(profiles)
    }

    /// A probe's or profile's name, unique among its kind.
    fn unique_name<'n>(&self, base: &str, kind: &str, name: &'n str, names: &mut BTreeSet<&'n str>) -> Result<()> {
        if names.insert(name) {
            Ok(())
        } else {
            Err(self.err(&format!("{base}.name"), format!("{kind} name `{name}` is used twice")))
        }
    }

    /// A quantity that reads the temperature needs the scene's temperature field.
    fn temperature_available(&self, base: &str, quantity: Quantity, name: &str, cx: &ProbeContext) -> Result<()> {
        if quantity.needs_temperature() && !cx.temperature {
            return Err(self.err(
                &format!("{base}.quantity"),
                format!("{name} needs a temperature field: add a [temperature] table"),
            ));
        }
        Ok(())
    }

    /// A probe's site choice: at most one of point, tracer, region, domain,
    /// surface_x or surface_range, and a stretch of the free surface exactly
    /// for the topography quantities (which need a free-surface top).
    fn site_choice(&self, base: &str, pf: &ProbeFile, cx: &ProbeContext) -> Result<()> {
        let quantity = pf.quantity.quantity;
        let n_sites = pf.point.is_some() as u8
            + pf.tracer.is_some() as u8
            + pf.region.is_some() as u8
            + pf.domain as u8
            + pf.surface_x.is_some() as u8
            + pf.surface_range.is_some() as u8;
        if n_sites > 1 {
            return Err(self.err(
                base,
                "give one of point, tracer, region, domain, surface_x or surface_range",
            ));
        }
        let on_surface = matches!(
            quantity,
            Quantity::Topography | Quantity::TopographyMax | Quantity::TopographyArgmax
        );
        if on_surface && cx.boundary.top != SideCondition::FreeSurface {
            return Err(self.err(
                &format!("{base}.quantity"),
                "topography needs a free-surface top (boundary.top = \"free_surface\")",
            ));
        }
        let wants = if quantity == Quantity::Topography {
            (
                pf.surface_x.is_some(),
                "topography is read at a point of the surface: give surface_x = x",
            )
        } else {
            (
                pf.surface_range.is_some(),
                "topography_max and topography_argmax are read over a stretch of the surface: give surface_range = [x0, x1]",
            )
        };
        if on_surface != (pf.surface_x.is_some() || pf.surface_range.is_some()) || (on_surface && !wants.0) {
            return Err(self.err(
                base,
                if on_surface {
                    wants.1
                } else {
                    "surface_x and surface_range are for the topography quantities"
                },
            ));
        }
        Ok(())
    }

    /// A probe's site, inside the box (a region holding particles at the start).
    fn probe_site(&self, base: &str, pf: &ProbeFile, cx: &ProbeContext, n_tracers: &mut usize) -> Result<Site> {
        self.site_choice(base, pf, cx)?;
        let (mx, mz) = (cx.box_x, cx.box_z);
        let inside = |q: [f64; 2]| q[0] >= mx[0] && q[0] <= mx[1] && q[1] >= mz[0] && q[1] <= mz[1];
        Ok(if let Some(x) = pf.surface_x {
            if !(x.is_finite() && x >= mx[0] && x <= mx[1]) {
                return Err(self.err(&format!("{base}.surface_x"), "the point lies outside the box"));
            }
            Site::Surface { x0: x, x1: x }
        } else if let Some(r) = pf.surface_range {
            let [x0, x1] = r.get();
            Site::Surface { x0, x1 }
        } else if let Some(pt) = pf.point {
            if !inside(pt) {
                return Err(self.err(&format!("{base}.point"), "the point lies outside the box"));
            }
            Site::Point { x: pt[0], z: pt[1] }
        } else if let Some(pt) = pf.tracer {
            if !inside(pt) {
                return Err(self.err(&format!("{base}.tracer"), "the tracer starts outside the box"));
            }
            *n_tracers += 1;
            Site::Tracer {
                x: pt[0],
                z: pt[1],
                index: *n_tracers - 1,
            }
        } else if let Some(r) = &pf.region {
            let (x, z) = (r.x.get(), r.z.get());
            self.region_holds_particles(base, x, z, cx)?;
            Site::Region { x, z }
        } else {
            Site::Domain
        })
    }

    /// A region probe is a mean over the particles inside: a region that
    /// holds none at the start would read NaN every step.
    fn region_holds_particles(&self, base: &str, x: [f64; 2], z: [f64; 2], cx: &ProbeContext) -> Result<()> {
        let (mx, mz) = (cx.box_x, cx.box_z);
        if cx.swarm.in_rectangle(x, z).next().is_none() {
            let outside = x[1] < mx[0] || x[0] > mx[1] || z[1] < mz[0] || z[0] > mz[1];
            return Err(self.err(
                &format!("{base}.region"),
                if outside {
                    format!(
                        "the region lies outside the box [{}, {}] × [{}, {}]",
                        mx[0], mx[1], mz[0], mz[1]
                    )
                } else {
                    format!(
                        "the region holds no particle at the start: it is smaller than the particle spacing (about {:.3e} × {:.3e}); enlarge it or raise particles.per_cell",
                        (mx[1] - mx[0]) / (cx.nx as f64 * (cx.per_cell as f64).sqrt()),
                        (mz[1] - mz[0]) / (cx.nz as f64 * (cx.per_cell as f64).sqrt())
                    )
                },
            ));
        }
        Ok(())
    }

    /// A probe's analytic value: the scene's solution gives the quantity,
    /// and the compression solution is read at a point where it holds.
    fn probe_analytic(&self, base: &str, pf: &ProbeFile, site: &Site, cx: &ProbeContext) -> Result<Analytic> {
        let quantity = pf.quantity.quantity;
        let Some(a) = cx.analytic else {
            return Err(self.err(
                &format!("{base}.analytic"),
                "the probe asks for an analytic value but the scene has no [analytic] section",
            ));
        };
        if !a.provides().contains(&quantity) {
            return Err(self.err(
                &format!("{base}.quantity"),
                format!("the {} solution does not give `{}`", a.name(), pf.quantity.name),
            ));
        }
        let point = match *site {
            Site::Point { x, z } | Site::Tracer { x, z, .. } => Some((x, z)),
            _ => None,
        };
        if a.varies_in_space() && point.is_none() {
            return Err(self.err(
                base,
                format!(
                    "the {} solution varies in space: its probes need a point or tracer",
                    a.name()
                ),
            ));
        }
        if let (Analytic::Compression(_), Some(AnalyticFile::Compression { material }), Some((x, z))) =
            (a, cx.analytic_file, point)
        {
            let here = material_at(cx.regions, x, z).map(|m| cx.materials[m as usize].name.as_str());
            // The analytic field holds in the sample and, when the far side is
            // open, in the background too; pressure and stress only in the sample.
            if matches!(
                quantity,
                Quantity::Pressure | Quantity::TauXx | Quantity::SqrtJ2 | Quantity::StrainRate
            ) && here != Some(material.as_str())
            {
                return Err(self.err(base, format!("the compression solution's pressure and stress hold inside the sample `{material}`; this probe starts in `{}`", here.unwrap_or("nothing"))));
            }
        }
        Ok(a.clone())
    }
}
