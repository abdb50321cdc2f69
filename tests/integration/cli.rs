//! The `vepic` binary: exit codes, CSV columns, messages.

use std::process::Command;

use crate::common::{CLOSING_BOX, scene_path};

fn vepic() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vepic"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("vepic-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn run_writes_csv_with_probe_and_analytic_columns() {
    let csv = tmp("compression.csv");
    let out = vepic()
        .arg("run")
        .arg(scene_path("compression-viscous.toml"))
        .args(["--steps", "5", "--set", "mesh.nx=16", "--set", "mesh.nz=16", "--csv"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "step",
        "time",
        "dt",
        "wall_s",
        "vx_I",
        "vx_I_analytic",
        "p_sample",
        "p_sample_analytic",
    ] {
        assert!(header.contains(&col), "missing column {col}: {header:?}");
    }
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 5);
    let k = header.iter().position(|&c| c == "dt").unwrap();
    assert!(rows.iter().all(|r| (r[k] - 1e-3).abs() < 1e-15));
}

#[test]
fn until_stops_at_the_given_time() {
    let csv = tmp("until.csv");
    let out = vepic()
        .arg("run")
        .arg(scene_path("compression-viscous.toml"))
        .args([
            "--until",
            "0.0035",
            "--set",
            "mesh.nx=8",
            "--set",
            "mesh.nz=8",
            "-q",
            "--csv",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Steps of 1e-3 then a last one of 5e-4 that lands on 0.0035.
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 1 + 4);
}

#[test]
fn bad_input_exits_2_naming_file_line_and_field() {
    let bad = tmp("bad.toml");
    let text = std::fs::read_to_string(scene_path("compression-viscous.toml"))
        .unwrap()
        .replace("viscosity = 1e6", "viscosity = -1e6");
    std::fs::write(&bad, &text).unwrap();
    let out = vepic().arg("run").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    let line = text.lines().position(|l| l.contains("-1e6")).unwrap() + 1;
    assert!(err.contains(&format!("bad.toml:{line}")), "{err}");
    assert!(err.contains("materials.sample.viscosity"), "{err}");
    // A missing file is bad input too.
    let out = vepic().args(["check", "/nonexistent/scene.toml"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn failed_run_exits_1_naming_step_and_keeps_the_csv() {
    // The top wall (V = 1) reaches the base at t = 1: with dt = 0.3 the
    // fourth step would close the box, and that step fails.
    let csv = tmp("closed.csv");
    let out = vepic()
        .arg("run")
        .arg(scene_path("compression-viscous.toml"))
        .args(CLOSING_BOX)
        .args(["-q", "--csv"])
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("step 4") && err.contains("advection"), "{err}");
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
    assert_eq!(rows, 3, "the steps before the failure are on disk");
    // With the Courant step the wall approaches the base ever more slowly;
    // the run stops once the elements degenerate instead of running forever.
    let out = vepic()
        .arg("run")
        .arg(scene_path("compression-viscous.toml"))
        .args([
            "--until",
            "2.0",
            "--set",
            "mesh.nx=4",
            "--set",
            "mesh.nz=4",
            "--set",
            "time.dt_max=0.3",
            "-q",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("aspect ratio"));
}

#[test]
fn check_prints_what_is_modelled() {
    let out = vepic()
        .arg("check")
        .arg(scene_path("compression-compressible.toml"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("bulk viscosity") && s.contains("no nonlinear loop"), "{s}");
}

/// Every shipped scene loads and takes a step.
#[test]
fn every_scene_in_scenes_checks_and_steps() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let out = vepic().arg("check").arg(&path).output().unwrap();
        assert!(
            out.status.success(),
            "{}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        let scene = vepic::scene::Scene::load(&path, &[]).unwrap();
        let mut model = vepic::Model::new(scene.spec).unwrap();
        model.step().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        n += 1;
    }
    assert!(n >= 3);
}
