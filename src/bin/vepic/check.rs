//! `vepic check`: a scene validated and what it will model printed.

use std::path::Path;

use vepic::say;
use vepic::scene::Scene;

/// Validates the scene at `path` (with the `--set` overrides) and prints
/// what it models.
pub(crate) fn check(path: &Path, set: &[String]) -> anyhow::Result<()> {
    let scene = Scene::load(path, set)?;
    let spec = &scene.spec;
    say!("{}: {}", path.display(), scene.title);
    say!("units: {}", scene.units);
    say!(
        "mesh: {} × {} elements over [{}, {}] × [{}, {}], {} particles per cell ({}–{})",
        spec.mesh.nx,
        spec.mesh.nz,
        spec.mesh.x_range()[0],
        spec.mesh.x_range()[1],
        spec.mesh.z_range()[0],
        spec.mesh.z_range()[1],
        spec.particles.population.target,
        spec.particles.population.min,
        spec.particles.population.max
    );
    say!("models:");
    for line in vepic::rheology::Terms::from_materials(&spec.materials).describe(spec.elastic.as_ref()) {
        say!("  - {line}");
    }
    for line in vepic::thermal::describe(spec.thermal.as_ref(), &spec.materials) {
        say!("  - {line}");
    }
    say!(
        "  - {}",
        vepic::model::IntegrationPoints::for_scene(&spec.materials, &spec.boundary).describe()
    );
    say!("materials:");
    for m in &spec.materials {
        let bulk = m
            .bulk_viscosity
            .map_or("incompressible".to_string(), |xi| format!("ξ = {xi:e}"));
        say!("  - {}: ρ = {:e}, η = {:e}, {bulk}", m.name, m.density, m.viscosity);
    }
    say!("probes:");
    for p in &spec.probes {
        say!(
            "  - {} ({}){}",
            p.name,
            p.quantity.name(),
            match (&p.analytic, p.reference) {
                (Some(_), _) => " with analytic value".to_string(),
                (None, Some(r)) => format!(" against the published {r}"),
                (None, None) => String::new(),
            }
        );
    }
    for w in &scene.warnings {
        say!("warning: {w}");
    }
    say!("ok");
    Ok(())
}
