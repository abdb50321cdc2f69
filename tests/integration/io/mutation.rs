//! Seeded mutation of the shipped scenes and of a checkpoint, run through
//! the binary: no mutant may panic (status 101, or "panicked" in the
//! message), end by a signal or hang `vepic check`; every refusal (status 2)
//! names the file, and a scene's names the field or the line.
//!
//! `mutants_of_scenes_and_a_checkpoint` runs a few thousand (about two
//! minutes on two cores); `mutants_many` (ignored) ten times as many with
//! another seed. `VEPIC_MUTANTS=N` sets the number of scene mutants (the
//! checkpoint's are a fifth of it) and `VEPIC_MUTATION_SEED` the seed.

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::scene_path;
use vepic::checkpoint::file_name;

/// SplitMix64 (Steele, Lea & Flood 2014): a seeded, portable sequence.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Values a number is replaced with: the edges of f64 and of the integers,
/// signs, zero, and ordinary ones.
const NUMBERS: &[&str] = &[
    "0",
    "-0.0",
    "1",
    "-1",
    "2",
    "0.5",
    "-0.5",
    "3",
    "1e-300",
    "5e-324",
    "1e-308",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e20",
    "-1e20",
    "1e6",
    "1e-6",
    "nan",
    "inf",
    "-inf",
    "+inf",
    "9223372036854775807",
    "-9223372036854775808",
    "99999999999999999999999",
    "4294967296",
    "65536",
    "1000000",
    "0x10",
    "1_000",
    "1e",
    "..5",
    "2.5e-3",
];

/// Values a string is replaced with.
const STRINGS: &[&str] = &[
    "\"\"",
    "\"x\"",
    "\"nan\"",
    "\"1/0\"",
    "\"free_slip\"",
    "\"no_slip\"",
    "\"periodic\"",
    "\"open\"",
    "\"free_surface\"",
    "\"everywhere\"",
    "\"z * 1e308 * 1e308\"",
    "\"sqrt(-1)\"",
    "\"x +\"",
    "\"((((x\"",
    "\"log(0)\"",
    "\"ʃ∂\"",
    "1",
    "[1, 2]",
    "{ type = \"velocity\" }",
    "true",
];

/// One mutant of a scene text: the text and the `--set` arguments.
fn mutate_scene(text: &str, rng: &mut Rng, keys: &[String]) -> (String, Vec<String>) {
    let lines: Vec<&str> = text.lines().collect();
    let k = rng.below(lines.len());
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    match rng.below(10) {
        0 | 1 => {
            // A number in a line replaced.
            let with_numbers: Vec<usize> = (0..lines.len()).filter(|&i| !numbers(lines[i]).is_empty()).collect();
            if let Some(&i) = with_numbers.get(rng.below(with_numbers.len())) {
                let spans = numbers(lines[i]);
                let (a, b) = *rng.pick(&spans);
                out[i] = format!("{}{}{}", &lines[i][..a], rng.pick(NUMBERS), &lines[i][b..]);
            }
        }
        2 => {
            // A quoted string replaced.
            let with_strings: Vec<usize> = (0..lines.len()).filter(|&i| string_span(lines[i]).is_some()).collect();
            if let Some(&i) = with_strings.get(rng.below(with_strings.len())) {
                let (a, b) = string_span(lines[i]).unwrap_or((0, 0));
                out[i] = format!("{}{}{}", &lines[i][..a], rng.pick(STRINGS), &lines[i][b..]);
            }
        }
        3 => {
            out.remove(k);
        }
        4 => out.insert(k, lines[k].to_string()),
        5 => {
            // Cut at a character boundary.
            let cut = rng.below(text.len());
            let cut = (0..=cut).rev().find(|&c| text.is_char_boundary(c)).unwrap_or(0);
            return (text[..cut].to_string(), Vec::new());
        }
        6 => {
            let j = rng.below(lines.len());
            out.swap(k, j);
        }
        7 => {
            // A key of another line moved here.
            let j = rng.below(lines.len());
            if let (Some((_, v)), Some((key, _))) = (lines[k].split_once('='), lines[j].split_once('=')) {
                out[k] = format!("{key}={v}");
            }
        }
        _ => {
            // A `--set` of one of the scene's fields.
            let key = rng.pick(keys);
            let value = if rng.below(3) == 0 {
                rng.pick(STRINGS)
            } else {
                rng.pick(NUMBERS)
            };
            return (text.to_string(), vec![format!("{key}={value}")]);
        }
    }
    let mut t = out.join("\n");
    t.push('\n');
    (t, Vec::new())
}

/// Byte spans of the numbers after a line's `=`.
fn numbers(line: &str) -> Vec<(usize, usize)> {
    let Some(eq) = line.find('=') else {
        return Vec::new();
    };
    let b = line.as_bytes();
    let mut spans = Vec::new();
    let mut i = eq + 1;
    let mut in_string = false;
    while i < b.len() {
        if b[i] == b'"' {
            in_string = !in_string;
        }
        let starts =
            !in_string && (b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit)));
        if starts && (i == 0 || !b[i - 1].is_ascii_alphanumeric()) {
            let mut j = i + 1;
            while j < b.len() && (b[j].is_ascii_alphanumeric() || b"._+-".contains(&b[j])) && b[j] != b',' {
                j += 1;
            }
            spans.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    spans
}

/// The byte span of the first quoted string after a line's `=`.
fn string_span(line: &str) -> Option<(usize, usize)> {
    let eq = line.find('=')?;
    let a = eq + 1 + line[eq + 1..].find('"')?;
    let b = a + 1 + line[a + 1..].find('"')?;
    Some((a, b + 1))
}

/// The dotted paths of a TOML text's values (arrays of tables by index).
fn dotted_keys(text: &str) -> Vec<String> {
    fn walk(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&p, v, out);
                }
            }
            toml::Value::Array(a) if a.iter().all(toml::Value::is_table) && !a.is_empty() => {
                for (i, v) in a.iter().enumerate() {
                    walk(&format!("{prefix}.{i}"), v, out);
                }
            }
            _ => out.push(prefix.to_string()),
        }
    }
    let mut out = Vec::new();
    if let Ok(t) = text.parse::<toml::Table>() {
        walk("", &toml::Value::Table(t), &mut out);
    }
    out
}

/// How a command ended.
struct Ended {
    code: Option<i32>,
    signal: Option<i32>,
    stderr: String,
    timed_out: bool,
}

/// Runs `cmd` for at most `limit` (killed after it), stdout discarded.
fn run_for(mut cmd: Command, limit: Duration) -> Ended {
    let mut child = cmd.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let mut pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = pipe.read_to_string(&mut s);
        s
    });
    let t0 = Instant::now();
    let mut timed_out = false;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > limit {
            timed_out = true;
            let _ = child.kill();
            break child.wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    Ended {
        code: status.code(),
        signal: if timed_out { None } else { status.signal() },
        stderr: reader.join().unwrap(),
        timed_out,
    }
}

/// The counts a campaign reports.
#[derive(Default, Debug)]
struct Counts {
    mutants: usize,
    accepted: usize,
    refused: usize,
    refused_with_line: usize,
    refused_with_field: usize,
    refused_field_without_line: BTreeMap<String, usize>,
    runs: usize,
    runs_ok: usize,
    runs_failed: usize,
    runs_refused: usize,
    runs_timed_out: usize,
    checkpoints: usize,
    checkpoints_resumed: usize,
    checkpoints_refused: usize,
    checkpoints_refused_naming_entry: usize,
    checkpoints_failed: usize,
    /// The first messages of runs and resumes that failed (status 1), for the report.
    failures: Vec<String>,
    /// Problems: panics, signals, hangs of `check`, refusals naming nothing.
    problems: Vec<String>,
}

/// Whether `err` names a line of `name` (`name:12`).
fn names_line(err: &str, name: &str) -> bool {
    err.match_indices(&format!("{name}:"))
        .any(|(i, m)| err[i + m.len()..].starts_with(|c: char| c.is_ascii_digit()))
}

/// The problems of one ended command (none where it ended as it may).
fn judge(what: &str, e: &Ended, file: &Path, scene: bool, c: &mut Counts) {
    let name = file.file_name().unwrap().to_string_lossy().into_owned();
    if e.code == Some(101) || e.stderr.contains("panicked") {
        c.problems.push(format!("{what}: panic: {}", e.stderr.trim()));
    }
    if let Some(s) = e.signal {
        c.problems.push(format!("{what}: signal {s}: {}", e.stderr.trim()));
    }
    if e.code == Some(2) {
        let err = e.stderr.trim();
        if !err.contains(&name) {
            c.problems.push(format!("{what}: refused without naming {name}: {err}"));
        }
        if scene {
            let line = names_line(err, &name);
            let field = err.contains("(field `");
            if !line && !field {
                c.problems
                    .push(format!("{what}: refused naming neither a field nor a line: {err}"));
            }
            if field && !line {
                // The field's kind: the first error line's field, its indices dropped.
                let f = err
                    .split("(field `")
                    .nth(1)
                    .and_then(|r| r.split('`').next())
                    .unwrap_or("")
                    .split('.')
                    .filter(|s| s.parse::<usize>().is_err())
                    .collect::<Vec<_>>()
                    .join(".");
                let n = c.refused_field_without_line.entry(f).or_default();
                if *n == 0 && c.failures.len() < 40 {
                    c.failures.push(format!("{what}: no line: {err}"));
                }
                *n += 1;
            }
        }
    }
}

/// Scene mutants: `check` each (at most 10 s), and `run --steps 1` every
/// fourth one it accepts (at most 30 s; a step longer than that counts as
/// timed out, not as a problem).
fn scene_mutants(n: usize, seed: u64, dir: &Path, c: &mut Counts) {
    let mut scenes: Vec<(String, String)> = std::fs::read_dir(scene_path(""))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            (
                p.file_stem().unwrap().to_string_lossy().into_owned(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    scenes.sort();
    let mut rng = Rng(seed);
    let keys: Vec<Vec<String>> = scenes.iter().map(|(_, t)| dotted_keys(t)).collect();
    for k in 0..n {
        let s = rng.below(scenes.len());
        let (stem, text) = &scenes[s];
        let (mutant, set) = mutate_scene(text, &mut rng, &keys[s]);
        let file = dir.join(format!("{stem}-m{k}.toml"));
        std::fs::write(&file, &mutant).unwrap();
        let changed = mutant
            .lines()
            .zip(text.lines())
            .find(|(a, b)| a != b)
            .map_or(String::new(), |(a, _)| a.chars().take(80).collect());
        let what = format!("mutant {k} of {stem} ({}{changed})", set.join(" "));
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_vepic"));
        cmd.arg("check").arg(&file);
        for o in &set {
            cmd.args(["--set", o]);
        }
        let e = run_for(cmd, Duration::from_secs(10));
        c.mutants += 1;
        if e.timed_out {
            c.problems.push(format!("{what}: check took over 10 s"));
        }
        judge(&what, &e, &file, true, c);
        match e.code {
            Some(0) => c.accepted += 1,
            Some(2) => {
                c.refused += 1;
                c.refused_with_line += usize::from(names_line(&e.stderr, &format!("{stem}-m{k}.toml")));
                c.refused_with_field += usize::from(e.stderr.contains("(field `"));
            }
            _ => c
                .problems
                .push(format!("{what}: check ended with {:?}: {}", e.code, e.stderr.trim())),
        }
        if e.code == Some(0) && c.accepted % 4 == 1 && !stem.starts_with("spiegelman") {
            let mut cmd = Command::new(env!("CARGO_BIN_EXE_vepic"));
            cmd.arg("run").arg(&file).args(["--steps", "1", "-q"]);
            for o in &set {
                cmd.args(["--set", o]);
            }
            let r = run_for(cmd, Duration::from_secs(30));
            c.runs += 1;
            judge(&format!("{what}, run --steps 1"), &r, &file, true, c);
            match r.code {
                _ if r.timed_out => c.runs_timed_out += 1,
                Some(0) => c.runs_ok += 1,
                Some(1) => {
                    c.runs_failed += 1;
                    if c.failures.len() < 20 {
                        c.failures.push(format!("{what}: {}", r.stderr.trim()));
                    }
                }
                Some(2) => c.runs_refused += 1,
                _ => {}
            }
        }
        let _ = std::fs::remove_file(&file);
    }
}

/// The entries of a checkpoint archive, in order.
fn entries(path: &Path) -> Vec<(String, Vec<u8>)> {
    let mut zip = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    (0..zip.len())
        .map(|k| {
            let mut f = zip.by_index(k).unwrap();
            let name = f.name().unwrap().into_owned();
            let mut bytes = Vec::new();
            f.read_to_end(&mut bytes).unwrap();
            (name, bytes)
        })
        .collect()
}

/// Writes `entries` as an archive (stored, with their CRCs).
fn write_archive(path: &Path, entries: &[(String, Vec<u8>)]) {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let options = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, bytes) in entries {
        if zip.start_file(name.as_str(), options).is_err() {
            continue;
        }
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap();
}

/// The offset of an `.npy` entry's data (after its header).
fn npy_data(bytes: &[u8]) -> Option<usize> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return None;
    }
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    Some(10 + len).filter(|&d| d <= bytes.len())
}

/// One mutant of a checkpoint's entries (re-archived with matching CRCs),
/// or of its raw bytes.
fn mutate_checkpoint(
    good: &[(String, Vec<u8>)],
    raw: &[u8],
    rng: &mut Rng,
    what: &mut String,
) -> Result<Vec<(String, Vec<u8>)>, Vec<u8>> {
    let mut e = good.to_vec();
    let k = rng.below(e.len());
    let kind = rng.below(8);
    *what = format!("kind {kind}, entry {}", e[k].0);
    match kind {
        0 | 1 => {
            // A number in meta.toml replaced.
            let m = e.iter().position(|(n, _)| n == "meta.toml").unwrap();
            let text = String::from_utf8(e[m].1.clone()).unwrap();
            let lines: Vec<&str> = text.lines().collect();
            let with: Vec<usize> = (0..lines.len()).filter(|&i| !numbers(lines[i]).is_empty()).collect();
            let i = with[rng.below(with.len())];
            let (a, b) = *rng.pick(&numbers(lines[i]));
            let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            out[i] = format!("{}{}{}", &lines[i][..a], rng.pick(NUMBERS), &lines[i][b..]);
            *what = format!("meta.toml: {}", out[i].chars().take(80).collect::<String>());
            e[m].1 = (out.join("\n") + "\n").into_bytes();
        }
        2 | 3 => {
            // One element of an array set to an edge value.
            if let Some(d) = npy_data(&e[k].1) {
                let bytes = &mut e[k].1;
                let header = String::from_utf8_lossy(&bytes[..d]).into_owned();
                let width = if header.contains("<f8") || header.contains("<u8") {
                    8
                } else if header.contains("<u4") {
                    4
                } else if header.contains("<u2") {
                    2
                } else {
                    1
                };
                let count = (bytes.len() - d) / width;
                if count > 0 {
                    let at = d + width * rng.below(count);
                    let value: u64 = if width == 8 && header.contains("<f8") {
                        rng.pick(&[f64::NAN, f64::INFINITY, -1.0, 1e308, -1e308, 0.0, 5e-324, 1e20])
                            .to_bits()
                    } else {
                        *rng.pick(&[0, 1, u64::MAX, 1 << 40, 65535, 7])
                    };
                    bytes[at..at + width].copy_from_slice(&value.to_le_bytes()[..width]);
                    what.push_str(&format!(", element {} = {value:#x}", (at - d) / width));
                }
            }
        }
        4 => {
            e.remove(k);
        }
        5 => {
            let junk = [
                "junk.npy",
                "mesh/xs.npy",
                "meta.toml",
                "particles/x",
                "nodes/temperature.npy",
            ];
            let name = rng.pick(&junk).to_string();
            let bytes = e[k].1.clone();
            e.push((name, bytes));
        }
        6 => {
            // The array's header: its shape changed.
            if let Some(d) = npy_data(&e[k].1) {
                let header = String::from_utf8_lossy(&e[k].1[10..d]).into_owned();
                let shapes: [&str; 4] = ["(1", "(99999999999", "(0, ", "(-"];
                let to = shapes[rng.below(shapes.len())];
                let changed = header.replacen("(", to, 1);
                let mut bytes = e[k].1[..8].to_vec();
                bytes.extend_from_slice(&(changed.len() as u16).to_le_bytes());
                bytes.extend_from_slice(changed.as_bytes());
                bytes.extend_from_slice(&e[k].1[d..]);
                e[k].1 = bytes;
            }
        }
        _ => {
            // Raw bytes: one flipped, or the file cut.
            let mut b = raw.to_vec();
            if rng.below(2) == 0 {
                let at = rng.below(b.len());
                b[at] ^= 1 << rng.below(8);
            } else {
                b.truncate(rng.below(b.len()));
            }
            return Err(b);
        }
    }
    Ok(e)
}

/// Checkpoint mutants: `run --resume` each for two steps (at most 30 s).
fn checkpoint_mutants(n: usize, seed: u64, dir: &Path, c: &mut Counts) {
    let ckdir = dir.join("ck");
    let out = Command::new(env!("CARGO_BIN_EXE_vepic"))
        .arg("run")
        .arg(scene_path("stress-buildup.toml"))
        .args(["-q", "--steps", "2", "--checkpoint-every", "2", "--checkpoint-dir"])
        .arg(&ckdir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let base = ckdir.join(file_name(2));
    let good = entries(&base);
    let raw = std::fs::read(&base).unwrap();
    let mut rng = Rng(seed ^ 0x5eed);
    for k in 0..n {
        let file = dir.join(format!("mutant-{k}.npz"));
        let mut how = String::new();
        match mutate_checkpoint(&good, &raw, &mut rng, &mut how) {
            Ok(e) => write_archive(&file, &e),
            Err(bytes) => std::fs::write(&file, bytes).unwrap(),
        }
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_vepic"));
        cmd.args(["run", "-q", "--steps", "4", "--resume"]).arg(&file);
        let e = run_for(cmd, Duration::from_secs(30));
        c.checkpoints += 1;
        let what = format!("checkpoint mutant {k} ({how})");
        if e.timed_out {
            c.problems.push(format!("{what}: the resume took over 30 s"));
        }
        judge(&what, &e, &file, false, c);
        match e.code {
            Some(0) => c.checkpoints_resumed += 1,
            Some(1) => {
                c.checkpoints_failed += 1;
                if c.failures.len() < 20 {
                    c.failures.push(format!("{what}: {}", e.stderr.trim()));
                }
            }
            Some(2) => {
                c.checkpoints_refused += 1;
                c.checkpoints_refused_naming_entry +=
                    usize::from(e.stderr.contains('`') || e.stderr.contains("meta.toml"));
            }
            _ => {}
        }
        let _ = std::fs::remove_file(&file);
    }
}

fn campaign(scenes: usize, seed: u64) -> Counts {
    let dir: PathBuf = std::env::temp_dir().join(format!("vepic-mutation-{}-{seed}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut c = Counts::default();
    let t0 = Instant::now();
    scene_mutants(scenes, seed, &dir, &mut c);
    checkpoint_mutants(scenes / 5, seed, &dir, &mut c);
    eprintln!(
        "mutation campaign, seed {seed}, {:.0} s: {c:#?}",
        t0.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
    c
}

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn assert_clean(c: &Counts) {
    assert!(
        c.problems.is_empty(),
        "{} problems, the first: {:#?}",
        c.problems.len(),
        &c.problems[..c.problems.len().min(10)]
    );
    // The campaign reaches both sides: mutants accepted and refused, runs
    // that step, checkpoints resumed and refused.
    assert!(c.accepted > 0 && c.refused > 0 && c.runs_ok > 0, "{c:#?}");
    assert!(c.checkpoints_resumed > 0 && c.checkpoints_refused > 0, "{c:#?}");
}

#[test]
fn mutants_of_scenes_and_a_checkpoint() {
    let n = env_or("VEPIC_MUTANTS", 2000) as usize;
    let c = campaign(n, env_or("VEPIC_MUTATION_SEED", 28));
    assert_clean(&c);
}

#[test]
#[ignore = "ten times the mutants (about 20 minutes on two cores)"]
fn mutants_many() {
    let n = env_or("VEPIC_MUTANTS", 20_000) as usize;
    let c = campaign(n, env_or("VEPIC_MUTATION_SEED", 2801));
    assert_clean(&c);
}
