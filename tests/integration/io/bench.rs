//! `vepic bench`: the speed-against-error sweep (tiny cases), its Pareto
//! front, its report files, the child-process runs, and the timing mode.

use std::process::Command;

use vepic::bench::sweep::{self, BenchScene, CaseResult, Norm, Sweep, pareto_front};

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("vepic-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The build-up at 4² to t = 1 with the first-order scheme at two dt_e: a
/// few milliseconds per case.
fn tiny_scene() -> BenchScene {
    BenchScene {
        name: "stress-buildup",
        text: include_str!("../../../scenes/stress-buildup.toml"),
        probe: "tau_xx",
        norm: Norm::Peak,
        base: |_| vec!["mesh.nx=4".into(), "mesh.nz=4".into(), "time.end=1.0".into()],
        sweeps: vec![Sweep {
            label: "dt_e first order",
            quick: &[0.2, 0.1],
            full: &[0.2, 0.1],
            set: |v| {
                vec![
                    "elasticity.scheme=\"first_order\"".into(),
                    format!("elasticity.dt_e={v:e}"),
                ]
            },
        }],
    }
}

#[test]
fn pareto_front_of_a_constructed_example() {
    let pts = [
        (1.0, 0.5),          // fastest of its error: on the front
        (2.0, 0.1),          // on the front
        (3.0, 0.2),          // slower and worse than (2, 0.1)
        (0.5, 1.0),          // the fastest: on the front
        (2.0, 0.1),          // a tie with an equal point dominates neither
        (f64::NAN, 0.0),     // a failed run: never on the front, dominates nothing
        (4.0, 0.1),          // as accurate as (2, 0.1) but slower
        (5.0, 0.01),         // the most accurate: on the front
        (6.0, 0.0099999999), // slower, and better only by round-off
    ];
    assert_eq!(
        pareto_front(&pts),
        vec![true, true, false, true, true, false, false, true, false]
    );
}

/// The tiny sweep in this process: both runs succeed, the first-order
/// scheme's error halves with dt_e (it is first order: measured ratio 1.9),
/// the more accurate run is on the front and the other exactly when it is
/// the faster, and the CSV,
/// Markdown and PNG files are written with one row per run.
#[test]
fn tiny_sweep_writes_csv_md_and_png_with_finite_errors() {
    let out = tmp("sweep");
    let scenes = [tiny_scene()];
    let runs = vepic::bench::sweep_and_report(&scenes, true, &out, None, (1e10, 1e10)).unwrap();
    assert_eq!(runs.len(), 2);
    for r in &runs {
        assert_eq!(r.result.status, "ok", "{}", r.result.message);
        assert!(r.result.error.is_finite() && r.result.error > 0.0, "{:?}", r.result);
        assert!((r.result.model_time - 1.0).abs() < 1e-9);
        assert!(r.result.times.total > 0.0 && r.result.time_to_solution_s > 0.0);
        // Build-up scenes carry τ_xx, τ_xz and the spin: 70 B per particle.
        let per_particle = r.result.swarm_bytes as f64 / r.result.particles as f64;
        assert!((64.0..80.0).contains(&per_particle), "{per_particle}");
        assert!(r.result.system_bytes >= 16 * r.result.factor_nnz);
        assert!(
            r.result.peak_rss_bytes.is_none(),
            "in-process runs have no peak RSS of their own"
        );
    }
    let ratio = runs[0].result.error / runs[1].result.error;
    assert!((1.7..2.3).contains(&ratio), "first-order error ratio {ratio}");
    // The front of the two runs: the more accurate is on it whatever the
    // timings (nothing is less wrong), and the less accurate only where it
    // is the faster. A front that marks every run, or none, or reads the
    // axes the wrong way round, fails one of the two.
    let (a, b) = (&runs[0].result, &runs[1].result);
    let (better, worse) = if a.error < b.error { (0, 1) } else { (1, 0) };
    assert!(
        runs[better].pareto,
        "the more accurate run is off the front: {a:?} {b:?}"
    );
    let worse_is_faster = runs[worse].result.time_to_solution_s < runs[better].result.time_to_solution_s;
    assert_eq!(runs[worse].pareto, worse_is_faster, "{a:?} {b:?}");

    let csv = std::fs::read_to_string(out.join("bench.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2);
    for col in [
        "scene",
        "sweep",
        "value",
        "error",
        "wall_per_step_ms",
        "time_to_solution_s",
        "factorisation_ms",
        "bytes_per_particle",
        "bytes_per_dof",
        "peak_rss_bytes",
        "pareto",
        "overrides",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
    let e = header.iter().position(|&c| c == "error").unwrap();
    for row in &rows {
        assert_eq!(row.len(), header.len(), "{row:?}");
        assert!(row[e].parse::<f64>().unwrap().is_finite());
    }
    let md = std::fs::read_to_string(out.join("bench.md")).unwrap();
    assert!(md.contains("### stress-buildup") && md.contains("Pareto front"), "{md}");
    for png in ["bench-error-vs-time.png", "bench-stress-buildup.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert!(bytes.len() > 1000 && bytes.starts_with(b"\x89PNG"), "{png}");
    }
}

/// A case that cannot be set up is a failed row, not a failed sweep, and
/// the child's result line survives the round trip.
#[test]
fn failed_case_is_reported_and_results_round_trip() {
    let s = tiny_scene();
    let bad = sweep::run_case(&s, &["mesh.nx=0".into()]);
    assert_eq!(bad.status, "failed");
    assert!(bad.error.is_nan() && !bad.message.is_empty());

    let good = sweep::run_case(&s, &s.cases(true)[0].overrides);
    let mut with_rss = good.clone();
    with_rss.peak_rss_bytes = Some(12345);
    let back = CaseResult::from_wire(&with_rss.to_wire()).unwrap();
    assert_eq!(back.error, good.error);
    assert_eq!(back.times.total, good.times.total);
    assert_eq!(back.factor_flops, good.factor_flops);
    assert_eq!(
        (back.nx, back.steps, back.swarm_bytes),
        (good.nx, good.steps, good.swarm_bytes)
    );
    assert_eq!(back.peak_rss_bytes, Some(12345));
    assert!(CaseResult::from_wire("something else").is_err());
}

/// The binary: a one-scene quick sweep runs each case in a child process and
/// reports its peak RSS; an unknown scene is refused by name; the timing
/// mode still writes its per-resolution table.
#[test]
fn cli_sweep_measures_peak_rss_and_timing_mode_still_works() {
    let out = tmp("cli-sweep");
    let o = Command::new(env!("CARGO_BIN_EXE_vepic"))
        .args(["bench", "--quick", "--scenes", "stress-relaxation", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("bench.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let k = header.iter().position(|&c| c == "peak_rss_bytes").unwrap();
    assert_eq!(header[k + 1], "baseline_rss_bytes");
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert!(rows.len() >= 3);
    for row in rows {
        // The sweep label has a comma and is quoted: count from the end.
        let f: Vec<&str> = row.rsplitn(header.len() - k + 1, ',').collect();
        let rss: u64 = f[header.len() - k - 1].parse().unwrap_or(0);
        let base: u64 = f[header.len() - k - 2].parse().unwrap_or(0);
        assert!(rss > 1 << 20, "peak RSS {rss} in {row}");
        assert!(base > 0 && base <= rss, "baseline {base}, peak {rss} in {row}");
    }

    let o = Command::new(env!("CARGO_BIN_EXE_vepic"))
        .args(["bench", "--quick", "--scenes", "no-such-scene", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no-such-scene") && err.contains("maxwell-shear"), "{err}");

    let timing = tmp("cli-timing");
    let o = Command::new(env!("CARGO_BIN_EXE_vepic"))
        .args(["bench", "--quick", "--resolutions", "8", "--out"])
        .arg(&timing)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(timing.join("bench.csv")).unwrap();
    assert!(csv.starts_with("resolution,"));
    assert_eq!(csv.lines().count(), 2);
    // Every column has its own name (the A+F+S column once repeated the solve stage's).
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let unique: std::collections::HashSet<&&str> = header.iter().collect();
    assert_eq!(unique.len(), header.len(), "{header:?}");
    // Every step makes at least one pressure iteration.
    let row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    let k = header
        .iter()
        .position(|&c| c == "pressure_iterations_per_step")
        .unwrap();
    let iterations: f64 = row[k].parse().unwrap();
    assert!(iterations >= 1.0, "{iterations} pressure iterations a step");
}

/// Every case of every benchmark scene, quick and full, is a valid scene
/// with the probe its error is measured on (a table entry that sets a wrong
/// field fails here, not an hour into a full sweep).
#[test]
fn every_sweep_case_is_a_valid_scene() {
    for s in sweep::scenes() {
        for quick in [true, false] {
            let cases = s.cases(quick);
            assert!(!cases.is_empty(), "{}", s.name);
            for c in cases {
                let scene = vepic::scene::Scene::from_text(std::path::Path::new(s.name), s.text, &c.overrides)
                    .unwrap_or_else(|e| panic!("{} {:?}: {e}", s.name, c.overrides));
                assert!(scene.spec.time.end.is_some(), "{}", s.name);
                let p = scene.spec.probes.iter().find(|p| p.name == s.probe);
                assert!(p.is_some_and(|p| p.compared()), "{}: probe {}", s.name, s.probe);
            }
        }
    }
}
