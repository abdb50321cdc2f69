//! Bad input never panics: each case gets an `Error::Scene` naming the
//! file, the line and the field.

use std::path::Path;

use vepic::Error;
use vepic::scene::Scene;

use crate::common::line_of;

const GOOD: &str = r#"title = "t"
units = "nondimensional"
[mesh]
x = [0.0, 1.0]
z = [0.0, 1.0]
nx = 8
nz = 8
[materials.a]
density = 1.0
viscosity = 1.0
[[geometry]]
shape = "everywhere"
material = "a"
[boundary]
left = "free_slip"
right = "free_slip"
bottom = "free_slip"
top = "free_slip"
[time]
end = 1.0
dt_max = 0.1
"#;

/// Loads `text` and returns (line, field, message) of the error.
fn error_of(text: &str, overrides: &[&str]) -> (Option<usize>, Option<String>, String) {
    crate::common::scene_error("bad.toml", text, overrides)
}

#[test]
fn the_good_scene_loads() {
    Scene::from_text(Path::new("good.toml"), GOOD, &[]).unwrap();
}

#[test]
fn malformed_toml_names_the_line() {
    let text = GOOD.replace("nz = 8", "nz = = 8");
    let (line, _, msg) = error_of(&text, &[]);
    assert_eq!(line, Some(line_of(&text, "nz = = 8")), "{msg}");
}

#[test]
fn unknown_field_is_denied() {
    let text = GOOD.replace("viscosity = 1.0", "viscosty = 1.0");
    let (line, _, msg) = error_of(&text, &[]);
    assert!(msg.contains("viscosty"), "{msg}");
    assert_eq!(line, Some(line_of(&text, "viscosty")));
}

#[test]
fn negative_or_zero_viscosity_is_refused() {
    for v in ["-1.0", "0.0", "nan"] {
        let text = GOOD.replace("viscosity = 1.0", &format!("viscosity = {v}"));
        let (line, field, msg) = error_of(&text, &[]);
        assert_eq!(field.as_deref(), Some("materials.a.viscosity"), "{msg}");
        assert_eq!(line, Some(line_of(&text, "viscosity =")));
        assert!(msg.contains("positive"), "{msg}");
    }
}

#[test]
fn negative_density_and_bulk_viscosity_are_refused() {
    let (_, field, _) = error_of(&GOOD.replace("density = 1.0", "density = -3.0"), &[]);
    assert_eq!(field.as_deref(), Some("materials.a.density"));
    let (_, field, _) = error_of(
        &GOOD.replace("viscosity = 1.0", "viscosity = 1.0\nbulk_viscosity = -1e3"),
        &[],
    );
    assert_eq!(field.as_deref(), Some("materials.a.bulk_viscosity"));
}

#[test]
fn zero_and_absurd_resolution_are_refused() {
    let (line, field, _) = error_of(&GOOD.replace("nx = 8", "nx = 0"), &[]);
    assert_eq!(field.as_deref(), Some("mesh.nx"));
    assert_eq!(line, Some(6));
    // 30000² elements would need terabytes.
    let (_, field, msg) = error_of(GOOD, &["mesh.nx=30000", "mesh.nz=30000"]);
    assert_eq!(field.as_deref(), Some("mesh.nx"));
    assert!(msg.contains("GiB") && msg.contains("--set"), "{msg}");
}

#[test]
fn geometry_that_assigns_nothing_is_refused() {
    // No entry at all.
    let text = format!(
        "geometry = []\n{}",
        GOOD.replace("[[geometry]]\nshape = \"everywhere\"\nmaterial = \"a\"\n", "")
    );
    let (_, field, _) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("geometry"));
    // Entries that leave part of the box without material.
    let text = GOOD.replace("shape = \"everywhere\"", "shape = \"layer\"\nz = [0.0, 0.5]");
    let (_, field, msg) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("geometry"), "{msg}");
    // An entry that lies outside the box.
    let text = format!("{GOOD}[[geometry]]\nshape = \"circle\"\nmaterial = \"a\"\ncentre = [5.0, 5.0]\nradius = 0.1\n");
    let (line, field, _) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("geometry.1"));
    assert_eq!(
        line,
        Some(line_of(&text, "shape = \"circle\"") - 1),
        "the entry's [[geometry]] header"
    );
}

#[test]
fn unknown_material_in_geometry_is_refused() {
    let (_, field, msg) = error_of(&GOOD.replace("material = \"a\"", "material = \"b\""), &[]);
    assert_eq!(field.as_deref(), Some("geometry.0.material"));
    assert!(msg.contains("unknown material `b`"), "{msg}");
}

#[test]
fn undetermined_velocity_is_refused() {
    let text = GOOD
        .replace("left = \"free_slip\"", "left = \"open\"")
        .replace("right = \"free_slip\"", "right = \"open\"");
    let (_, field, msg) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("boundary"));
    assert!(msg.contains("horizontal translation"), "{msg}");
    let text = GOOD.replace("left = \"free_slip\"", "left = \"periodic\"");
    let (_, field, _) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("boundary.right"));
}

#[test]
fn bad_side_names_the_side() {
    let text = GOOD.replace("top = \"free_slip\"", "top = \"sticky\"");
    let (line, _, msg) = error_of(&text, &[]);
    assert_eq!(line, Some(line_of(&text, "sticky")));
    assert!(msg.contains("sticky"), "{msg}");
    let text = GOOD.replace("top = \"free_slip\"", "top = { type = \"moving_wall\", vx = 1.0 }");
    let (_, field, _) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("boundary.top"));
}

#[test]
fn analytic_that_does_not_fit_is_refused() {
    let text = format!("{GOOD}[analytic]\nkind = \"compression\"\nmaterial = \"a\"\n");
    let (_, field, msg) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("analytic"));
    assert!(msg.contains("moving wall"), "{msg}");
    let text = format!("{GOOD}[[probes]]\nname = \"v\"\nquantity = \"vx\"\npoint = [0.5, 0.5]\nanalytic = true\n");
    let (_, field, _) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("probes.0.analytic"));
}

#[test]
fn bad_probes_are_refused() {
    let text = format!("{GOOD}[[probes]]\nname = \"v\"\nquantity = \"velocity\"\n");
    let (_, field, msg) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("probes.0.quantity"));
    assert!(msg.contains("known: vx"), "{msg}");
    let text = format!("{GOOD}[[probes]]\nname = \"v\"\nquantity = \"vx\"\npoint = [2.0, 0.5]\n");
    let (_, field, _) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("probes.0.point"));
}

#[test]
fn overrides_reach_fields_and_are_named() {
    // An override that makes the scene invalid says so.
    let (_, field, msg) = error_of(GOOD, &["materials.a.eta=-5"]);
    assert_eq!(field.as_deref(), Some("materials.a.viscosity"));
    assert!(msg.contains("--set"), "{msg}");
    // A malformed override.
    let (_, _, msg) = error_of(GOOD, &["mesh.nx"]);
    assert!(msg.contains("KEY=VALUE"), "{msg}");
    // A good one takes effect.
    let s = Scene::from_text(
        Path::new("good.toml"),
        GOOD,
        &["mesh.nx=12".into(), "materials.a.eta=3".into()],
    )
    .unwrap();
    assert_eq!(s.spec.mesh.nx, 12);
    assert_eq!(s.spec.materials[0].viscosity, 3.0);
}

#[test]
fn bad_elastic_input_is_refused() {
    let (_, field, _) = error_of(
        &GOOD.replace("viscosity = 1.0", "viscosity = 1.0\nshear_modulus = -1.0"),
        &[],
    );
    assert_eq!(field.as_deref(), Some("materials.a.shear_modulus"));
    let (_, field, msg) = error_of(
        &GOOD.replace("material = \"a\"", "material = \"a\"\nstress = [1.0, 0.0]"),
        &[],
    );
    assert_eq!(field.as_deref(), Some("geometry.0.stress"));
    assert!(msg.contains("no shear modulus"), "{msg}");
    let (_, field, msg) = error_of(&format!("{GOOD}[elasticity]\ndt_e = 0.1\n"), &[]);
    assert_eq!(field.as_deref(), Some("elasticity"));
    assert!(msg.contains("viscous scene"), "{msg}");
    let elastic = GOOD.replace("viscosity = 1.0", "viscosity = 1.0\nmu = 1.0");
    let (_, field, _) = error_of(&format!("{elastic}[elasticity]\nscheme = \"euler\"\n"), &[]);
    assert_eq!(field.as_deref(), Some("elasticity.scheme"));
    // dt_e beyond 0.2 α is allowed, with a warning.
    let s = Scene::from_text(
        Path::new("w.toml"),
        &format!("{elastic}[elasticity]\ndt_e = 0.5\n"),
        &[],
    )
    .unwrap();
    assert!(s.warnings.iter().any(|w| w.contains("0.2")), "{:?}", s.warnings);
    // A dt_e longer than the run (here the default 0.1 α = 0.1 s against a
    // 0.05 s run) makes the run one elastic interval: warned.
    let short = elastic.replace("end = 1.0", "end = 0.05");
    let s = Scene::from_text(Path::new("w.toml"), &short, &[]).unwrap();
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("default dt_e") && w.contains("longer than the whole run")),
        "{:?}",
        s.warnings
    );
    let s = Scene::from_text(Path::new("w.toml"), &elastic, &[]).unwrap();
    assert!(
        !s.warnings.iter().any(|w| w.contains("longer than the whole run")),
        "{:?}",
        s.warnings
    );
}

#[test]
fn free_surface_and_topography_misuse_is_refused() {
    let text = GOOD.replace("bottom = \"free_slip\"", "bottom = \"free_surface\"");
    let (_, field, msg) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("boundary.bottom"));
    assert!(msg.contains("top"), "{msg}");
    let text = GOOD.replace("top = \"free_slip\"", "top = \"open_hydrostatic\"");
    let (_, field, _) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("boundary.top"));
    let text = GOOD.replace(
        "bottom = \"free_slip\"",
        "bottom = { type = \"open_hydrostatic\", column_x = 3.0 }",
    );
    let (_, field, msg) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("boundary.bottom.column_x"));
    assert!(msg.contains("in the box"), "{msg}");
    let probe = "[[probes]]\nname = \"h\"\nquantity = \"topography\"\nsurface_x = 0.5\n";
    let (_, field, msg) = error_of(&format!("{GOOD}{probe}"), &[]);
    assert_eq!(field.as_deref(), Some("probes.0.quantity"));
    assert!(msg.contains("free_surface"), "{msg}");
    let surface = GOOD.replace("top = \"free_slip\"", "top = \"free_surface\"");
    let probe = "[[probes]]\nname = \"h\"\nquantity = \"topography_max\"\nsurface_x = 0.5\n";
    let (_, _, msg) = error_of(&format!("{surface}{probe}"), &[]);
    assert!(msg.contains("surface_range"), "{msg}");
    let (_, field, _) = error_of(&surface, &["time.stabilization=2.0"]);
    assert_eq!(field.as_deref(), Some("time.stabilization"));
}

#[test]
fn extra_array_elements_are_refused_not_dropped() {
    // An override, named as such.
    let (line, field, msg) = error_of(GOOD, &["mesh.x=[0.0,1.0,2.0]"]);
    assert_eq!(field.as_deref(), Some("mesh.x"), "{msg}");
    assert_eq!(line, Some(4));
    assert!(msg.contains("length 3") && msg.contains("2 numbers"), "{msg}");
    assert!(msg.contains("--set"), "{msg}");
    let (_, field, msg) = error_of(GOOD, &["physics.gravity=[0,-1,7]"]);
    assert_eq!(field.as_deref(), Some("physics.gravity"), "{msg}");
    // In the file: a pair, an optional pair, a polygon vertex, a matrix row.
    let text = GOOD.replace("z = [0.0, 1.0]", "z = [0.0, 1.0, 5.0]");
    let (line, field, _) = error_of(&text, &[]);
    assert_eq!((line, field.as_deref()), (Some(5), Some("mesh.z")));
    let probe = "[[probes]]\nname = \"v\"\nquantity = \"vx\"\npoint = [0.5, 0.5, 0.5]\n";
    let (_, field, _) = error_of(&format!("{GOOD}{probe}"), &[]);
    assert_eq!(field.as_deref(), Some("probes.0.point"));
    let polygon =
        "[[geometry]]\nshape = \"polygon\"\nmaterial = \"a\"\nvertices = [[0.1, 0.1], [0.9, 0.1, 3.0], [0.5, 0.9]]\n";
    let text = format!("{GOOD}{polygon}");
    let (line, field, msg) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("geometry.1.vertices"), "{msg}");
    assert_eq!(line, Some(line_of(&text, "vertices =")), "{msg}");
    assert!(msg.contains("vertex 2 has 3"), "{msg}");
    let text = GOOD.replace("material = \"a\"", "material = \"a\"\nstress = [1.0, 0.0, 0.0]");
    let (line, field, _) = error_of(&text, &[]);
    assert_eq!(
        (line, field.as_deref()),
        (Some(line_of(&text, "stress =")), Some("geometry.0.stress"))
    );
    let flow = "{ type = \"flow\", gradient = [[1.0, 0.0], [0.0, -1.0], [0.0, 0.0]] }";
    let (_, field, msg) = error_of(&GOOD.replace("top = \"free_slip\"", &format!("top = {flow}")), &[]);
    assert_eq!(field.as_deref(), Some("boundary.top.gradient"), "{msg}");
    assert!(msg.contains("3 rows"), "{msg}");
    // Too short was refused before and still is.
    let (_, field, _) = error_of(GOOD, &["mesh.x=[1.0]"]);
    assert_eq!(field.as_deref(), Some("mesh.x"));
}

#[test]
fn region_probe_outside_the_box_or_holding_no_particle_is_refused() {
    let region = |x: &str, z: &str| {
        format!("{GOOD}[[probes]]\nname = \"r\"\nquantity = \"vx\"\nregion = {{ x = {x}, z = {z} }}\n")
    };
    let (line, field, msg) = error_of(&region("[2.0, 3.0]", "[0.0, 1.0]"), &[]);
    assert_eq!(field.as_deref(), Some("probes.0.region"), "{msg}");
    assert!(line.is_some());
    assert!(msg.contains("outside the box"), "{msg}");
    // 8 × 8 elements of 16 particles: a spacing of 1/32; this is 1e-4 wide.
    let (_, field, msg) = error_of(&region("[0.5, 0.5001]", "[0.5, 0.5001]"), &[]);
    assert_eq!(field.as_deref(), Some("probes.0.region"), "{msg}");
    assert!(msg.contains("no particle") && msg.contains("per_cell"), "{msg}");
    // One that holds particles loads.
    Scene::from_text(Path::new("r.toml"), &region("[0.25, 0.75]", "[0.25, 0.75]"), &[]).unwrap();
}

#[test]
fn analytic_solution_without_yield_is_marked_on_a_yielding_scene() {
    let path = crate::common::scene_path("maxwell-shear.toml");
    let plain = Scene::load(&path, &[]).unwrap();
    assert!(
        plain.warnings.iter().all(|w| !w.contains("yield")),
        "{:?}",
        plain.warnings
    );
    let s = Scene::load(&path, &["materials.layer.yield={ cohesion = 1.0 }".into()]).unwrap();
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("maxwell_shear") && w.contains("no yield") && w.contains("`layer`")),
        "{:?}",
        s.warnings
    );
}

#[test]
fn scene_files_are_read_up_to_a_size_limit() {
    // An endless device: refused after the limit instead of filling memory.
    match Scene::load(Path::new("/dev/zero"), &[]) {
        Err(Error::Scene { location, message }) => {
            assert_eq!(location.file, Path::new("/dev/zero"));
            assert!(message.contains("larger than 16 MiB"), "{message}");
        }
        Err(e) => panic!("not a scene error: {e}"),
        Ok(_) => panic!("/dev/zero loaded"),
    }
    // Not UTF-8: the line where it stops being text.
    let path = std::env::temp_dir().join(format!("vepic-latin1-{}.toml", std::process::id()));
    std::fs::write(&path, b"title = \"t\"\nunits = \"caf\xe9\"\n").unwrap();
    match Scene::load(&path, &[]) {
        Err(Error::Scene { location, message }) => {
            assert_eq!(location.line, Some(2), "{message}");
            assert!(message.contains("UTF-8"), "{message}");
        }
        other => panic!("{:?}", other.err().map(|e| e.to_string())),
    }
    std::fs::remove_file(&path).ok();
}

/// `[view] colour` names a colour field the scene has: an unknown name, or a
/// plastic field in a scene without yield, is refused at its line.
#[test]
fn bad_opening_colour_is_refused() {
    let text = format!("{GOOD}[view]\ncolour = \"stress\"\n");
    let (line, field, msg) = error_of(&text, &[]);
    assert_eq!(line, Some(line_of(&text, "colour = ")), "{msg}");
    assert_eq!(field.as_deref(), Some("view.colour"), "{msg}");
    assert!(
        msg.contains("unknown colour field `stress`") && msg.contains("material"),
        "{msg}"
    );
    let text = format!("{GOOD}[view]\ncolour = \"plastic_strain\"\n");
    let (line, field, msg) = error_of(&text, &[]);
    assert_eq!(line, Some(line_of(&text, "colour = ")), "{msg}");
    assert_eq!(field.as_deref(), Some("view.colour"), "{msg}");
    assert!(msg.contains("yield law"), "{msg}");
    let ok = Scene::from_text(
        Path::new("good.toml"),
        &format!("{GOOD}[view]\ncolour = \"material\"\n"),
        &[],
    )
    .unwrap();
    assert_eq!(ok.opening_colour, Some(vepic::colour::ColourField::Material));
}

/// A scene with temperature: GOOD plus a `[temperature]` table.
fn thermal_scene() -> String {
    GOOD.replace("[time]", "[physics]\ngravity = [0.0, -1.0]\n[time]")
        + "[temperature]\ninitial = \"1 - z\"\nrayleigh = 1e4\nbottom = 1.0\ntop = 0.0\n"
}

#[test]
fn the_good_thermal_scene_loads() {
    Scene::from_text(Path::new("good.toml"), &thermal_scene(), &[]).unwrap();
}

#[test]
fn bad_temperature_input_is_refused_at_its_line() {
    let good = thermal_scene();
    // (replace, with, field, line needle, message needle)
    let cases = [
        (
            "initial = \"1 - z\"",
            "initial = \"(1 - z\"",
            "temperature.initial",
            "initial =",
            "does not parse",
        ),
        (
            "initial = \"1 - z\"",
            "initial = \"sqrt(z - 0.5)\"",
            "temperature.initial",
            "initial =",
            "finite everywhere",
        ),
        (
            "initial = \"1 - z\"",
            "initial = \"1 - y\"",
            "temperature.initial",
            "initial =",
            "`y`",
        ),
        (
            "rayleigh = 1e4",
            "rayleigh = 1e4\ndiffusivity = -1.0",
            "temperature.diffusivity",
            "diffusivity =",
            "zero or positive",
        ),
        (
            "rayleigh = 1e4",
            "rayleigh = 1e4\nexpansivity = 1e-5",
            "temperature.rayleigh",
            "rayleigh =",
            "not both",
        ),
        (
            "rayleigh = 1e4",
            "rayleigh = 1e4\ndiffusion_number = 0.9",
            "temperature.diffusion_number",
            "diffusion_number",
            "(0, 0.5]",
        ),
        (
            "viscosity = 1.0",
            "viscosity = 1.0\nviscosity_law = { law = \"frank_kamenetskii\", gamma_t = -800.0 }",
            "materials.a.viscosity_law",
            "viscosity_law",
            "overflows",
        ),
        (
            "viscosity = 1.0",
            "viscosity = 1.0\nviscosity_law = { law = \"frank_kamenetskii\", gamma_t = 40.0 }",
            "materials.a.viscosity_law",
            "viscosity_law",
            "contrast",
        ),
    ];
    for (from, to, field, line, needle) in cases {
        let text = good.replace(from, to);
        let (l, f, msg) = error_of(&text, &[]);
        assert_eq!(f.as_deref(), Some(field), "{to}: {msg}");
        assert_eq!(l, Some(line_of(&text, line)), "{to}: {msg}");
        assert!(msg.contains(needle), "{to}: {msg}");
    }
}

#[test]
fn temperature_features_without_a_temperature_field_are_refused() {
    // A viscosity law in temperature, a temperature probe, a Nusselt number.
    let law = GOOD.replace(
        "viscosity = 1.0",
        "viscosity = 1.0\nviscosity_law = { law = \"arrhenius\", activation = 10.0 }",
    );
    let (_, field, msg) = error_of(&law, &[]);
    assert_eq!(field.as_deref(), Some("materials.a.viscosity_law"), "{msg}");
    assert!(msg.contains("[temperature]"), "{msg}");
    let probe = GOOD.to_string() + "[[probes]]\nname = \"t\"\nquantity = \"temperature\"\npoint = [0.5, 0.5]\n";
    let (_, field, msg) = error_of(&probe, &[]);
    assert_eq!(field.as_deref(), Some("probes.0.quantity"), "{msg}");
    assert!(msg.contains("[temperature]"), "{msg}");
    // A Nusselt number needs fixed, different top and bottom temperatures.
    let insulated =
        thermal_scene().replace("bottom = 1.0\n", "") + "[[probes]]\nname = \"nu\"\nquantity = \"nusselt_top\"\n";
    let (_, field, msg) = error_of(&insulated, &[]);
    assert_eq!(field.as_deref(), Some("probes.0.quantity"), "{msg}");
    assert!(msg.contains("fixed, different"), "{msg}");
    // A steady-state stop on a probe the scene does not have.
    let steady = thermal_scene().replace(
        "dt_max = 0.1",
        "dt_max = 0.1\nsteady = { probes = [\"nu\"], rate = 1e-3 }",
    );
    let (_, field, msg) = error_of(&steady, &[]);
    assert_eq!(field.as_deref(), Some("time.steady.probes"), "{msg}");
    assert!(msg.contains("`nu`"), "{msg}");
    // A change per step (`tolerance`) is refused with the way to `rate`;
    // no rate at all is refused too.
    // (error_of checks that the error names the file; the line is the
    // `steady` table's.)
    let per_step = steady.replace("rate = 1e-3", "tolerance = 1e-5");
    let (line, field, msg) = error_of(&per_step, &[]);
    assert_eq!(field.as_deref(), Some("time.steady.tolerance"), "{msg}");
    assert_eq!(line, Some(line_of(&per_step, "tolerance = 1e-5")), "{msg}");
    assert!(
        msg.contains("per unit of model time") && msg.contains("1e-5/dt"),
        "{msg}"
    );
    let (_, field, msg) = error_of(&steady.replace(", rate = 1e-3", ""), &[]);
    assert_eq!(field.as_deref(), Some("time.steady"), "{msg}");
    assert!(msg.contains("give `rate`"), "{msg}");
    // The Nusselt agreement needs both Nusselt probes.
    let one_side = thermal_scene().replace(
        "dt_max = 0.1",
        "dt_max = 0.1\nsteady = { probes = [\"nu\"], rate = 1e-3, nusselt_agreement = 1e-6 }",
    ) + "[[probes]]\nname = \"nu\"\nquantity = \"nusselt_top\"\n";
    let (_, field, msg) = error_of(&one_side, &[]);
    assert_eq!(field.as_deref(), Some("time.steady.nusselt_agreement"), "{msg}");
    assert!(msg.contains("nusselt_bottom"), "{msg}");
}

#[test]
fn bad_initial_topography_is_refused_at_its_line() {
    let text = GOOD.replace(
        "top = \"free_slip\"",
        "top = { type = \"free_surface\", topography = \"0.01*sqrt(x - 0.5)\" }",
    );
    let (line, field, msg) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("boundary.top.topography"), "{msg}");
    assert_eq!(line, Some(line_of(&text, "topography =")), "{msg}");
    assert!(msg.contains("finite along the whole top"), "{msg}");
}

#[test]
fn bad_profiles_are_refused_at_their_field() {
    let base = GOOD.to_string();
    let cases = [
        (
            "[[profiles]]\nname = \"w\"\nquantity = \"topography\"\nsurface = true\n",
            "profiles.0.quantity",
            "free-surface",
        ),
        (
            "[[profiles]]\nname = \"v\"\nquantity = \"vx\"\nline = { from = [0.0, 0.0], to = [2.0, 0.0] }\n",
            "profiles.0.line",
            "inside the box",
        ),
        (
            "[[profiles]]\nname = \"v\"\nquantity = \"vrms\"\nsurface = true\n",
            "profiles.0.quantity",
            "not a profile",
        ),
        (
            "[[profiles]]\nname = \"v\"\nquantity = \"vx\"\n",
            "profiles.0",
            "give one of",
        ),
    ];
    for (extra, field, needle) in cases {
        let text = base.clone() + extra;
        let (_, f, msg) = error_of(&text, &[]);
        assert_eq!(f.as_deref(), Some(field), "{extra}: {msg}");
        assert!(msg.contains(needle), "{extra}: {msg}");
    }
}

/// A misuse case: (scene, replace, with, field, line needle (None: no
/// line), message needle).
type Misuse<'a> = (&'a str, &'a str, &'a str, &'a str, Option<&'a str>, &'a str);

/// The two analytic profiles' solutions, misused: each refusal
/// names the line and field that breaks the solution's assumptions.
#[test]
fn layered_buildup_and_conduction_are_refused_where_they_do_not_fit() {
    let cooling = include_str!("../../../scenes/half-space-cooling.toml");
    let layered = include_str!("../../../scenes/layered-buildup.toml");
    // With gravity, so that a Rayleigh number is otherwise valid.
    let heavy = cooling.replace("[temperature]", "[physics]\ngravity = [0.0, -1.0]\n\n[temperature]");
    let cases: [Misuse; 11] = [
        (
            &heavy,
            "expansivity = 0.0",
            "rayleigh = 1e3",
            "temperature.rayleigh",
            Some("rayleigh ="),
            "at rest",
        ),
        (
            cooling,
            "top = 0.0\n",
            "",
            "temperature.top",
            None,
            "fixed surface temperature",
        ),
        (
            cooling,
            "bottom = 1.0\n",
            "bottom = 1.0\nleft = 0.5\n",
            "temperature.left",
            Some("left = 0.5"),
            "one-dimensional",
        ),
        (
            cooling,
            "initial = \"1\"",
            "initial = \"1 - 0.1*x\"",
            "temperature.initial",
            Some("initial ="),
            "uniform in x",
        ),
        (
            cooling,
            "diffusivity = 1.0",
            "diffusivity = 0.0",
            "temperature.diffusivity",
            Some("diffusivity ="),
            "positive diffusivity",
        ),
        (
            cooling,
            "top = \"free_slip\"",
            "top = { type = \"velocity\", vx = 0.1, vz = 0.0 }",
            "boundary.top",
            Some("type = \"velocity\""),
            "at rest",
        ),
        (
            layered,
            "shape = \"layer\"\nmaterial = \"upper\"\nz = [0.0, 0.5]",
            "shape = \"circle\"\nmaterial = \"upper\"\ncentre = [0.0, 0.0]\nradius = 0.2",
            "geometry.1.shape",
            Some("shape = \"circle\""),
            "horizontal layers",
        ),
        (
            layered,
            "z = [0.0, 0.5]",
            "z = [0.0, 0.5]\nstress = [0.01, 0.0]",
            "geometry.1.stress",
            Some("stress = [0.01"),
            "from rest",
        ),
        (
            layered,
            "top = { type = \"flow\", gradient = [[-0.01, 0.0], [0.0, 0.01]] }",
            "top = { type = \"flow\", gradient = [[-0.02, 0.0], [0.0, 0.02]] }",
            "analytic",
            Some("[analytic]"),
            "same pure-shear flow",
        ),
        (
            layered,
            "point = [0.0625, -0.25]",
            "region = { x = [-0.2, 0.2], z = [-0.4, -0.1] }",
            "probes.0",
            Some("[[probes]]"),
            "point or tracer",
        ),
        (
            layered,
            "name = \"tau_xx\"\nquantity = \"tau_xx\"",
            "name = \"tau_xx\"\nquantity = \"tau_xz\"",
            "profiles.0.quantity",
            Some("quantity = \"tau_xz\""),
            "does not give",
        ),
    ];
    for (scene, from, to, field, line, needle) in cases {
        assert!(scene.contains(from), "{from}");
        let text = scene.replacen(from, to, 1);
        let (l, f, msg) = error_of(&text, &[]);
        assert_eq!(f.as_deref(), Some(field), "{to}: {msg}");
        if let Some(line) = line {
            assert_eq!(l, Some(line_of(&text, line)), "{to}: {msg}");
        }
        assert!(msg.contains(needle), "{to}: {msg}");
    }
    // Conduction without a temperature field.
    let text = format!("{GOOD}[analytic]\nkind = \"conduction\"\n");
    let (_, field, msg) = error_of(&text, &[]);
    assert_eq!(field.as_deref(), Some("analytic"), "{msg}");
    assert!(msg.contains("[temperature]"), "{msg}");
}
