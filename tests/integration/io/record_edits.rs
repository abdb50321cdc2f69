//! A recording logs each paint edit: the window's worker, recording, paints
//! between steps, and the `.rrd` read back with the Python `rerun-sdk`
//! (as in `record.rs`) holds one `edits` text row per edit, at the step and
//! model time it was made, saying what was painted where.

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use vepic::colour::{ColourField, Colouring};
use vepic::gui::worker::{Command as WorkerCommand, PublishedFrame, Worker};
use vepic::model::Stroke;

use super::record::python;
use crate::common::load;

const WAIT: Duration = Duration::from_secs(120);
const SMALL: &[&str] = &["mesh.nx=16", "mesh.nz=16", "particles.per_cell=4"];

/// Prints one line per row of the `edits` entity: step, model time in ns,
/// then the text.
const READER: &str = r#"
import sys
import rerun.experimental as rx
reader = rx.RrdReader(sys.argv[1])
for chunk in reader.stream():
    if chunk.entity_path != "/edits":
        continue
    batch = chunk.to_record_batch()
    text = [n for n in batch.schema.names if n.split(":")[-1] == "text"][0]
    steps = batch.column("step").to_pylist()
    times = batch.column("model_time").cast("int64").to_pylist()
    texts = batch.column(text).to_pylist()
    for i in range(chunk.num_rows):
        print("%d\t%d\t%s" % (steps[i], times[i], texts[i][0]))
"#;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vepic-record-edits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Steps the worker until it has taken `n` steps.
fn step_to(worker: &Worker, n: u64) -> std::sync::Arc<PublishedFrame> {
    let from = worker.latest().step;
    for _ in from..n {
        worker.send(WorkerCommand::Step);
    }
    worker
        .wait_for(WAIT, |f| f.step == n)
        .unwrap_or_else(|| panic!("step {n}: {:?}", worker.latest().message))
}

/// Two strokes of `fault`, after step 3 and after step 5, each one row of
/// `/edits` at its step with the time of the edit to the nanosecond of the
/// timeline (scale 1 for shipped scenes) and the text naming the material,
/// the step, the band's width and ends as given and the particle counts
/// the model reported.
#[test]
fn recording_holds_each_paint_edit_at_its_step() {
    let scene = load("subduction-initiation.toml", SMALL);
    let fault = scene
        .spec
        .materials
        .iter()
        .position(|m| m.name == "fault")
        .expect("fault");
    let worker = Worker::spawn(
        scene,
        Colouring::new(ColourField::Material),
        vepic::gui::default_recorder(),
    )
    .expect("worker");
    let path = tmp("edits.rrd");
    worker.send(WorkerCommand::StartRecording(path.clone()));
    step_to(&worker, 3);
    let strokes = [
        (
            Stroke::Line {
                from: [0.9, 0.66],
                to: [1.5, 0.84],
                width: 0.08,
            },
            "band 0.0800 wide from (0.9000, 0.6600) to (1.5000, 0.8400)",
        ),
        (
            Stroke::Rectangle {
                a: [1.2, 0.5],
                b: [1.0, 0.7],
            },
            "rectangle x in [1.0000, 1.2000], z in [0.5000, 0.7000]",
        ),
    ];
    let mut stroke_iter = strokes.iter();
    let (first, _) = stroke_iter.next().unwrap();
    worker.send(WorkerCommand::Paint {
        stroke: first.clone(),
        material: fault,
    });
    worker.wait_for(WAIT, |f| f.edits.len() == 1).expect("the first edit");
    step_to(&worker, 5);
    let (second, _) = stroke_iter.next().unwrap();
    worker.send(WorkerCommand::Paint {
        stroke: second.clone(),
        material: fault,
    });
    let frame = worker.wait_for(WAIT, |f| f.edits.len() == 2).expect("the second edit");
    assert!(frame.message.is_none(), "{:?}", frame.message);
    step_to(&worker, 6);
    worker.send(WorkerCommand::StopRecording);
    drop(worker);

    let out = Command::new(python()).args(["-c", READER]).arg(&path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows: Vec<(u64, i64, String)> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            let mut p = l.splitn(3, '\t');
            let step = p.next().unwrap().parse().unwrap();
            let ns = p.next().unwrap().parse().unwrap();
            (step, ns, p.next().unwrap().to_string())
        })
        .collect();
    assert_eq!(rows.len(), 2, "one row per edit: {rows:?}");
    for ((edit, (_, place)), (step, ns, text)) in frame.edits.iter().zip(&strokes).zip(&rows) {
        assert_eq!(*step, edit.step, "{text}");
        assert!(
            (*ns as f64 - 1e9 * edit.time).abs() <= 1.0,
            "{text}: {ns} ns, t = {}",
            edit.time
        );
        assert!(edit.report.changed > 0, "{text}");
        for part in [
            format!("painted `fault` at step {}", edit.step),
            place.to_string(),
            format!(
                "{} of {} particles inside changed",
                edit.report.changed, edit.report.inside
            ),
        ] {
            assert!(text.contains(&part), "{text:?} lacks {part:?}");
        }
    }
    assert_eq!((rows[0].0, rows[1].0), (3, 5));
}
