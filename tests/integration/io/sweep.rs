//! `vepic sweep`: the sweep file's errors, the merged results against
//! single runs, resuming, and the Slurm executor (a real single-node Slurm
//! where scripts/slurm-localhost could start one; a stand-in `sbatch` that
//! runs the array's tasks one after the other everywhere).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use vepic::Error;
use vepic::sweep::SweepSpec;

const EXE: &str = env!("CARGO_BIN_EXE_vepic");

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh folder under the temporary directory.
fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vepic-sweep-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The 4-cell sweep of the tests: the lid-regime scene's yield stress and
/// shear modulus at the map's corners, 3 steps a cell.
const FOUR: &str = r#"scene = "SCENE"
steps = 3

[[parameters]]
key = "materials.mantle.yield.cohesion"
values = [0.1, 100.0]

[[parameters]]
key = "materials.mantle.shear_modulus"
values = [10.0, 1e4]

[map]
classify = "lid-regimes"
"#;

fn write_four(dir: &Path) -> PathBuf {
    let spec = dir.join("four.toml");
    let scene = root().join("scenes/lid-regimes.toml");
    std::fs::write(&spec, FOUR.replace("SCENE", &scene.display().to_string())).unwrap();
    spec
}

fn sweep(spec: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(EXE)
        .arg("sweep")
        .arg(spec)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn ok(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "exit {:?}: {err}", o.status.code());
    err
}

/// The error of a sweep file's text: (line, field, message).
fn error_of(text: &str) -> (Option<usize>, Option<String>, String) {
    // A path in sweeps/, so `../scenes/…` resolves as in a shipped sweep.
    let path = root().join("sweeps/bad.toml");
    match SweepSpec::from_text(&path, text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(Error::Scene { location, message }) => {
            assert_eq!(location.file, path);
            (location.line, location.field, message)
        }
        Err(e) => panic!("not a located error: {e}"),
    }
}

const GOOD: &str = r#"scene = "../scenes/lid-regimes.toml"
steps = 3
[[parameters]]
key = "materials.mantle.yield.cohesion"
values = [0.1, 100.0]
"#;

/// Each bad field is named with its line; the good file is accepted.
#[test]
fn spec_errors_name_file_line_and_field() {
    let path = root().join("sweeps/bad.toml");
    assert_eq!(SweepSpec::from_text(&path, GOOD).unwrap().cells().len(), 2);
    let cases: &[(&str, usize, &str, &str)] = &[
        (
            "scene = \"../scenes/lid-regimes.toml\"\nstep = 3\n",
            2,
            "step",
            "unknown field",
        ),
        (&GOOD.replace("steps = 3", "steps = 0"), 2, "steps", "positive integer"),
        (
            &GOOD.replace("lid-regimes.toml", "no-such.toml"),
            1,
            "scene",
            "no scene file",
        ),
        (
            &GOOD.replace("values = [0.1, 100.0]", "values = []"),
            5,
            "parameters.0.values",
            "non-empty",
        ),
        (&GOOD.replace("key =", "kee ="), 4, "parameters.0.kee", "unknown field"),
        (
            &format!("{GOOD}[map]\nrows = \"mesh.nx\"\n"),
            7,
            "map.rows",
            "not one of the swept keys",
        ),
        (
            &format!(
                "{}[[parameters]]\nkey = \"mesh.nx\"\nvalues = [8, 16, 32]\n",
                GOOD.replace("steps = 3", "steps = 3\nmode = \"list\"")
            ),
            9,
            "parameters.1.values",
            "3 values here, 2",
        ),
        (
            &GOOD.replace("steps = 3", "steps = 3\nmode = \"zip\""),
            3,
            "mode",
            "\"grid\" or \"list\"",
        ),
        // The scene refuses a negative yield stress: named at the value.
        (
            &GOOD.replace("100.0]", "\n  -1.0]"),
            6,
            "parameters.0.values.1",
            "cell 1",
        ),
        (&GOOD.replace("steps = 3", "steps = \"3"), 2, "", ""),
    ];
    for (text, line, field, words) in cases {
        let (l, f, m) = error_of(text);
        println!("{l:?} {f:?}: {m}");
        assert_eq!(l, Some(*line), "{text}\n{m}");
        assert_eq!(f.as_deref().unwrap_or(""), *field, "{text}\n{m}");
        assert!(m.contains(words), "{m}");
    }
    // The command line: exit status 2, the file and line in the message.
    let dir = temp("errors");
    let spec = dir.join("bad.toml");
    std::fs::write(
        &spec,
        GOOD.replace("steps = 3", "steps = -1")
            .replace("..", &root().display().to_string()),
    )
    .unwrap();
    let run = sweep(&spec, &dir.join("out"), &[]);
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains(&format!("{}:2:9 (field `steps`)", spec.display())),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The shipped lid-regime sweep is the map of `vepic stability
/// --lid-regimes`: the same 7 × 4 cells in the same order, 600 steps each.
#[test]
fn shipped_lid_sweep_is_the_stability_map() {
    let spec = SweepSpec::load(&root().join("sweeps/lid-regimes.toml")).unwrap();
    assert_eq!(spec.steps, Some(vepic::stability::LID_STEPS));
    assert_eq!(spec.map.classify, vepic::sweep::Classify::LidRegimes);
    let (cohesions, moduli) = vepic::stability::lid_grid(false);
    let cells = spec.cells();
    assert_eq!(cells.len(), cohesions.len() * moduli.len());
    for (cell, (c, mu)) in cells
        .iter()
        .zip(cohesions.iter().flat_map(|c| moduli.iter().map(move |m| (c, m))))
    {
        let v = spec.values(cell);
        assert_eq!(v[0].parse::<f64>().unwrap(), *c);
        assert_eq!(v[1].parse::<f64>().unwrap(), *mu);
    }
}

/// The fields of a CSV's last row by column name, wall times left out.
fn last_row(csv: &str) -> Vec<(String, String)> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let last: Vec<&str> = lines.last().unwrap().split(',').collect();
    header
        .iter()
        .zip(last)
        .filter(|(h, _)| {
            **h != "wall_s"
                && !vepic::timing::Stage::ALL
                    .iter()
                    .any(|s| format!("{}_s", s.name()) == **h)
        })
        .map(|(h, v)| (h.to_string(), v.to_string()))
        .collect()
}

/// The merged CSV's rows as (column, field) pairs in order.
fn merged(path: &Path) -> Vec<Vec<(String, String)>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_string).collect();
    lines
        .map(|l| header.iter().cloned().zip(l.split(',').map(str::to_string)).collect())
        .collect()
}

/// The first field of a merged row named `name`.
fn get<'a>(row: &'a [(String, String)], name: &str) -> &'a str {
    row.iter().find(|(h, _)| h == name).map_or("", |(_, v)| v.as_str())
}

/// A 4-cell sweep, 2 cells at a time with one thread each, merges to the
/// four runs made one by one with `vepic run --set … --csv` (every thread
/// of the machine each): each row's last-step fields equal the single
/// run's last CSV row field for field (the runs are deterministic, so the
/// text is identical), and its lid-regime columns equal
/// `stability::run_lid_cell`'s for the same cell, in process (mean
/// mobility to the CSV's 5 digits; measured: equal strings). Then the
/// sweep is resumed: cells with a record are not run again (their records
/// untouched), a cell whose run was cut off (a `.part` CSV, no record) is
/// run, and the merged file is the same; a changed step count runs every
/// cell again.
#[test]
fn four_cells_merge_to_the_single_runs_and_resume() {
    let dir = temp("four");
    let spec = write_four(&dir);
    let out = dir.join("out");
    ok(&sweep(&spec, &out, &["--jobs", "2"]));
    let rows = merged(&out.join("results.csv"));
    assert_eq!(rows.len(), 4);
    let cells = [("0.1", "10.0"), ("0.1", "1e4"), ("100.0", "10.0"), ("100.0", "1e4")];
    for (k, (c, mu)) in cells.iter().enumerate() {
        let row = &rows[k];
        assert_eq!(get(row, "cell"), k.to_string());
        assert_eq!(get(row, "materials.mantle.yield.cohesion"), *c);
        assert_eq!(get(row, "materials.mantle.shear_modulus"), *mu);
        assert_eq!(get(row, "status"), "stable");
        let csv = dir.join(format!("single-{k}.csv"));
        let single = Command::new(EXE)
            .arg("run")
            .arg(root().join("scenes/lid-regimes.toml"))
            .args(["--set", &format!("materials.mantle.yield.cohesion={c}")])
            .args(["--set", &format!("materials.mantle.shear_modulus={mu}")])
            .args(["--steps", "3", "-q", "--csv"])
            .arg(&csv)
            .output()
            .unwrap();
        ok(&single);
        let fields = last_row(&std::fs::read_to_string(&csv).unwrap());
        assert!(fields.len() > 20, "{fields:?}");
        // The last-row columns run from `step` to before `message`, in order.
        let from = row.iter().position(|(h, _)| h == "step").unwrap();
        assert_eq!(&row[from..row.len() - 1], &fields[..], "cell {k}");
        let lid = vepic::stability::run_lid_cell(c.parse().unwrap(), mu.parse().unwrap(), 3);
        assert_eq!(lid.status, "stable");
        assert_eq!(get(row, "regime"), lid.regime, "cell {k}");
        let (mean, _, _) = lid.mobility.unwrap();
        let swept: f64 = get(row, "mobility_mean").parse().unwrap();
        assert!((swept / mean - 1.0).abs() < 5e-5, "cell {k}: {swept} against {mean}");
    }
    let map = std::fs::read_to_string(out.join("map.md")).unwrap();
    assert!(
        map.contains("| materials.mantle.yield.cohesion \\ materials.mantle.shear_modulus | 10.0 | 1e4 |"),
        "{map}"
    );
    assert_eq!(
        map.lines()
            .filter(|l| l.starts_with("| 0.1 |") || l.starts_with("| 100.0 |"))
            .count(),
        2
    );

    // Resume: cell 3 cut off mid-run, the others finished.
    let before = std::fs::read(out.join("results.csv")).unwrap();
    let records: Vec<(Vec<u8>, std::time::SystemTime)> = (0..3)
        .map(|k| {
            let p = out.join(format!("cells/{k:04}/cell.toml"));
            (
                std::fs::read(&p).unwrap(),
                std::fs::metadata(&p).unwrap().modified().unwrap(),
            )
        })
        .collect();
    let cut = out.join("cells/0003");
    std::fs::remove_file(cut.join("cell.toml")).unwrap();
    std::fs::rename(cut.join("steps.csv"), cut.join("steps.csv.part")).unwrap();
    std::fs::write(cut.join("steps.csv.part"), "step,time\n1,").unwrap();
    let err = ok(&sweep(&spec, &out, &[]));
    assert!(err.contains("3 of 4 cells finished already"), "{err}");
    assert!(err.contains("running 1 cells"), "{err}");
    for (k, (bytes, time)) in records.iter().enumerate() {
        let p = out.join(format!("cells/{k:04}/cell.toml"));
        assert_eq!(&std::fs::read(&p).unwrap(), bytes, "cell {k} was run again");
        assert_eq!(
            std::fs::metadata(&p).unwrap().modified().unwrap(),
            *time,
            "cell {k} was run again"
        );
    }
    assert!(!cut.join("steps.csv.part").exists());
    assert_eq!(std::fs::read(out.join("results.csv")).unwrap(), before);
    // Nothing left to run: merged again, identical.
    let err = ok(&sweep(&spec, &out, &[]));
    assert!(err.contains("4 of 4 cells finished already"), "{err}");
    assert_eq!(std::fs::read(out.join("results.csv")).unwrap(), before);
    // Other steps: another run of every cell.
    let err = ok(&sweep(&spec, &out, &["--steps", "2"]));
    assert!(err.contains("running 4 cells"), "{err}");
    assert!(merged(&out.join("results.csv")).iter().all(|r| get(r, "step") == "2"));
    std::fs::remove_dir_all(&dir).ok();
}

/// A stand-in for `sbatch --parsable --wait SCRIPT`: prints a job id, then
/// runs the script once per index of its `#SBATCH --array=` list, one after
/// the other, with SLURM_ARRAY_TASK_ID set (what Slurm does in parallel).
const FAKE_SBATCH: &str = r#"#!/bin/bash
script="${@: -1}"
echo "$script" >> "$(dirname "$0")/submitted"
array=$(sed -n 's/^#SBATCH --array=//p' "$script")
echo 4242
for part in ${array//,/ }; do
    case "$part" in
        *-*) seq "${part%-*}" "${part#*-}" ;;
        *) echo "$part" ;;
    esac
done | while read -r i; do
    SLURM_ARRAY_TASK_ID=$i SLURM_CPUS_PER_TASK=1 bash "$script" > "$(dirname "$0")/task-$i.out" 2>&1
done
"#;

/// The Slurm executor's job script and collection without a cluster: with
/// cells 0 and 2 finished, `--slurm` submits an array of the other two only
/// (`--array=1,3`), with the options passed through, and the merged file
/// equals the local executor's.
#[test]
fn slurm_script_runs_the_unfinished_cells() {
    let dir = temp("fake-slurm");
    let spec = write_four(&dir);
    let local = dir.join("local");
    ok(&sweep(&spec, &local, &["--jobs", "1"]));
    let out = dir.join("slurm");
    ok(&sweep(&spec, &out, &["--jobs", "1"]));
    for k in [1, 3] {
        std::fs::remove_file(out.join(format!("cells/{k:04}/cell.toml"))).unwrap();
    }
    let fake = dir.join("bin");
    std::fs::create_dir_all(&fake).unwrap();
    let sbatch = fake.join("sbatch");
    std::fs::write(&sbatch, FAKE_SBATCH).unwrap();
    std::fs::set_permissions(&sbatch, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let run = Command::new(EXE)
        .arg("sweep")
        .arg(&spec)
        .arg("--out")
        .arg(&out)
        .args([
            "--slurm",
            "--partition",
            "short",
            "--time",
            "00:05:00",
            "--sbatch-arg=--account=geo",
        ])
        .env("VEPIC_SBATCH", &sbatch)
        .output()
        .unwrap();
    let err = ok(&run);
    assert!(err.contains("job 4242 ended"), "{err}");
    let script = std::fs::read_to_string(out.join("sweep.sbatch")).unwrap();
    println!("{script}");
    for line in [
        "#SBATCH --array=1,3",
        "#SBATCH --partition=short",
        "#SBATCH --time=00:05:00",
        "#SBATCH --account=geo",
        "#SBATCH --cpus-per-task=1",
    ] {
        assert!(script.lines().any(|l| l == line), "no `{line}` in\n{script}");
    }
    assert!(script.contains("--cell \"$SLURM_ARRAY_TASK_ID\""), "{script}");
    assert_eq!(
        std::fs::read(out.join("results.csv")).unwrap(),
        std::fs::read(local.join("results.csv")).unwrap()
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Whether this host's Slurm answers with a usable node; else why not.
fn slurm_here() -> Result<(), String> {
    let sinfo = Command::new("sinfo").args(["-h", "-N", "-o", "%t"]).output();
    match sinfo {
        Err(e) => Err(format!("no sinfo ({e})")),
        Ok(o) if !o.status.success() => Err(format!("sinfo fails: {}", String::from_utf8_lossy(&o.stderr).trim())),
        Ok(o) => {
            let states = String::from_utf8_lossy(&o.stdout).into_owned();
            if states.lines().any(|s| ["idle", "mix", "alloc"].contains(&s.trim())) {
                Ok(())
            } else {
                Err(format!("no node is up (sinfo: {})", states.trim()))
            }
        }
    }
}

/// The 4-cell sweep through a real Slurm (scripts/slurm-localhost's
/// single node, which the README's test command starts): one job array,
/// waited for, its merged file identical to the local executor's. Skipped,
/// saying why, where no Slurm answers (scripts/slurm-localhost's reason is
/// in VEPIC_SLURM_SKIP).
#[test]
fn slurm_sweep_equals_local() {
    if let Err(why) = slurm_here() {
        let reason = std::env::var("VEPIC_SLURM_SKIP").unwrap_or_default();
        println!("SKIPPED slurm_sweep_equals_local: Slurm cannot be used here: {why}. {reason}");
        eprintln!("SKIPPED slurm_sweep_equals_local: Slurm cannot be used here: {why}. {reason}");
        return;
    }
    let dir = temp("slurm");
    let spec = write_four(&dir);
    let local = dir.join("local");
    ok(&sweep(&spec, &local, &["--jobs", "2"]));
    let out = dir.join("slurm");
    let err = ok(&sweep(&spec, &out, &["--slurm", "--time", "00:10:00"]));
    println!("{err}");
    let script = std::fs::read_to_string(out.join("sweep.sbatch")).unwrap();
    assert!(script.lines().any(|l| l == "#SBATCH --array=0-3"), "{script}");
    for k in 0..4 {
        assert!(
            out.join(format!("cells/slurm-{k}.out")).is_file(),
            "no output of task {k}"
        );
    }
    assert_eq!(
        std::fs::read(out.join("results.csv")).unwrap(),
        std::fs::read(local.join("results.csv")).unwrap()
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `vepic stability --lid-regimes` runs its map as a sweep: its
/// lid-regimes.csv equals the map run in this process cell by cell
/// (`stability::lid_map`, the same formatting), field for field but the
/// wall time; run again, it finds every cell finished.
#[test]
fn stability_lid_map_is_a_sweep() {
    let dir = temp("stability");
    let run = || {
        Command::new(EXE)
            .args(["stability", "--lid-regimes", "--quick", "--steps", "3", "--out"])
            .arg(&dir)
            .output()
            .unwrap()
    };
    ok(&run());
    let fields = |csv: &str| -> Vec<Vec<String>> {
        csv.lines()
            .map(|l| {
                let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
                f.remove(10); // wall_s
                f
            })
            .collect()
    };
    let swept = std::fs::read_to_string(dir.join("lid-regimes.csv")).unwrap();
    let in_process = vepic::stability::lid_csv(&vepic::stability::lid_map(true, 3, |_| {}));
    assert_eq!(fields(&swept), fields(&in_process));
    let err = ok(&run());
    assert!(err.contains("6 of 6 cells finished already"), "{err}");
    assert_eq!(std::fs::read_to_string(dir.join("lid-regimes.csv")).unwrap(), swept);
    std::fs::remove_dir_all(&dir).ok();
}
