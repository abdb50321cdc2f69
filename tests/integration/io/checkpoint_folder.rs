//! A checkpoint folder holds one run: locked while the run writes there,
//! another run's files (or a file named like a checkpoint) refused unless
//! `--overwrite`; and what `--set` a resume may give.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::scene_path;
use vepic::checkpoint::file_name;

fn vepic() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vepic"))
}

/// A fresh folder for one test.
fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("vepic-ckfolder-{}", std::process::id()))
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ok(out: Output) {
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Exit status 2 with a message; returns the message.
fn refused(out: Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{what}: {err}");
    assert!(!err.contains("panicked") && err.contains("error:"), "{what}: {err}");
    err
}

/// `vepic run SCENE -q --steps N --checkpoint-every 2 --checkpoint-dir DIR` and more.
fn run_into(scene: &str, steps: u64, dir: &Path, extra: &[&str]) -> Output {
    vepic()
        .arg("run")
        .arg(scene_path(scene))
        .args([
            "-q",
            "--steps",
            &steps.to_string(),
            "--checkpoint-every",
            "2",
            "--checkpoint-dir",
        ])
        .arg(dir)
        .args(extra)
        .output()
        .unwrap()
}

/// `vepic run --resume FILE -q --steps N --checkpoint-every 2 --checkpoint-dir DIR` and more.
fn resume_into(file: &Path, steps: u64, dir: &Path, extra: &[&str]) -> Output {
    vepic()
        .args([
            "run",
            "-q",
            "--steps",
            &steps.to_string(),
            "--checkpoint-every",
            "2",
            "--checkpoint-dir",
        ])
        .arg(dir)
        .arg("--resume")
        .arg(file)
        .args(extra)
        .output()
        .unwrap()
}

/// The folder's files but the lock (which holds its last holder's
/// process id), each with its length and an FNV-1a hash of its bytes.
fn contents(dir: &Path) -> Vec<(String, usize, u64)> {
    let fnv = |b: &[u8]| {
        b.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| {
            (h ^ x as u64).wrapping_mul(0x100_0000_01b3)
        })
    };
    let mut files: Vec<(String, usize, u64)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_type().unwrap().is_file())
        .filter(|e| e.file_name() != vepic::checkpoint::folder::LOCK_NAME)
        .map(|e| {
            let bytes = std::fs::read(e.path()).unwrap();
            (e.file_name().to_string_lossy().into_owned(), bytes.len(), fnv(&bytes))
        })
        .collect();
    files.sort();
    files
}

/// Another scene into the folder, a resume with a changed `--set` into the
/// folder holding the original run's later checkpoints, and a run with
/// another `--until` are refused (status 2) naming the first file, every
/// byte kept; the same run again, and the same resume without the change,
/// write their own checkpoints again; `--overwrite` deletes the other
/// run's files and writes its own.
#[test]
fn checkpoint_folder_refuses_another_runs_files() {
    let dir = tmp("another");
    ok(run_into("stress-buildup.toml", 6, &dir, &[]));
    let before = contents(&dir);
    let names: Vec<&str> = before.iter().map(|(n, _, _)| n.as_str()).collect();
    assert!(names.contains(&file_name(6).as_str()), "{names:?}");

    let err = refused(run_into("maxwell-shear.toml", 6, &dir, &[]), "another scene");
    assert!(err.contains(&file_name(2)) && err.contains("another scene"), "{err}");
    assert!(err.contains("--overwrite"), "{err}");
    let err = refused(run_into("stress-buildup.toml", 6, &dir, &["--until", "0.2"]), "--until");
    assert!(err.contains("another --until"), "{err}");
    let from = dir.join(file_name(2));
    let err = refused(
        resume_into(&from, 6, &dir, &["--set", "time.courant=0.2"]),
        "resume with a changed --set",
    );
    assert!(err.contains(&file_name(4)), "{err}");
    assert_eq!(contents(&dir), before, "the refused runs changed the folder");

    ok(run_into("stress-buildup.toml", 6, &dir, &[]));
    ok(resume_into(&from, 6, &dir, &[]));
    assert_eq!(contents(&dir), before, "the run's own checkpoints, written again");

    // The changed resume into a folder of its own, and after the last
    // checkpoint (nothing of the original's after its start) into this one.
    ok(resume_into(
        &from,
        6,
        &tmp("another-resumed"),
        &["--set", "time.courant=0.2"],
    ));
    ok(resume_into(
        &dir.join(file_name(6)),
        8,
        &dir,
        &["--set", "time.courant=0.2"],
    ));

    let out = run_into("maxwell-shear.toml", 2, &dir, &["--overwrite"]);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    ok(out);
    let left: Vec<String> = contents(&dir).into_iter().map(|(n, _, _)| n).collect();
    assert!(err.contains("deleted 4 files"), "{err}");
    assert!(
        left.contains(&file_name(2)) && !left.contains(&file_name(4)),
        "{left:?}"
    );
}

/// A file under a checkpoint's name that is no checkpoint (a CSV), in the
/// folder or given as `--csv`/`--profiles` there, is refused and kept.
#[test]
fn checkpoint_folder_keeps_a_csv_named_like_a_checkpoint() {
    let dir = tmp("csv");
    let csv = dir.join(file_name(4));
    std::fs::write(&csv, "step,time\n1,0.5\n").unwrap();
    let err = refused(run_into("stress-buildup.toml", 6, &dir, &[]), "a CSV in the folder");
    assert!(err.contains(&file_name(4)) && err.contains("not a checkpoint"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "step,time\n1,0.5\n");
    for flag in ["--csv", "--profiles"] {
        let named = dir.join(file_name(9));
        let err = refused(
            run_into("stress-buildup.toml", 2, &dir, &[flag, named.to_str().unwrap()]),
            flag,
        );
        assert!(err.contains(flag) && err.contains("checkpoint's name"), "{err}");
        assert!(!named.exists());
    }
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "step,time\n1,0.5\n");
}

/// A second run into a folder that a running one holds is refused naming
/// that run's process; once that run is killed (SIGKILL: no cleanup) its
/// lock is gone with it, and the next run writes there.
#[test]
fn checkpoint_folder_is_locked_while_a_run_writes() {
    let dir = tmp("lock");
    let long = [
        "--set",
        "time.dt_max=1e-9",
        "--set",
        "mesh.nx=32",
        "--set",
        "mesh.nz=32",
    ];
    let mut child = vepic()
        .arg("run")
        .arg(scene_path("stress-buildup.toml"))
        .args([
            "-q",
            "--steps",
            "1000000",
            "--checkpoint-every",
            "1000000",
            "--checkpoint-dir",
        ])
        .arg(&dir)
        .args(long)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let lock = dir.join(vepic::checkpoint::folder::LOCK_NAME);
    let pid = child.id().to_string();
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&lock).map_or(true, |t| t.trim() != pid) {
        assert!(t0.elapsed().as_secs() < 60, "the run took no lock");
        assert!(child.try_wait().unwrap().is_none(), "the run ended by itself");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let err = refused(run_into("stress-buildup.toml", 2, &dir, &long), "a second run");
    assert!(err.contains(&format!("process {pid}")), "{err}");
    child.kill().unwrap();
    child.wait().unwrap();
    ok(run_into("stress-buildup.toml", 2, &dir, &long));
    assert!(dir.join(file_name(2)).exists());
}

/// A resume may change the time control and the solver; the Rayleigh
/// number, a fixed temperature, the initial temperature, a boundary, the
/// gravity, the mesh and the steady-state stop are refused (status 2)
/// naming the field, before any step.
#[test]
fn checkpoint_resume_set_table() {
    let dir = tmp("table");
    let small = ["--set", "mesh.nx=8", "--set", "mesh.nz=8"];
    ok(run_into("blankenbach-1a.toml", 2, &dir, &small));
    let ck = dir.join(file_name(2));
    let resume = |set: &str| {
        vepic()
            .args(["run", "-q", "--steps", "3", "--resume"])
            .arg(&ck)
            .args(["--set", set])
            .output()
            .unwrap()
    };
    for set in [
        "temperature.rayleigh=1e6",
        "temperature.top=0.5",
        "temperature.initial=\"1 - z\"",
        "boundary.top=\"no_slip\"",
        "physics.gravity=[0, 1]",
        "mesh.nx=16",
        "time.steady.rate=1.0",
        "time={ courant = 0.1 }",
    ] {
        let field = set.split_once('=').unwrap().0;
        let err = refused(resume(set), set);
        assert!(
            err.contains(&format!("field `{field}`")) && err.contains(&file_name(2)),
            "{set}: {err}"
        );
        assert!(!err.contains("factorisation"), "{set}: {err}");
    }
    for set in [
        "time.dt_max=1e-4",
        "time.courant=0.3",
        "solver.divergence_tolerance=1e-6",
        "title=\"renamed\"",
    ] {
        ok(resume(set));
    }
}

/// A checkpoint whose checksums match but whose particles have a local
/// coordinate outside [−1, 1] or a weight larger than the box (values
/// that passed the reader and failed the next solve, "not positive
/// definite") is refused naming the entry.
#[test]
fn checkpoint_local_coordinates_and_weights_are_validated() {
    let dir = tmp("local");
    ok(run_into("stress-buildup.toml", 2, &dir, &[]));
    let good = vepic::checkpoint::Checkpoint::read(&dir.join(file_name(2))).unwrap();
    type Change = fn(&mut vepic::checkpoint::Checkpoint);
    let cases: [(&str, Change); 4] = [
        ("particles/xi", |c| c.state.swarm.xi[7] = -1e308),
        ("particles/eta", |c| c.state.swarm.eta[3] = 1.5),
        ("particles/weight", |c| c.state.swarm.weight[5] = 1e20),
        ("particles/weight", |c| c.state.swarm.weight[0] = -1e-3),
    ];
    for (entry, change) in cases {
        let mut ck = good.clone();
        change(&mut ck);
        let bad = dir.join("bad.npz");
        ck.write(&bad).unwrap();
        let out = vepic()
            .args(["run", "-q", "--steps", "3", "--resume"])
            .arg(&bad)
            .output()
            .unwrap();
        let err = refused(out, entry);
        assert!(
            err.contains(&format!("`{entry}`")) && err.contains("bad.npz"),
            "{entry}: {err}"
        );
    }
}
