//! Checkpoints (`run --checkpoint-every`, `run --resume`): exact restart,
//! safe writes, refused files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::{scene_path, terminate_after_three_steps};
use vepic::checkpoint::{Checkpoint, file_name};

fn vepic() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vepic"))
}

/// A fresh folder for one test.
fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("vepic-ckpt-{}", std::process::id()))
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Exit status 2 with a message; returns the message.
fn refused(out: Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{what}: {err}");
    assert!(!err.contains("panicked"), "{what}: {err}");
    assert!(err.contains("error:"), "{what}: {err}");
    err
}

/// The CSV's header and rows without the wall-time columns (`wall_s`, `*_s`).
fn rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let keep: Vec<bool> = header.iter().map(|c| !c.ends_with("_s")).collect();
    let pick = |v: Vec<String>| v.into_iter().zip(&keep).filter(|(_, k)| **k).map(|(c, _)| c).collect();
    let rows = lines.map(|l| pick(l.split(',').map(String::from).collect())).collect();
    (pick(header), rows)
}

/// A run of 2n steps, and one of n steps resumed from its checkpoint for n
/// more, give the same CSV rows to the last digit.
fn exact_restart(name: &str, scene: &str, set: &[&str], n: u64) {
    let dir = tmp(name);
    let set: Vec<String> = set.iter().flat_map(|s| ["--set".to_string(), s.to_string()]).collect();
    let full = dir.join("full.csv");
    ok(vepic()
        .arg("run")
        .arg(scene_path(scene))
        .args(&set)
        .args(["-q", "--steps", &(2 * n).to_string(), "--csv"])
        .arg(&full)
        .output()
        .unwrap());
    let first = dir.join("first.csv");
    let ckdir = dir.join("ck");
    ok(vepic()
        .arg("run")
        .arg(scene_path(scene))
        .args(&set)
        .args([
            "-q",
            "--steps",
            &n.to_string(),
            "--checkpoint-every",
            &n.to_string(),
            "--checkpoint-dir",
        ])
        .arg(&ckdir)
        .arg("--csv")
        .arg(&first)
        .output()
        .unwrap());
    let ck = ckdir.join(file_name(n));
    assert!(ck.exists(), "no {}", ck.display());
    let second = dir.join("second.csv");
    ok(vepic()
        .args(["run", "-q", "--steps", &(2 * n).to_string(), "--resume"])
        .arg(&ck)
        .arg("--csv")
        .arg(&second)
        .output()
        .unwrap());
    let (h_full, mut r_full) = rows(&full);
    let (h_first, mut r_first) = rows(&first);
    let (h_second, mut r_second) = rows(&second);
    // A viscous scene's CSV ends with the end time's row (dt 0): the whole
    // run's and the resumed one's are the same state; the first part's is
    // the state the resumed run starts from (its first row, but its own
    // solve, so its solver counts are not compared).
    let dt = h_full.iter().position(|c| c == "dt").unwrap();
    let end_row = |r: &mut Vec<Vec<String>>| r.pop_if(|row| row[dt].parse::<f64>() == Ok(0.0));
    let ends = (end_row(&mut r_full), end_row(&mut r_first), end_row(&mut r_second));
    assert_eq!(ends.0, ends.2, "{name}: the end time's row after the restart");
    assert_eq!(
        ends.0.is_some(),
        ends.1.is_some(),
        "{name}: an end row in one part only"
    );
    assert_eq!(h_full, h_first);
    assert_eq!(h_full, h_second);
    assert_eq!(r_full.len() as u64, 2 * n);
    assert_eq!(r_first[..], r_full[..n as usize], "{name}: the first n steps");
    assert_eq!(r_second.len() as u64, n);
    for (k, (a, b)) in r_full[n as usize..].iter().zip(&r_second).enumerate() {
        let diff: Vec<&String> = h_full
            .iter()
            .zip(a.iter().zip(b))
            .filter(|(_, (x, y))| x != y)
            .map(|(c, _)| c)
            .collect();
        assert!(
            diff.is_empty(),
            "{name}: step {} differs after the restart in {diff:?}",
            n + 1 + k as u64
        );
    }
}

/// Visco-elastic, walls moving (the mesh compresses), stress history.
#[test]
fn checkpoint_restart_is_exact_viscoelastic() {
    exact_restart(
        "ve",
        "compression-viscoelastic.toml",
        &["mesh.nx=16", "mesh.nz=16", "particles.per_cell=9"],
        6,
    );
}

/// Visco-plastic: the nonlinear loop's extrapolation from the previous solution, yield scales.
#[test]
fn checkpoint_restart_is_exact_plastic() {
    exact_restart(
        "plastic",
        "shear-bands.toml",
        &["mesh.nx=32", "mesh.nz=8", "time.end=1.0"],
        6,
    );
}

/// Thermal convection: the nodal temperature, the steady-state counters.
#[test]
fn checkpoint_restart_is_exact_thermal() {
    exact_restart("thermal", "blankenbach-1a.toml", &["mesh.nx=16", "mesh.nz=16"], 10);
}

/// Free surface with stabilisation: the topography and the stabilisation step.
#[test]
fn checkpoint_restart_is_exact_free_surface() {
    exact_restart("surface", "plate-flexure.toml", &["mesh.nx=32", "mesh.nz=16"], 4);
}

/// A viscous free surface: the BDF2 step's second point (the last step's
/// topography and length).
#[test]
fn checkpoint_restart_is_exact_free_surface_bdf2() {
    exact_restart(
        "relaxation",
        "crameri-relaxation.toml",
        &["mesh.nx=28", "mesh.nz=14"],
        6,
    );
}

/// One small checkpoint to damage.
fn small_checkpoint(dir: &Path) -> PathBuf {
    ok(vepic()
        .arg("run")
        .arg(scene_path("stress-buildup.toml"))
        .args(["-q", "--steps", "2", "--checkpoint-every", "2", "--checkpoint-dir"])
        .arg(dir)
        .output()
        .unwrap());
    dir.join(file_name(2))
}

fn resume(file: &Path, extra: &[&str]) -> Output {
    vepic()
        .args(["run", "-q", "--steps", "3", "--resume"])
        .arg(file)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn checkpoint_bad_files_are_refused() {
    let dir = tmp("bad");
    let good = small_checkpoint(&dir);
    let bytes = std::fs::read(&good).unwrap();
    ok(resume(&good, &[]));

    let truncated = dir.join("truncated.npz");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let err = refused(resume(&truncated, &[]), "truncated");
    assert!(err.contains("truncated"), "{err}");

    // One byte of array data flipped: the entry's CRC-32 no longer matches.
    // The byte lies in the data of the longest array, half-way between its
    // `.npy` magic and the next one (a byte of a zip header, such as its
    // modification time, is not covered by a CRC).
    let corrupted = dir.join("corrupted.npz");
    let mut bad = bytes.clone();
    let magic = b"\x93NUMPY";
    let starts: Vec<usize> = (0..bytes.len() - magic.len())
        .filter(|&i| &bytes[i..i + magic.len()] == magic)
        .collect();
    let (from, to) = starts
        .windows(2)
        .map(|w| (w[0], w[1]))
        .max_by_key(|(a, b)| b - a)
        .expect("arrays in the checkpoint");
    let at = (from + to) / 2;
    bad[at] ^= 0x40;
    std::fs::write(&corrupted, &bad).unwrap();
    let err = refused(resume(&corrupted, &[]), "corrupted");
    assert!(err.contains("damaged"), "{err}");

    let foreign = dir.join("foreign.npz");
    std::fs::write(&foreign, "step,time\n1,0.5\n").unwrap();
    let err = refused(resume(&foreign, &[]), "foreign");
    assert!(err.contains("not a readable vepic checkpoint"), "{err}");

    let mut ck = Checkpoint::read(&good).unwrap();
    ck.meta.version = "0.0.1-elsewhere".into();
    let other = dir.join("other-version.npz");
    ck.write(&other).unwrap();
    let err = refused(resume(&other, &[]), "version");
    assert!(err.contains("0.0.1-elsewhere"), "{err}");

    // A pressure history with more points than the extrapolation keeps, or
    // with times that do not increase, is refused as damaged (it would
    // switch the extrapolation off for the rest of the run, or mislead it).
    for times in [vec![0.1, 0.2, 0.3, 0.4], vec![0.1, 0.3, 0.2], vec![0.1, f64::NAN]] {
        let mut ck = Checkpoint::read(&good).unwrap();
        let n = ck.state.solution.pressure.len();
        ck.state.pressure_history.points = times.iter().map(|&t| (t, vec![0.0; n])).collect();
        ck.meta.pressure_history_times = times.clone();
        let bad_history = dir.join("bad-history.npz");
        ck.write(&bad_history).unwrap();
        let err = refused(resume(&bad_history, &[]), "pressure history");
        assert!(err.contains("damaged") && err.contains("pressure history"), "{err}");
    }

    // Checkpoints of the formats before this one (1: without the solver's
    // factor state; 2: without the count of CG solves its factor served;
    // 3: without the pressure history) are refused for their format, not as
    // damaged.
    for format in 1..vepic::checkpoint::FORMAT {
        let mut ck = Checkpoint::read(&good).unwrap();
        ck.meta.format = format;
        let old = dir.join(format!("format-{format}.npz"));
        ck.write(&old).unwrap();
        let err = refused(resume(&old, &[]), "format");
        assert!(err.contains(&format!("checkpoint format {format}")), "{err}");
    }

    let missing = dir.join("missing.npz");
    refused(resume(&missing, &[]), "missing");
}

#[test]
fn checkpoint_bad_arguments_are_refused() {
    let dir = tmp("args");
    let good = small_checkpoint(&dir);
    // Overrides that keep the layout are fine; the mesh or a material are not.
    ok(resume(&good, &["--set", "time.courant=0.4"]));
    let err = refused(resume(&good, &["--set", "mesh.nx=4"]), "mesh override");
    assert!(err.contains("mesh"), "{err}");
    let err = refused(
        resume(&good, &["--set", "materials.body.viscosity=2.0"]),
        "material override",
    );
    assert!(err.contains("materials."), "{err}");
    // A scene as well as --resume: clap's usage error (status 2).
    let out = vepic()
        .arg("run")
        .arg(scene_path("stress-buildup.toml"))
        .arg("--resume")
        .arg(&good)
        .output()
        .unwrap();
    refused_usage(out);
    // An unwritable folder: a file where the folder should be.
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let out = vepic()
        .arg("run")
        .arg(scene_path("stress-buildup.toml"))
        .args(["-q", "--steps", "2", "--checkpoint-every", "1", "--checkpoint-dir"])
        .arg(&file)
        .output()
        .unwrap();
    let err = refused(out, "a file as the folder");
    assert!(err.contains("--checkpoint-dir"), "{err}");
    let out = vepic()
        .arg("run")
        .arg(scene_path("stress-buildup.toml"))
        .args(["-q", "--steps", "2", "--checkpoint-every", "1", "--checkpoint-dir"])
        .arg(file.join("below"))
        .output()
        .unwrap();
    refused(out, "a folder under a file");
}

fn refused_usage(out: Output) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--resume"), "{err}");
}

/// A run killed (SIGKILL) while it writes checkpoints leaves only complete
/// ones under the checkpoint names: every one of them reads back.
#[test]
fn checkpoint_killed_run_leaves_readable_checkpoints() {
    let dir = tmp("killed");
    let mut child = vepic()
        .arg("run")
        .arg(scene_path("stress-buildup.toml"))
        .args(["-q", "--steps", "1000000", "--set", "mesh.nx=96", "--set", "mesh.nz=96"])
        .args([
            "--set",
            "time.dt_max=1e-9",
            "--checkpoint-every",
            "1",
            "--checkpoint-dir",
        ])
        .arg(&dir)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let names = || -> Vec<String> {
        std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect()
    };
    // Killed as soon as a write is seen under way (its temporary file is
    // there) after two complete checkpoints.
    let t0 = std::time::Instant::now();
    loop {
        let now = names();
        let done = now.iter().filter(|n| n.starts_with("checkpoint_")).count();
        if done >= 2 && now.iter().any(|n| n.ends_with(".tmp")) {
            break;
        }
        assert!(t0.elapsed().as_secs() < 120, "the run wrote no checkpoints: {now:?}");
        assert!(child.try_wait().unwrap().is_none(), "the run ended by itself");
        std::thread::sleep(std::time::Duration::from_micros(200));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let left = names();
    assert!(
        left.iter().any(|n| n.ends_with(".tmp")),
        "killed during a write: {left:?}"
    );
    let mut complete = 0;
    for name in left {
        if name.starts_with("checkpoint_") {
            complete += 1;
            let ck = Checkpoint::read(&dir.join(&name)).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(name, file_name(ck.meta.step));
        }
    }
    assert!(complete >= 2);
}

/// A run stopped by SIGTERM checkpoints its last step (between the every-N
/// ones), and the run resumes from it with the step after.
#[test]
fn checkpoint_sigterm_writes_the_last_step() {
    let dir = tmp("sigterm");
    let csv = dir.join("run.csv");
    let mut child = vepic()
        .arg("run")
        .arg(scene_path("stress-buildup.toml"))
        .args(["-q", "--steps", "1000000", "--set", "time.dt_max=1e-9"])
        .args(["--checkpoint-every", "1000000", "--checkpoint-dir"])
        .arg(&dir)
        .arg("--csv")
        .arg(&csv)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    terminate_after_three_steps(&mut child, &csv);
    assert_eq!(child.wait().unwrap().code(), Some(130));
    let last = rows(&csv).1.len() as u64;
    let ck = dir.join(file_name(last));
    assert_eq!(Checkpoint::read(&ck).unwrap().meta.step, last);
    let next = dir.join("next.csv");
    ok(vepic()
        .args(["run", "-q", "--steps", &(last + 1).to_string(), "--resume"])
        .arg(&ck)
        .arg("--csv")
        .arg(&next)
        .output()
        .unwrap());
    let (_, more) = rows(&next);
    assert_eq!(more.len(), 1);
    assert_eq!(more[0][0], (last + 1).to_string());
}

/// The checkpoint a run resumes from is never one of its outputs: not by
/// its own name, a symbolic link, a hard link or a path through `..`, and
/// not under a later step's name in `--checkpoint-dir`. Each is refused
/// (status 2) before anything is written, and the checkpoint keeps every
/// byte.
#[test]
fn checkpoint_resumed_file_is_never_overwritten() {
    let dir = tmp("own-output");
    let good = small_checkpoint(&dir);
    let bytes = std::fs::read(&good).unwrap();
    let symlink = dir.join("symlink.npz");
    std::os::unix::fs::symlink(&good, &symlink).unwrap();
    let hard = dir.join("hard.npz");
    std::fs::hard_link(&good, &hard).unwrap();
    let dotted = dir.join("..").join(dir.file_name().unwrap()).join(file_name(2));
    for alias in [&good, &symlink, &hard, &dotted] {
        for flag in ["--csv", "--profiles"] {
            let out = vepic()
                .args(["run", "-q", "--steps", "4", "--resume"])
                .arg(&good)
                .arg(flag)
                .arg(alias)
                .output()
                .unwrap();
            let err = refused(out, &format!("{flag} {}", alias.display()));
            assert!(err.contains(flag) && err.contains("checkpoint being resumed"), "{err}");
            assert!(std::fs::read(&good).unwrap() == bytes, "{flag} {}", alias.display());
        }
    }
    // Resumed by another name, the same file is the output.
    let out = vepic()
        .args(["run", "-q", "--steps", "4", "--resume"])
        .arg(&hard)
        .arg("--csv")
        .arg(&good)
        .output()
        .unwrap();
    refused(out, "resumed through a hard link");
    // Under the name of a step the resumed run writes (3), in its folder.
    let renamed = dir.join(file_name(3));
    std::fs::copy(&good, &renamed).unwrap();
    let out = vepic()
        .args([
            "run",
            "-q",
            "--steps",
            "4",
            "--checkpoint-every",
            "1",
            "--checkpoint-dir",
        ])
        .arg(&dir)
        .arg("--resume")
        .arg(&renamed)
        .output()
        .unwrap();
    let err = refused(out, "under a later step's name");
    assert!(err.contains("later step"), "{err}");
    assert!(std::fs::read(&renamed).unwrap() == bytes);
    assert!(std::fs::read(&good).unwrap() == bytes);
}

/// A FIFO given as the checkpoint is refused, naming it, without being
/// opened (an open would wait for a writer for ever).
#[test]
fn checkpoint_fifo_is_refused_without_waiting() {
    let dir = tmp("fifo");
    let fifo = dir.join("f.npz");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let mut child = vepic()
        .args(["run", "-q", "--resume"])
        .arg(&fifo)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed().as_secs() > 20 {
            child.kill().unwrap();
            panic!("the run waits on the FIFO");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let err = refused(child.wait_with_output().unwrap(), "FIFO");
    assert!(
        err.contains("f.npz") && err.contains("not a regular file") && err.contains("FIFO"),
        "{err}"
    );
    let err = refused(resume(&dir, &[]), "a folder");
    assert!(err.contains("not a regular file"), "{err}");
}

/// Checkpoints whose checksums match but whose content cannot be a run's
/// state are refused (status 2) naming the entry: a time that is NaN,
/// negative or infinite, a step beyond any run, a particle outside the box,
/// a non-finite solution or node line, decreasing node lines, yield scales
/// in a scene where nothing yields, an unknown entry, and an oversized
/// meta.toml.
#[test]
fn checkpoint_content_is_validated() {
    let dir = tmp("content");
    let good = small_checkpoint(&dir);
    let base = Checkpoint::read(&good).unwrap();
    type Damage = fn(&mut Checkpoint);
    let cases: [(&str, &str, Damage); 11] = [
        ("time nan", "`time`", |c| c.meta.time = f64::NAN),
        ("time -1", "`time`", |c| c.meta.time = -1.0),
        ("time inf", "`time`", |c| c.meta.time = f64::INFINITY),
        ("step max", "`step`", |c| c.meta.step = u64::MAX),
        ("particle far", "particles/x", |c| c.state.swarm.x[0] = 1e308),
        ("velocity nan", "solution/velocity", |c| {
            c.state.solution.velocity[3] = f64::NAN
        }),
        ("pressure inf", "solution/pressure", |c| {
            c.state.solution.pressure[0] = f64::INFINITY
        }),
        ("xs nan", "mesh/xs", |c| c.state.xs[1] = f64::NAN),
        ("xs decreasing", "mesh/xs", |c| c.state.xs.swap(1, 2)),
        ("speed nan", "last_max_speed", |c| c.meta.last_max_speed = f64::NAN),
        ("yield scales", "state/yield_scale", |c| {
            c.state.yield_scale = vec![1.0; c.state.swarm.x.len()]
        }),
    ];
    for (what, entry, damage) in cases {
        let mut ck = base.clone();
        damage(&mut ck);
        let file = dir.join("damaged.npz");
        ck.write(&file).unwrap();
        let err = refused(resume(&file, &[]), what);
        assert!(err.contains(entry), "{what}: {err}");
    }

    // Archives of the checkpoint's entries and more, written here.
    let entries: Vec<(String, Vec<u8>)> = {
        let mut zip = zip::ZipArchive::new(std::fs::File::open(&good).unwrap()).unwrap();
        (0..zip.len())
            .map(|k| {
                let mut f = zip.by_index(k).unwrap();
                let mut b = Vec::new();
                std::io::Read::read_to_end(&mut f, &mut b).unwrap();
                (f.name().unwrap().to_string(), b)
            })
            .collect()
    };
    let archive = |name: &str, extra: &[(&str, Vec<u8>)]| -> PathBuf {
        use std::io::Write;
        let path = dir.join(name);
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
        let options = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
        let kept = entries
            .iter()
            .filter(|(n, _)| !extra.iter().any(|(e, _)| e == n))
            .map(|(n, b)| (n.as_str(), b));
        for (n, b) in kept.chain(extra.iter().map(|(n, b)| (*n, b))) {
            zip.start_file(n, options).unwrap();
            zip.write_all(b).unwrap();
        }
        zip.finish().unwrap();
        path
    };
    let junk = archive("junk.npz", &[("junk.npy", b"\x93NUMPY".to_vec())]);
    let err = refused(resume(&junk, &[]), "junk entry");
    assert!(err.contains("unknown entry `junk.npy`"), "{err}");
    // `mesh/xs` twice: a copy under another name of the same length,
    // renamed in the archive's headers (names are not under a CRC).
    let xs = entries.iter().find(|(n, _)| n == "mesh/xs.npy").unwrap().1.clone();
    let twice = archive("twice.npz", &[("mesh/xt.npy", xs)]);
    let mut b = std::fs::read(&twice).unwrap();
    for i in 0..b.len() - 11 {
        if &b[i..i + 11] == b"mesh/xt.npy" {
            b[i + 6] = b's';
        }
    }
    std::fs::write(&twice, &b).unwrap();
    let err = refused(resume(&twice, &[]), "an entry twice");
    assert!(err.contains("appears twice"), "{err}");
    // 40 MiB of comment as meta.toml: beyond the cap of 33 MiB.
    let big = archive("big-meta.npz", &[("meta.toml", vec![b'#'; 40 << 20])]);
    let err = refused(resume(&big, &[]), "big meta.toml");
    assert!(err.contains("meta.toml") && err.contains("larger than 33 MiB"), "{err}");
}

/// A resume that would run no step (`--steps` at or before the
/// checkpoint's step) says so and is refused rather than ending quietly.
#[test]
fn checkpoint_resume_with_nothing_to_run_is_refused() {
    let dir = tmp("nothing");
    let good = small_checkpoint(&dir);
    for n in ["1", "2"] {
        let out = vepic()
            .args(["run", "-q", "--steps", n, "--resume"])
            .arg(&good)
            .output()
            .unwrap();
        let err = refused(out, n);
        assert!(err.contains("nothing to run") && err.contains("step 2"), "{err}");
    }
}
