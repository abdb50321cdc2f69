//! `vepic check` refuses the finite values that `vepic run` cannot step
//! (an energy equation or a buoyancy that overflows, a diffusion step that
//! stalls), naming the field and its line; messages stay readable for
//! long formulas and tiny numbers; `stability` ends quietly on a closed pipe.

use std::process::{Command, Output};

use crate::common::scene_path;

fn vepic() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vepic"))
}

fn check(scene: &str, set: &[&str]) -> Output {
    let mut c = vepic();
    c.arg("check").arg(scene_path(scene));
    for s in set {
        c.args(["--set", s]);
    }
    c.output().unwrap()
}

/// Exit status 2 naming the file, a line and the field; returns the message.
fn refused_at(out: Output, field: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{field}: {err}");
    assert!(!err.contains("panicked"), "{field}: {err}");
    assert!(
        err.contains("blankenbach-1a.toml:") && err.contains(&format!("(field `{field}`)")),
        "{field}: {err}"
    );
    err
}

/// The values each of which passed `check` and failed the first step of
/// `run` (status 1: a non-finite temperature, a non-finite velocity, or
/// no time step), now refused by `check` naming the field at its line.
/// So is κ = 1e100, whose diffusion step (6.1e-105) would need 1.6e104
/// steps to reach time.end = 1, beyond 2⁵³. Their ordinary neighbours
/// still pass: κ = 1e3 (1.6e7 steps), H = 1e100, a bottom at 1e40 (Ra
/// 1e4: buoyancy 1e44, advection rate U ΔT/h 6.4e85), d = 1e-6 (4.1e9
/// steps); a bottom at 1e100 is refused (advection rate 6.4e205).
#[test]
fn check_refuses_what_the_first_step_cannot_do() {
    for (set, field) in [
        ("temperature.diffusivity=1e308", "temperature.diffusivity"),
        ("temperature.diffusivity=1e100", "temperature.diffusivity"),
        ("temperature.heating=1e308", "temperature.heating"),
        ("temperature.bottom=1e308", "temperature.bottom"),
        ("temperature.bottom=1e100", "temperature.rayleigh"),
        ("temperature.reference=1e308", "temperature.reference"),
        ("temperature.diffusion_number=1e-308", "temperature.diffusion_number"),
        ("temperature.diffusion_number=5e-324", "temperature.diffusion_number"),
        ("temperature.rayleigh=1e300", "temperature.rayleigh"),
        ("temperature.initial=\"1e200 * x\"", "temperature.initial"),
    ] {
        let err = refused_at(check("blankenbach-1a.toml", &[set]), field);
        assert!(!err.contains("dt_max"), "{set}: {err}");
    }
    for set in [
        "temperature.diffusivity=1e3",
        "temperature.heating=1e100",
        "temperature.bottom=1e40",
        "temperature.diffusion_number=1e-6",
    ] {
        let out = check("blankenbach-1a.toml", &[set]);
        assert!(out.status.success(), "{set}: {}", String::from_utf8_lossy(&out.stderr));
    }
    // Every shipped scene is inside these limits.
    for entry in std::fs::read_dir(scene_path("")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let out = vepic().arg("check").arg(&path).output().unwrap();
            assert!(out.status.success(), "{}", path.display());
        }
    }
}

/// A positive quantity outside [1e-150, 1e150] (a viscosity of f64::MAX,
/// a shear modulus of the smallest subnormal, a box to 1e308, a gravity
/// of 1e308), which
/// `check` accepted and whose first step failed (the velocity system "not
/// positive definite"), is refused by its field at its line.
#[test]
fn check_refuses_positive_quantities_beyond_a_product_of_two() {
    let file = |scene: &str, set: &str, field: &str| {
        let out = check(scene, &[set]);
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "{set}: {err}");
        assert!(
            err.contains(&format!("{scene}:")) && err.contains(&format!("(field `{field}`)")),
            "{set}: {err}"
        );
    };
    file(
        "compression-viscous.toml",
        "materials.sample.viscosity=1.7976931348623157e308",
        "materials.sample.viscosity",
    );
    file(
        "stress-buildup.toml",
        "materials.body.shear_modulus=5e-324",
        "materials.body.shear_modulus",
    );
    file("rayleigh-taylor.toml", "mesh.x=[0.0, 1e308]", "mesh.x");
    file(
        "subduction-initiation.toml",
        "physics.gravity=[1e308, -1.0]",
        "physics.gravity",
    );
    let out = check("compression-viscous.toml", &["materials.sample.viscosity=1e25"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A 100 000-character formula is cut in the message (to its first 80
/// characters and its length), and a temperature of −1.2e-18 (the cosine
/// term of Blankenbach's initial field at a corner, the lowest of the
/// scene's temperatures) is written in exponent form, not with eighteen
/// zeros after the point.
#[test]
fn messages_cut_long_formulas_and_write_small_numbers_short() {
    let long = format!("1e200 * x{}", " + 0 * z".repeat(12_500));
    assert!(long.len() >= 100_000);
    let set = format!("temperature.initial=\"{long}\"");
    let err = refused_at(check("blankenbach-1a.toml", &[&set]), "temperature.initial");
    assert!(err.len() < 1_000, "{} characters: {}", err.len(), &err[..300]);
    assert!(err.contains(&format!("({} characters)", long.len())), "{err}");

    let err = refused_at(
        check("blankenbach-1a.toml", &["temperature.bottom=1e100"]),
        "temperature.rayleigh",
    );
    assert!(err.contains("-1.2246467991473532e-18 to 1e100"), "{err}");
    assert!(!err.contains("0.000000000"), "{err}");
}

/// `vepic stability --quick` with its standard output and error closed
/// before it writes ends with status 0 and without a panic; its files are
/// written.
#[test]
fn stability_ends_quietly_on_a_closed_pipe() {
    let dir = std::env::temp_dir().join(format!("vepic-limits-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (out_reader, out_writer) = std::io::pipe().unwrap();
    drop(out_reader);
    let (err_reader, err_writer) = std::io::pipe().unwrap();
    drop(err_reader);
    let status = vepic()
        .args(["stability", "--quick", "--out"])
        .arg(&dir)
        .stdout(out_writer)
        .stderr(err_writer)
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(0));
    assert!(dir.join("stability.md").exists());
}
