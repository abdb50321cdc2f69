//! Rerun recordings (`run --record`), read back with the Python `rerun-sdk`
//! 0.36.3 (`rerun.experimental.RrdReader`), the reader that ships with the
//! viewer version the README names. `.ci/run` installs it; without it these
//! tests fail and say how to install it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{scene_path, terminate_after_three_steps};

fn vepic() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vepic"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vepic-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Prints one line per logged row: entity path, step (or `static`), then
/// `key=value` fields for what the row holds.
const READER: &str = r#"
import sys
import rerun.experimental as rx
reader = rx.RrdReader(sys.argv[1])
for chunk in reader.stream():
    batch = chunk.to_record_batch()
    # Only the columns read below (log_time, in ns, does not convert to Python).
    wanted = ("scalars", "positions", "vectors", "strips", "class_ids", "text", "names", "temperature")
    d = {n: batch.column(n).to_pylist() for n in batch.schema.names if n == "step" or n.split(":")[-1] in wanted}
    if "model_time" in batch.schema.names:
        d["model_time"] = batch.column("model_time").cast("int64").to_pylist()
    for i in range(chunk.num_rows):
        step = d["step"][i] if "step" in d else None
        fields = []
        for name, col in d.items():
            v = col[i]
            if v is None:
                continue
            kind = name.split(":")[-1]
            if name == "model_time":
                fields.append("model_time_ns=%d" % v)
            elif kind == "scalars":
                fields.append("scalar=%r" % v[0])
                fields.append("series=%d" % len(v))
            elif kind == "temperature":
                fields.append("temperature=%d" % len(v))
                fields.append("temperature_values=%s" % ",".join(repr(float(t)) for t in v))
            elif kind in ("positions", "vectors", "strips", "class_ids", "text", "names"):
                fields.append("%s=%d" % (kind, len(v)))
            if kind == "strips" and chunk.entity_path.startswith("/profiles"):
                fields.append("strip=%s" % ";".join("%r,%r" % (p[0], p[1]) for p in v[0]))
            if kind == "class_ids":
                fields.append("classes=%s" % ",".join(str(c) for c in sorted(set(v))))
        print("\t".join([chunk.entity_path, "static" if step is None else str(step)] + fields))
print("blueprints\t%d" % len(list(reader.blueprints())))
"#;

/// A Python with `rerun` 0.36.3: `$VEPIC_PYTHON`, else `python3`, else
/// `python`. Panics with the install command when there is none, so a
/// machine without it fails these tests instead of skipping them.
pub(super) fn python() -> String {
    let candidates: Vec<String> = match std::env::var("VEPIC_PYTHON") {
        Ok(p) => vec![p],
        Err(_) => vec!["python3".into(), "python".into()],
    };
    for py in &candidates {
        let out = Command::new(py)
            .args(["-c", "import rerun; print(rerun.__version__)"])
            .output();
        if let Ok(out) = out
            && out.status.success()
        {
            let version = String::from_utf8_lossy(&out.stdout).trim().to_string();
            assert_eq!(
                version, "0.36.3",
                "{py} has rerun-sdk {version}; the recordings are read with 0.36.3 (pip install rerun-sdk==0.36.3)"
            );
            return py.clone();
        }
    }
    panic!(
        "reading .rrd files back needs Python with rerun-sdk 0.36.3 (tried {candidates:?}): \
         pip install rerun-sdk==0.36.3, or set VEPIC_PYTHON; .ci/run installs it"
    );
}

/// One logged row.
#[derive(Debug)]
struct Row {
    step: Option<u64>,
    fields: BTreeMap<String, String>,
}

impl Row {
    fn get(&self, key: &str) -> Option<&str> {
        self.fields.get(key).map(String::as_str)
    }
    fn scalar(&self) -> Option<f64> {
        self.get("scalar").map(|v| v.parse().unwrap())
    }
}

/// The rows of a recording by entity path, and the number of blueprints.
struct Recording {
    entities: BTreeMap<String, Vec<Row>>,
    blueprints: usize,
}

impl Recording {
    fn read(path: &Path) -> Recording {
        let out = Command::new(python()).args(["-c", READER]).arg(path).output().unwrap();
        assert!(
            out.status.success(),
            "reading {} back failed: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        let mut entities: BTreeMap<String, Vec<Row>> = BTreeMap::new();
        let mut blueprints = 0;
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            let mut parts = line.split('\t');
            let entity = parts.next().unwrap().to_string();
            let second = parts.next().unwrap();
            if entity == "blueprints" {
                blueprints = second.parse().unwrap();
                continue;
            }
            let step = (second != "static").then(|| second.parse().unwrap());
            let fields = parts
                .filter_map(|f| f.split_once('='))
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect();
            entities.entry(entity).or_default().push(Row { step, fields });
        }
        Recording { entities, blueprints }
    }

    fn rows(&self, entity: &str) -> &[Row] {
        self.entities
            .get(entity)
            .unwrap_or_else(|| panic!("no entity {entity} in {:?}", self.entities.keys().collect::<Vec<_>>()))
    }

    /// Steps at which `entity` has a row holding `key`, in order.
    fn steps(&self, entity: &str, key: &str) -> Vec<u64> {
        let mut s: Vec<u64> = self
            .rows(entity)
            .iter()
            .filter(|r| r.get(key).is_some())
            .filter_map(|r| r.step)
            .collect();
        s.sort_unstable();
        s
    }

    fn scalar_at(&self, entity: &str, step: u64) -> f64 {
        self.rows(entity)
            .iter()
            .find(|r| r.step == Some(step) && r.scalar().is_some())
            .and_then(Row::scalar)
            .unwrap_or_else(|| panic!("{entity} has no value at step {step}"))
    }
}

/// CSV rows as maps from column to value.
fn read_csv(path: &Path) -> Vec<BTreeMap<String, f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)))
                .collect()
        })
        .collect()
}

fn small_compression() -> Command {
    let mut c = vepic();
    c.arg("run")
        .arg(scene_path("compression-viscous.toml"))
        .args(["--set", "mesh.nx=8", "--set", "mesh.nz=8", "-q"]);
    c
}

#[test]
fn record_holds_entities_steps_and_the_csv_probe_values() {
    let rrd = tmp("compression.rrd");
    let csv = tmp("compression.csv");
    let out = small_compression()
        .args([
            "--steps",
            "5",
            "--record-every",
            "2",
            "--record-particles",
            "300",
            "--record-grid",
        ])
        .arg("--record")
        .arg(&rrd)
        .arg("--csv")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rec = Recording::read(&rrd);
    // Everything at step 1 and every second step.
    let logged = [1, 2, 4];
    for e in [
        "/probes/vx_I/value",
        "/probes/vx_I/analytic",
        "/probes/p_sample/value",
        "/solver/nonlinear/iterations",
        "/solver/stokes/pressure_iterations",
        "/solver/stokes/factorisations",
        "/solver/stokes/cg_iterations",
        "/solver/times",
        "/solver/step/dt",
    ] {
        assert_eq!(rec.steps(e, "scalar"), logged, "{e}");
    }
    let times = rec.rows("/solver/times").iter().find(|r| r.step == Some(1)).unwrap();
    let series = (vepic::timing::Stage::ALL.len() + 1).to_string();
    assert_eq!(
        times.get("series"),
        Some(series.as_str()),
        "one series per phase and the total"
    );
    assert_eq!(rec.steps("/model/particles", "positions"), [1, 2, 4]);
    assert_eq!(rec.steps("/model/velocity", "vectors"), [1, 2, 4]);
    assert_eq!(rec.steps("/model/mesh/outline", "strips"), [1, 2, 4]);
    assert_eq!(rec.steps("/model/mesh/grid", "strips"), [1, 2, 4]);
    // An evenly strided subset of at most 300 of the step's particles
    // (8 × 8 elements × 16 = 1024 at the start: every fourth one).
    let rows = read_csv(&csv);
    for step in [1, 2, 4] {
        let n = rows[step - 1]["particles"] as usize;
        let expected = n.div_ceil(n.div_ceil(300)).to_string();
        let particles = rec
            .rows("/model/particles")
            .iter()
            .find(|r| r.step == Some(step as u64) && r.get("positions").is_some())
            .unwrap();
        assert_eq!(
            particles.get("positions"),
            Some(expected.as_str()),
            "step {step} of {n}"
        );
        assert_eq!(particles.get("class_ids"), Some(expected.as_str()));
    }
    // Static parts: the scene text, the yield classes, the series names.
    assert!(
        rec.rows("/scene")
            .iter()
            .any(|r| r.step.is_none() && r.get("text").is_some())
    );
    assert!(rec.entities.contains_key("/model"), "annotation context");
    assert!(rec.rows("/probes/vx_I/value").iter().any(|r| r.get("names").is_some()));
    assert_eq!(rec.blueprints, 1);
    // The same numbers as the CSV of the same run (printed there to 11 digits).
    assert_eq!(rows.len(), 5 + 1, "five steps and the end time's row");
    for row in rows.iter().filter(|r| logged.contains(&(r["step"] as u64))) {
        let step = row["step"] as u64;
        for col in ["vx_I", "vx_I_analytic", "p_sample"] {
            let (name, leaf) = col
                .strip_suffix("_analytic")
                .map_or((col, "value"), |n| (n, "analytic"));
            let logged = rec.scalar_at(&format!("/probes/{name}/{leaf}"), step);
            assert!(
                (logged - row[col]).abs() <= 1e-9 * row[col].abs(),
                "{col} at step {step}: recorded {logged}, csv {}",
                row[col]
            );
        }
        assert_eq!(rec.scalar_at("/solver/step/dt", step), row["dt"]);
        // `model_time`: one second of the timeline per scene time unit.
        let ns: f64 = rec
            .rows("/solver/step/dt")
            .iter()
            .find(|r| r.step == Some(step))
            .and_then(|r| r.get("model_time_ns"))
            .unwrap()
            .parse()
            .unwrap();
        assert!(
            (ns - 1e9 * row["time"]).abs() <= 1.0,
            "step {step}: {ns} ns, t = {}",
            row["time"]
        );
    }
}

#[test]
fn sigterm_stops_after_a_step_and_keeps_every_step() {
    let rrd = tmp("killed.rrd");
    let csv = tmp("killed.csv");
    let mut child = small_compression()
        // Steps short enough that the run outlasts the test by far.
        .args(["--steps", "1000000", "--set", "time.dt_max=1e-9"])
        .arg("--record")
        .arg(&rrd)
        .arg("--csv")
        .arg(&csv)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The CSV row of a step is written just before its recording: wait for
    // a few steps, then ask the run to stop.
    terminate_after_three_steps(&mut child, &csv);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("stopped by a signal"), "{err}");
    // The run stopped between steps: the recording holds exactly the steps
    // in the CSV, each complete (the CSV's last row, dt 0, is the state the
    // run stopped in: a viscous scene's end row).
    let steps = read_csv(&csv).iter().filter(|r| r["dt"] > 0.0).count() as u64;
    assert!(steps >= 3);
    let rec = Recording::read(&rrd);
    let all: Vec<u64> = (1..=steps).collect();
    assert_eq!(rec.steps("/probes/vx_I/value", "scalar"), all);
    assert_eq!(rec.steps("/model/particles", "positions"), all);
}

#[test]
fn failed_step_keeps_the_steps_before_it() {
    // The closing-box run of `cli::failed_run_exits_1_…`: step 4 fails.
    let rrd = tmp("closed.rrd");
    let out = vepic()
        .arg("run")
        .arg(scene_path("compression-viscous.toml"))
        .args(crate::common::CLOSING_BOX)
        .args(["-q", "--record"])
        .arg(&rrd)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("step 4"));
    let rec = Recording::read(&rrd);
    assert_eq!(rec.steps("/probes/vx_I/value", "scalar"), [1, 2, 3]);
    assert_eq!(rec.steps("/model/particles", "positions"), [1, 2, 3]);
}

#[test]
fn unwritable_record_path_is_bad_input_before_the_run() {
    let path = tmp("no-such-folder").join("out.rrd");
    let out = small_compression()
        .args(["--steps", "1000000"])
        .arg("--record")
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&path.display().to_string()), "{err}");
    let out = small_compression()
        .args(["--steps", "1", "--record-every", "0", "--record"])
        .arg(tmp("every0.rrd"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--record-every"));
}

/// The library API the window calls: a recording of a yielding scene has
/// both yield classes and the window's colouring.
#[test]
fn recorder_api_records_yield_classes() {
    use vepic::colour::{ColourField, Colouring};
    use vepic::record::{RecordOptions, Recorder};
    let scene = crate::common::load("shear-bands.toml", &["mesh.nx=32", "mesh.nz=8", "particles.per_cell=9"]);
    let mut model = vepic::Model::new(scene.spec.clone()).unwrap();
    let rrd = tmp("api.rrd");
    // Every particle: a subset could miss the few that yield.
    let mut rec = Recorder::create(&rrd, &scene, RecordOptions::default()).unwrap();
    let mut yielded = false;
    let mut steps = 0;
    while !model.finished() && steps < 20 {
        let r = model.step().unwrap();
        yielded |= r.nonlinear.yielding > 0;
        rec.log_step_coloured(&model, &r, &Colouring::new(ColourField::YieldState))
            .unwrap();
        steps += 1;
    }
    rec.finish().unwrap();
    assert!(yielded, "the scene must yield for this test to mean anything");
    let read = Recording::read(&rrd);
    let rows = read.rows("/model/particles");
    assert_eq!(rows.iter().filter(|r| r.get("positions").is_some()).count(), steps);
    assert!(rows.iter().any(|r| r.get("classes") == Some("0,1")), "{rows:?}");
}

#[test]
fn a_bad_record_path_leaves_an_existing_csv_alone() {
    let csv = tmp("kept.csv");
    std::fs::write(&csv, "rows of an earlier run\n").unwrap();
    let out = small_compression()
        .args(["--steps", "1", "--csv"])
        .arg(&csv)
        .arg("--record")
        .arg(tmp("no-such-folder").join("out.rrd"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "rows of an earlier run\n");
    // Nor is a new CSV left behind.
    let fresh = tmp("never.csv");
    std::fs::remove_file(&fresh).ok();
    let out = small_compression()
        .args(["--steps", "1", "--csv"])
        .arg(&fresh)
        .arg("--record")
        .arg(tmp("no-such-folder").join("out.rrd"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(!fresh.exists());
}

#[test]
fn csv_and_record_onto_one_file_or_the_scene_are_refused() {
    let both = tmp("both.out");
    let out = small_compression()
        .args(["--steps", "1", "--csv"])
        .arg(&both)
        .arg("--record")
        .arg(&both)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--csv and --record name the same file"), "{err}");
    assert!(!both.exists(), "nothing written");
    let scene = tmp("scene.toml");
    let text = std::fs::read_to_string(scene_path("compression-viscous.toml")).unwrap();
    std::fs::write(&scene, &text).unwrap();
    let out = vepic()
        .arg("run")
        .arg(&scene)
        .args(["--steps", "1", "-q", "--record"])
        .arg(&scene)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(&scene).unwrap(), text);
}

/// Resident memory of a process in bytes (VmRSS of /proc/<pid>/status).
fn rss_bytes(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let kb: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap();
    kb * 1024
}

/// Runs the rotation scene at 16² recording every step (10 particles) and
/// returns the RSS growth per step of the child between `from` and `to`
/// steps (counted in its CSV).
fn recorded_rss_per_step(from: usize, to: usize) -> f64 {
    let rrd = tmp("soak.rrd");
    let csv = tmp("soak.csv");
    std::fs::remove_file(&csv).ok();
    let mut child = vepic()
        .arg("run")
        .arg(scene_path("rotation.toml"))
        .args(["--set", "time.end=1e9", "-q", "--record-particles", "10", "--record"])
        .arg(&rrd)
        .arg("--csv")
        .arg(&csv)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let steps = || std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count().saturating_sub(1));
    let wait_for = |n: usize, child: &mut std::process::Child| {
        let t0 = Instant::now();
        while steps() < n {
            assert!(t0.elapsed() < Duration::from_secs(120), "the run is too slow");
            assert!(child.try_wait().unwrap().is_none(), "the run ended by itself");
            std::thread::sleep(Duration::from_millis(5));
        }
        (steps(), rss_bytes(child.id()))
    };
    let (s0, r0) = wait_for(from, &mut child);
    let (s1, r1) = wait_for(to, &mut child);
    child.kill().unwrap();
    child.wait().unwrap();
    let per_step = (r1 as f64 - r0 as f64) / (s1 - s0) as f64;
    eprintln!("RSS {r0} B at step {s0}, {r1} B at step {s1}: {per_step:.0} B per step");
    per_step
}

/// A recording's memory stays bounded: the file sink's footer index (a row
/// per chunk, some 20 chunks per flushed step) grew the process by 28–29 kB
/// per step (RSS 24 → 100 MB over 3000 steps). Measured without it: 250–280
/// B per step between steps 300 and 1500 (allocator warm-up; 84 B per step
/// over 6000 steps). About 7 s.
#[test]
fn recording_memory_does_not_grow_with_the_steps() {
    let per_step = recorded_rss_per_step(300, 1500);
    assert!(per_step < 850.0, "RSS grows by {per_step:.0} B per recorded step");
    std::fs::remove_file(tmp("soak.rrd")).ok();
}

/// The same over 100,000 steps (10–18 minutes here; a 2.8 GB file in the
/// temporary folder). Measured: RSS 15.0 MB at step 1126, 15.3 MB at step
/// 75,039, peak 15.4 MB: 3 B per step.
#[test]
#[ignore]
fn recording_memory_soak_100k_steps() {
    let per_step = recorded_rss_per_step(1000, 100_000);
    assert!(per_step < 10.0, "RSS grows by {per_step:.0} B per recorded step");
    std::fs::remove_file(tmp("soak.rrd")).ok();
}

/// A convection scene's recording carries the nodal temperature: a point
/// per node and the values themselves, x fastest, the fixed bottom (T = 1)
/// first and the fixed top (T = 0) last.
#[test]
fn record_carries_the_nodal_temperature() {
    let rrd = tmp("blankenbach.rrd");
    let out = vepic()
        .arg("run")
        .arg(scene_path("blankenbach-1a.toml"))
        .args([
            "--set",
            "mesh.nx=16",
            "--set",
            "mesh.nz=16",
            "--steps",
            "3",
            "-q",
            "--record",
        ])
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rec = Recording::read(&rrd);
    assert_eq!(rec.steps("/temperature", "positions"), [1, 2, 3]);
    assert_eq!(rec.steps("/temperature", "temperature"), [1, 2, 3]);
    let nodes = 17 * 17;
    for row in rec.rows("/temperature") {
        if let Some(n) = row.get("positions") {
            assert_eq!(n, nodes.to_string());
        }
        let Some(values) = row.get("temperature_values") else {
            continue;
        };
        let t: Vec<f64> = values.split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(t.len(), nodes, "step {:?}", row.step);
        let (lo, hi) = t
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        assert_eq!((lo, hi), (0.0, 1.0), "step {:?}", row.step);
        assert!(t[..17].iter().all(|&v| v == 1.0), "bottom row {:?}", &t[..17]);
        assert!(
            t[nodes - 17..].iter().all(|&v| v == 0.0),
            "top row {:?}",
            &t[nodes - 17..]
        );
        // Near the conductive profile 1 − z after three short steps.
        let mid = t[17 * 8 + 8];
        assert!((mid - 0.5).abs() < 0.05, "T at the centre {mid}");
    }
    // A scene without temperature records none.
    let rrd = tmp("no-temperature.rrd");
    let out = small_compression()
        .args(["--steps", "1", "--record"])
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!Recording::read(&rrd).entities.contains_key("/temperature"));
}

/// A profile is logged each step as one strip of (x, value) along the top,
/// its analytic curve beside it; the points are the `--profiles` CSV's
/// (as the f32 the viewer draws).
#[test]
fn record_carries_the_profiles() {
    let scene = tmp("flexure-profile.toml");
    let text = std::fs::read_to_string(scene_path("plate-flexure.toml")).unwrap();
    // The shipped scene has the `w` deflection profile.
    std::fs::write(&scene, text).unwrap();
    let rrd = tmp("flexure-profile.rrd");
    let csv = tmp("flexure-profile.csv");
    let out = vepic()
        .arg("run")
        .arg(&scene)
        .args([
            "--set",
            "mesh.nx=30",
            "--set",
            "particles.per_cell=4",
            "--steps",
            "2",
            "-q",
            "--profiles",
        ])
        .arg(&csv)
        .arg("--record")
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rec = Recording::read(&rrd);
    assert_eq!(rec.steps("/profiles/w", "strips"), [1, 2]);
    assert_eq!(rec.steps("/profiles/w/analytic", "strips"), [1, 2]);
    let points = |entity: &str, step: u64| -> Vec<[f64; 2]> {
        let row = rec
            .rows(entity)
            .iter()
            .find(|r| r.step == Some(step) && r.get("strip").is_some())
            .unwrap_or_else(|| panic!("{entity} at step {step}"));
        row.get("strip")
            .unwrap()
            .split(';')
            .map(|p| {
                let (a, b) = p.split_once(',').unwrap();
                [a.parse().unwrap(), b.parse().unwrap()]
            })
            .collect()
    };
    let rows: Vec<_> = read_csv(&csv).into_iter().filter(|r| r["step"] == 2.0).collect();
    assert_eq!(rows.len(), 31, "a surface profile samples every top node");
    let f = |v: f64| v as f32 as f64;
    let want: Vec<[f64; 2]> = rows.iter().map(|r| [f(r["x"]), f(r["value"])]).collect();
    assert_eq!(points("/profiles/w", 2), want);
    let want: Vec<[f64; 2]> = rows.iter().map(|r| [f(r["x"]), f(r["analytic"])]).collect();
    assert_eq!(points("/profiles/w/analytic", 2), want);
    assert!(want.iter().any(|p| p[1] != 0.0), "the analytic deflection is not zero");
}
