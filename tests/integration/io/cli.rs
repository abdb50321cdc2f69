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
    // Five steps, each row at its step's start (a viscous scene), and the
    // end time's row (the last step's number, dt 0).
    assert_eq!(rows.len(), 5 + 1);
    let k = header.iter().position(|&c| c == "dt").unwrap();
    assert!(rows[..5].iter().all(|r| (r[k] - 1e-3).abs() < 1e-15));
    let t = header.iter().position(|&c| c == "time").unwrap();
    assert_eq!((rows[5][0], rows[5][k]), (5.0, 0.0));
    assert!((rows[5][t] - 5e-3).abs() < 1e-15, "end time {}", rows[5][t]);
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
    // Steps of 1e-3 then a last one of 5e-4 that lands on 0.0035, and the
    // end time's row.
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 1 + 4 + 1);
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

/// The compression scene with one more probe: a tracer just inside the
/// open right side, which the outflow carries out of the box in a few steps.
fn scene_with_leaving_tracer() -> std::path::PathBuf {
    let path = tmp("leaving.toml");
    let text = std::fs::read_to_string(scene_path("compression-viscous.toml")).unwrap();
    let probe = "\n[[probes]]\nname = \"vx_edge\"\nquantity = \"vx\"\ntracer = [0.9995, 0.5]\nanalytic = true\n";
    std::fs::write(&path, format!("{text}{probe}")).unwrap();
    path
}

#[test]
fn a_tracer_leaving_the_box_is_reported_and_not_skipped() {
    let csv = tmp("leaving.csv");
    let out = vepic()
        .arg("run")
        .arg(scene_with_leaving_tracer())
        .args(["--steps", "10", "--set", "mesh.nx=8", "--set", "mesh.nz=8", "--csv"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    let warnings: Vec<&str> = err.lines().filter(|l| l.contains("probe `vx_edge`")).collect();
    assert_eq!(warnings.len(), 1, "one warning, when it starts: {err}");
    assert!(warnings[0].contains("left the box"), "{err}");
    // The CSV says NaN from that step on; the summary says so too instead
    // of a maximum that skipped the NaN steps.
    let text = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let k = header.iter().position(|&c| c == "vx_edge").unwrap();
    let first_nan = text
        .lines()
        .skip(1)
        .position(|l| l.split(',').nth(k) == Some("NaN"))
        .expect("the tracer left within 10 steps")
        + 1;
    assert!(warnings[0].contains(&format!("step {first_nan} ")), "{err}");
    let summary = String::from_utf8_lossy(&out.stdout);
    let line = summary.lines().find(|l| l.contains("vx_edge")).unwrap();
    assert!(
        line.contains(&format!("NaN from step {first_nan} on")) && line.contains("could be read"),
        "{line}"
    );
}

#[test]
fn an_overflowing_speed_is_not_a_zero_velocity() {
    // |v| = 2e154: vx² overflows (above 1.3e154), the speed does not.
    let csv = tmp("fast.csv");
    let out = vepic()
        .arg("run")
        .arg(scene_path("maxwell-shear.toml"))
        .args([
            "--steps",
            "1",
            "-q",
            "--set",
            "boundary.top={ type = \"velocity\", vx = 2e154, vz = 0.0, until = 1.0 }",
            "--csv",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("velocity is zero"), "{err}");
    assert!(out.status.success(), "{err}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let k = header.iter().position(|&c| c == "max_speed").unwrap();
    let speed: f64 = text.lines().nth(1).unwrap().split(',').nth(k).unwrap().parse().unwrap();
    assert!((speed / 2e154 - 1.0).abs() < 1e-9, "{speed}");
}

#[test]
fn csv_onto_the_scene_file_is_refused_and_the_scene_kept() {
    let scene = tmp("own.toml");
    let text = std::fs::read_to_string(scene_path("compression-viscous.toml")).unwrap();
    std::fs::write(&scene, &text).unwrap();
    // The same file by other names too: another path, a hard link.
    let alias = tmp("./own.toml");
    let link = tmp("own-link.toml");
    std::fs::remove_file(&link).ok();
    std::fs::hard_link(&scene, &link).unwrap();
    for csv in [&scene, &alias, &link] {
        let out = vepic()
            .arg("run")
            .arg(&scene)
            .args(["--steps", "1", "-q", "--csv"])
            .arg(csv)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--csv") && err.contains("scene file"), "{err}");
        assert_eq!(std::fs::read_to_string(&scene).unwrap(), text);
    }
}

#[test]
fn os_errors_are_printed_once_and_write_failures_say_write() {
    let out = vepic().args(["check", "/nonexistent/scene.toml"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert!(err.contains("cannot read /nonexistent/scene.toml"), "{err}");
    // /dev/full opens and refuses every write.
    let out = vepic()
        .arg("run")
        .arg(scene_path("compression-viscous.toml"))
        .args([
            "--steps",
            "1",
            "-q",
            "--set",
            "mesh.nx=4",
            "--set",
            "mesh.nz=4",
            "--csv",
            "/dev/full",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cannot write /dev/full") && !err.contains("cannot read"),
        "{err}"
    );
    assert_eq!(err.matches("No space left on device").count(), 1, "{err}");
    // A CSV in a missing folder: it cannot be created (bad input).
    let out = vepic()
        .arg("run")
        .arg(scene_path("compression-viscous.toml"))
        .args(["--steps", "1", "-q", "--csv"])
        .arg(tmp("no-such-folder").join("x.csv"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot create"));
}

#[test]
fn check_refuses_an_endless_file() {
    let out = vepic().args(["check", "/dev/zero"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("larger than 16 MiB"));
}

#[test]
fn a_yield_law_marks_the_analytic_solution() {
    let yield_law = "materials.layer.yield={ cohesion = 1.0 }";
    let out = vepic()
        .arg("check")
        .arg(scene_path("maxwell-shear.toml"))
        .args(["--set", yield_law])
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("warning: the maxwell_shear solution has no yield"), "{s}");
    // The run's summary gives the error before the first yield apart.
    let out = vepic()
        .arg("run")
        .arg(scene_path("maxwell-shear.toml"))
        .args(["--set", yield_law])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = String::from_utf8_lossy(&out.stdout);
    let line = s.lines().find(|l| l.contains("tau_xz =")).unwrap();
    assert!(
        line.contains("no yield") && line.contains("before the first yield at step"),
        "{line}"
    );
}

/// Without a display the window's binary runs the default scene headless
/// instead of failing to open a window.
#[cfg(feature = "gui")]
#[test]
fn no_display_runs_the_default_scene_headless() {
    use std::io::BufRead;
    let mut child = vepic()
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let second = lines.next().unwrap().unwrap();
    child.kill().ok();
    child.wait().ok();
    assert!(first.contains("no display"), "{first}");
    assert!(second.contains("running the default scene"), "{second}");
}

/// `--profiles FILE` writes every profile of every step in long form.
#[test]
fn profiles_are_written_in_long_form() {
    let out = tmp("profiles.csv");
    let status = vepic()
        .args([
            "run",
            "scenes/plate-flexure.toml",
            "--set",
            "mesh.nx=40",
            "--set",
            "mesh.nz=7",
            "--steps",
            "3",
            "-q",
            "--profiles",
        ])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .status()
        .expect("vepic");
    assert!(status.success());
    let text = std::fs::read_to_string(&out).expect("profiles");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("step,time,profile,s,x,z,value,analytic"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 41 top nodes a step, 3 steps; every row has the analytic curve.
    assert_eq!(rows.len(), 3 * 41);
    assert!(rows.iter().all(|r| r[2] == "w" && !r[7].is_empty()));
    assert_eq!(rows.last().expect("rows")[0], "3");
}

/// A closed standard output ends the command quietly with status 0 (as
/// `grep … | head -1` does); a full one is status 1 with a message; a
/// full standard error does not turn an error's status into a panic's.
#[test]
fn closed_or_full_stdout_and_stderr_do_not_panic() {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = vepic()
        .arg("check")
        .arg(scene_path("rotation.toml"))
        .stdout(writer)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.is_empty(), "{err}");

    let full = || std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    let out = vepic()
        .arg("check")
        .arg(scene_path("rotation.toml"))
        .stdout(full())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cannot write to the standard output") && !err.contains("panicked"),
        "{err}"
    );

    let out = vepic()
        .args(["check", "/nonexistent/scene.toml"])
        .stderr(full())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    // The summary of a run to a closed pipe, its warnings to a full stderr.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = vepic()
        .arg("run")
        .arg(scene_path("compression-viscous.toml"))
        .args(["--steps", "2", "--set", "mesh.nx=4", "--set", "mesh.nz=4"])
        .stdout(writer)
        .stderr(full())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
}

/// Runs `vepic` with a file-size limit of `bytes` (so that writes beyond
/// it fail as on a full disk: SIGXFSZ ignored, a short write, then EFBIG).
fn vepic_with_file_limit(bytes: u64) -> Command {
    let mut c = Command::new("sh");
    c.args(["-c", "trap '' XFSZ; exec prlimit --fsize=\"$0\" -- \"$@\""])
        .arg(bytes.to_string())
        .arg(env!("CARGO_BIN_EXE_vepic"));
    c
}

/// On a full disk the CSV holds whole rows only (the measured run without
/// the fix left a last row of 23 of its 28 fields at a limit of 3000
/// bytes), and a checkpoint that cannot be written is reported once, without
/// the zip library's own message, leaving no temporary file.
#[test]
fn a_full_disk_leaves_whole_rows_and_one_message() {
    if Command::new("prlimit").arg("--version").output().is_err() {
        eprintln!("skipped: no prlimit (util-linux) to limit the file size");
        return;
    }
    let dir = tmp("full-disk");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("r.csv");
    for limit in [3000, 3500, 4100] {
        let out = vepic_with_file_limit(limit)
            .arg("run")
            .arg(scene_path("stress-buildup.toml"))
            .args(["-q", "--steps", "40", "--csv"])
            .arg(&csv)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{limit}: {err}");
        assert!(err.contains("cannot write") && err.contains("r.csv"), "{err}");
        let text = std::fs::read_to_string(&csv).unwrap();
        assert!(text.ends_with('\n'), "{limit}: a cut row");
        let fields: Vec<usize> = text.lines().map(|l| l.split(',').count()).collect();
        assert!(
            fields.len() > 2 && fields.iter().all(|&n| n == fields[0]),
            "{limit}: {fields:?}"
        );
    }
    let ck = dir.join("ck");
    let out = vepic_with_file_limit(40_000)
        .arg("run")
        .arg(scene_path("stress-buildup.toml"))
        .args(["-q", "--steps", "2", "--checkpoint-every", "1", "--checkpoint-dir"])
        .arg(&ck)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot write") && !err.contains("ZipWriter"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    // Nothing but the folder's lock (`vepic::checkpoint::folder`).
    let left: Vec<_> = std::fs::read_dir(&ck)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n != vepic::checkpoint::folder::LOCK_NAME)
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

/// Messages stay readable: an integer beyond a scene's range is named as
/// such (not as a string), and a formula of 100 000 characters is cut in
/// the message rather than echoed whole.
#[test]
fn messages_name_big_integers_and_cut_long_formulas() {
    let out = vepic()
        .arg("check")
        .arg(scene_path("rotation.toml"))
        .args(["--set", "mesh.nx=99999999999999999999999"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("mesh.nx") && err.contains("beyond the range") && !err.contains("invalid type: string"),
        "{err}"
    );
    let formula = format!("{}q", "x + ".repeat(25_000));
    let out = vepic()
        .arg("check")
        .arg(scene_path("half-space-cooling.toml"))
        .arg("--set")
        .arg(format!("temperature.initial={formula}"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{}", &err[..err.len().min(500)]);
    assert!(
        err.len() < 1000 && err.contains("100001 characters"),
        "{} bytes: {}",
        err.len(),
        &err[..err.len().min(500)]
    );
}
