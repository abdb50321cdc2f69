//! ParaView output (`run --vtk`), read back with an independent reader:
//! Python `meshio` 5.3.5 for the `.vtu` files and Python's XML parser for
//! the `.pvd` collections. `scripts/test` installs meshio; without it these
//! tests fail and say how to install it.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::{scene_path, terminate_after_three_steps};

fn vepic() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vepic"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vepic-vtk-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

const MESHIO_VERSION: &str = "5.3.5";

/// A Python with meshio: `$VEPIC_PYTHON`, else `python3`, else `python`.
/// Panics with the install command where there is none.
fn python() -> String {
    let candidates: Vec<String> = match std::env::var("VEPIC_PYTHON") {
        Ok(p) => vec![p],
        Err(_) => vec!["python3".into(), "python".into()],
    };
    for py in &candidates {
        let out = Command::new(py)
            .args(["-c", "import meshio; print(meshio.__version__)"])
            .output();
        if let Ok(out) = out
            && out.status.success()
        {
            let version = String::from_utf8_lossy(&out.stdout).trim().to_string();
            assert_eq!(
                version, MESHIO_VERSION,
                "{py} has meshio {version}; the tests read with {MESHIO_VERSION} (pip install meshio=={MESHIO_VERSION})"
            );
            return py.clone();
        }
    }
    panic!(
        "reading the VTK files back needs Python with meshio {MESHIO_VERSION} (tried {candidates:?}): \
         pip install meshio=={MESHIO_VERSION}, or set VEPIC_PYTHON; scripts/test installs it"
    );
}

/// Prints, per collection entry, one tab-separated line: `mesh` or
/// `particles`, the timestep, the file, then `key=value` fields: point and
/// cell counts, each array's shape, and the few values the test compares.
const READER: &str = r#"
import sys, os
import xml.etree.ElementTree as ET
import numpy as np
import meshio
d = sys.argv[1]
for kind in ("mesh", "particles"):
    root = ET.parse(os.path.join(d, kind + ".pvd")).getroot()
    assert root.get("type") == "Collection", root.get("type")
    for ds in root.iter("DataSet"):
        m = meshio.read(os.path.join(d, ds.get("file")))
        f = ["points=%d" % len(m.points), "z0=%r" % float(np.abs(m.points[:, 2]).max())]
        for c in m.cells:
            f.append("cells_%s=%d" % (c.type, len(c.data)))
        for k, v in m.point_data.items():
            f.append("point_%s=%s" % (k, "x".join(str(s) for s in v.shape)))
        for k, v in m.cell_data.items():
            f.append("cell_%s=%s" % (k, "x".join(str(s) for s in v[0].shape)))
        if kind == "mesh":
            v = m.point_data["velocity"]
            f.append("max_speed=%r" % float(np.hypot(v[:, 0], v[:, 1]).max()))
            f.append("min_viscosity=%r" % float(m.cell_data["viscosity"][0].min()))
        else:
            f.append("mean_tau_xx=%r" % float(np.mean(m.point_data["tau_xx"].astype(float))))
        print("\t".join([kind, ds.get("timestep"), ds.get("file")] + f))
"#;

/// One `.pvd` entry and what its file holds.
struct Entry {
    kind: String,
    time: f64,
    file: String,
    fields: std::collections::BTreeMap<String, String>,
}

impl Entry {
    fn get(&self, key: &str) -> &str {
        self.fields
            .get(key)
            .unwrap_or_else(|| panic!("{}: no {key} in {:?}", self.file, self.fields))
    }
    fn num(&self, key: &str) -> f64 {
        self.get(key).parse().unwrap()
    }
}

fn read_back(dir: &Path) -> Vec<Entry> {
    let out = Command::new(python()).args(["-c", READER]).arg(dir).output().unwrap();
    assert!(
        out.status.success(),
        "reading {} back failed: {}",
        dir.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|line| {
            let mut parts = line.split('\t');
            let kind = parts.next().unwrap().to_string();
            let time = parts.next().unwrap().parse().unwrap();
            let file = parts.next().unwrap().to_string();
            let fields = parts
                .map(|kv| {
                    let (k, v) = kv.split_once('=').unwrap();
                    (k.to_string(), v.to_string())
                })
                .collect();
            Entry {
                kind,
                time,
                file,
                fields,
            }
        })
        .collect()
}

/// The CSV's rows by column name.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect())
        .collect();
    (header, rows)
}

/// Stress build-up (visco-elastic, 8 × 8 elements, 16 particles a cell)
/// for 10 steps of dt_e = 0.05, written every 3rd step: steps 3, 6, 9 and
/// the last, 10. Each file's time is its CSV row's; the nodal velocity's
/// largest speed is the CSV's max_speed (to its 7 printed digits); the
/// particles' mean τ_xx is the domain probe's (the stress is uniform;
/// single precision in the file).
#[test]
fn vtk_series_matches_the_csv_of_the_same_run() {
    let dir = tmp("series");
    let _ = std::fs::remove_dir_all(&dir);
    let csv = tmp("series.csv");
    let out = vepic()
        .arg("run")
        .arg(scene_path("stress-buildup.toml"))
        .args(["--until", "0.5", "--vtk-every", "3", "-q", "--vtk"])
        .arg(&dir)
        .arg("--csv")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (header, rows) = read_csv(&csv);
    let col = |name: &str| header.iter().position(|c| c == name).unwrap();
    assert_eq!(rows.len(), 10, "10 steps of dt_e");
    let steps = [3usize, 6, 9, 10];

    // One mesh and one particle file per output step, nothing else but the
    // two collections (no temporary left behind).
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut expected: Vec<String> = vec!["mesh.pvd".into(), "particles.pvd".into()];
    for s in steps {
        expected.push(format!("mesh_{s:06}.vtu"));
        expected.push(format!("particles_{s:06}.vtu"));
    }
    expected.sort();
    assert_eq!(names, expected);

    let entries = read_back(&dir);
    for kind in ["mesh", "particles"] {
        let of_kind: Vec<&Entry> = entries.iter().filter(|e| e.kind == kind).collect();
        assert_eq!(of_kind.len(), steps.len(), "{kind}.pvd entries");
        for (e, &s) in of_kind.iter().zip(&steps) {
            let row = &rows[s - 1];
            assert_eq!(row[col("step")] as usize, s);
            assert_eq!(e.file, format!("{kind}_{s:06}.vtu"));
            let t = row[col("time")];
            assert!(
                (e.time - t).abs() <= 1e-11 * t.abs(),
                "{}: time {} vs CSV {t}",
                e.file,
                e.time
            );
            assert_eq!(e.num("z0"), 0.0, "points lie in the plane z = 0");
            if kind == "mesh" {
                assert_eq!(e.get("points"), "81");
                assert_eq!(e.get("cells_quad"), "64");
                assert_eq!(e.get("point_velocity"), "81x3");
                for f in ["pressure", "strain_rate", "viscosity"] {
                    assert_eq!(e.get(&format!("cell_{f}")), "64", "{f}");
                }
                let v = row[col("max_speed")];
                let got = e.num("max_speed");
                assert!(
                    (got - v).abs() <= 1e-6 * v,
                    "step {s}: max |v| {got} vs CSV max_speed {v}"
                );
                assert!(e.num("min_viscosity") > 0.0);
            } else {
                let n = row[col("particles")] as usize;
                assert_eq!(e.get("points").parse::<usize>().unwrap(), n);
                assert_eq!(e.get("cells_vertex").parse::<usize>().unwrap(), n);
                for f in ["material", "tau_xx", "tau_xz", "sqrt_j2", "pressure"] {
                    assert_eq!(e.get(&format!("point_{f}")).parse::<usize>().unwrap(), n, "{f}");
                }
                let probe = row[col("tau_xx")];
                let got = e.num("mean_tau_xx");
                assert!(
                    (got - probe).abs() <= 1e-5 * probe.abs(),
                    "step {s}: mean τ_xx {got} vs probe {probe}"
                );
            }
        }
    }
}

/// A plastic scene adds the plastic history to the particle files; the
/// zlib-compressed arrays of `--vtk-compress` read back.
#[test]
fn vtk_particles_carry_the_plastic_history_with_a_yield_law() {
    let dir = tmp("plastic");
    let _ = std::fs::remove_dir_all(&dir);
    let out = vepic()
        .arg("run")
        .arg(scene_path("shear-bands.toml"))
        .args([
            "--steps",
            "1",
            "--set",
            "mesh.nx=8",
            "--set",
            "mesh.nz=4",
            "-q",
            "--vtk-compress",
            "--vtk",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let entries = read_back(&dir);
    let p = entries.iter().find(|e| e.kind == "particles").unwrap();
    let n = p.get("points");
    assert_eq!(p.get("point_plastic_strain"), n);
    assert_eq!(p.get("point_yield_state"), n);
}

/// Bad `--vtk` input is refused before the first step (exit status 2):
/// a folder that is a file, one that cannot be made, `--vtk-every 0`, and
/// another output under a name the writer uses; nothing is overwritten.
#[test]
fn vtk_bad_input_is_refused() {
    let file = tmp("a-file");
    std::fs::write(&file, "keep").unwrap();
    let scene = scene_path("stress-buildup.toml");
    let run = |args: &[&std::ffi::OsStr]| {
        vepic()
            .arg("run")
            .arg(&scene)
            .args(["--steps", "1", "-q"])
            .args(args)
            .output()
            .unwrap()
    };
    let refused = |out: std::process::Output, what: &str| {
        assert_eq!(
            out.status.code(),
            Some(2),
            "{what}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(err.contains("error:"), "{what}: {err}");
        err
    };
    let err = refused(run(&["--vtk".as_ref(), file.as_os_str()]), "a file");
    assert!(err.contains("must be a folder"), "{err}");
    let under_file = file.join("sub");
    refused(run(&["--vtk".as_ref(), under_file.as_os_str()]), "under a file");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep");

    let dir = tmp("refused");
    let out = run(&["--vtk".as_ref(), dir.as_os_str(), "--vtk-every".as_ref(), "0".as_ref()]);
    refused(out, "--vtk-every 0");

    let csv = dir.join("mesh.pvd");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(&csv, "mine").unwrap();
    let out = run(&["--vtk".as_ref(), dir.as_os_str(), "--csv".as_ref(), csv.as_os_str()]);
    let err = refused(out, "--csv in the folder");
    assert!(err.contains("--csv"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "mine");
}

/// A run stopped by SIGTERM writes its last step (here between output
/// steps, `--vtk-every 1000000`) and leaves collections that read back:
/// one entry each, at the CSV's last time.
#[test]
fn vtk_sigterm_writes_the_last_step() {
    let dir = tmp("killed");
    let _ = std::fs::remove_dir_all(&dir);
    let csv = tmp("killed.csv");
    let mut child = vepic()
        .arg("run")
        .arg(scene_path("stress-buildup.toml"))
        // Steps short enough that the run outlasts the test by far.
        .args(["--steps", "1000000", "--set", "time.dt_max=1e-9", "-q"])
        .args(["--vtk-every", "1000000", "--vtk"])
        .arg(&dir)
        .arg("--csv")
        .arg(&csv)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    terminate_after_three_steps(&mut child, &csv);
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130), "{}", String::from_utf8_lossy(&out.stderr));
    let (header, rows) = read_csv(&csv);
    let last = rows.last().unwrap();
    let step = last[header.iter().position(|c| c == "step").unwrap()] as u64;
    let time = last[header.iter().position(|c| c == "time").unwrap()];
    let entries = read_back(&dir);
    assert_eq!(entries.len(), 2, "one mesh and one particle entry");
    for e in &entries {
        assert_eq!(e.file, format!("{}_{step:06}.vtu", e.kind));
        assert!((e.time - time).abs() <= 1e-11 * time.abs(), "{} vs {time}", e.time);
    }
}
