//! Painting materials on the model ([`Model::paint`]): which particles a
//! stroke changes, counted from the geometry independently of the shapes
//! the model uses, what a painted particle carries, and the refusals.

use crate::common::load;
use vepic::Model;
use vepic::model::Stroke;

/// The subduction scene at 32 × 16 (16 ppc, 8192 particles): four
/// materials, stress history and yield.
fn subduction() -> Model {
    let scene = load("subduction-initiation.toml", &["mesh.nx=32", "mesh.nz=16"]);
    Model::new(scene.spec).expect("model")
}

fn material_index(model: &Model, name: &str) -> usize {
    model.materials().iter().position(|m| m.name == name).expect(name)
}

/// Distance from `(x, z)` to the segment `a → b` (the closest point of the
/// segment, clamped to its ends).
fn distance_to_segment([x, z]: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dz) = (b[0] - a[0], b[1] - a[1]);
    let t = (((x - a[0]) * dx + (z - a[1]) * dz) / (dx * dx + dz * dz)).clamp(0.0, 1.0);
    (x - a[0] - t * dx).hypot(z - a[1] - t * dz)
}

/// Every particle column the model carries, as bits, to compare states exactly.
fn state_bits(model: &Model) -> Vec<u64> {
    let s = model.swarm();
    let h = &s.history;
    let mut bits: Vec<u64> = s.material.iter().map(|&m| m as u64).collect();
    for column in [
        &s.x,
        &s.z,
        &s.weight,
        &h.tau_xx,
        &h.tau_xz,
        &h.spin,
        &h.pressure,
        &h.plastic_strain,
        &h.plastic_fraction,
    ] {
        bits.extend(column.iter().map(|v| v.to_bits()));
    }
    bits.extend(model.solution().velocity.iter().map(|v| v.to_bits()));
    bits
}

/// A brush dragged along three points changes exactly the particles within
/// its radius of the path (the distance to the polyline, computed here
/// without the model's shapes), and of those only the ones of another
/// material; a painted particle starts unstressed and unstrained; nothing
/// else changes. Measured after 3 steps: 264 particles inside, 264
/// changed (the path crosses plate, mantle and air, none of it fault),
/// with stored stress up to 0.817 before.
#[test]
fn brush_paints_exactly_the_particles_within_its_stroke() {
    let mut model = subduction();
    for _ in 0..3 {
        model.step().expect("step");
    }
    let fault = material_index(&model, "fault");
    let path = vec![[0.6137, 0.6571], [0.9023, 0.7519], [1.2291, 0.8433]];
    let radius = 0.0731;
    let before = model.swarm().clone();
    let report = model
        .paint(
            &Stroke::Brush {
                path: path.clone(),
                radius,
            },
            fault,
        )
        .expect("paint");
    let after = model.swarm();
    let mut inside = 0;
    let mut changed = 0;
    let mut stressed = 0.0f64;
    for p in 0..after.len() {
        let point = [after.x[p], after.z[p]];
        let d = path
            .windows(2)
            .map(|w| distance_to_segment(point, w[0], w[1]))
            .fold(f64::INFINITY, f64::min);
        let within = d <= radius;
        inside += within as usize;
        let h = &after.history;
        if within && before.material[p] != fault as u16 {
            changed += 1;
            stressed = stressed.max(before.history.tau_xx[p].hypot(before.history.tau_xz[p]));
            assert_eq!(after.material[p], fault as u16, "particle {p} in the stroke");
            assert_eq!((h.tau_xx[p], h.tau_xz[p]), (0.0, 0.0), "particle {p}'s stress");
            assert_eq!(h.plastic_strain[p], 0.0, "particle {p}'s plastic strain");
            assert_eq!(
                h.pressure.get(p),
                before.history.pressure.get(p),
                "particle {p}'s pressure"
            );
        } else {
            assert_eq!(after.material[p], before.material[p], "particle {p} outside the stroke");
            assert_eq!(h.tau_xx[p].to_bits(), before.history.tau_xx[p].to_bits());
            assert_eq!(
                h.plastic_strain[p].to_bits(),
                before.history.plastic_strain[p].to_bits()
            );
        }
    }
    println!("{inside} inside, {changed} changed, stress before up to {stressed:.3e}");
    assert_eq!((report.inside, report.changed), (inside, changed));
    assert!(changed > 200, "{changed} particles changed");
    assert!(stressed > 0.0, "the painted particles carried no stress to reset");
    // The edit acts from the next step: the fault is weaker than the plate.
    model.step().expect("the step after the edit");
}

/// A line stroke lays a band of the stated width: the painted particles
/// are those within w/2 of the segment's line whose projection falls on
/// it (counted here in the segment's own frame), their largest distance
/// from the line is under w/2 by less than a particle spacing, and their
/// count times the area per particle is the band's area w·L. Measured at
/// 32 × 16, 16 ppc (spacing 0.03125): 0.3 long, 0.1 wide at 40° through the
/// plate, 70 particles inside, the farthest 0.0499 from the line,
/// count × area 0.0304 against w·L = 0.03 (1.3 %; bound 4 %).
#[test]
fn line_paints_a_band_of_the_stated_width() {
    let mut model = subduction();
    let fault = material_index(&model, "fault");
    let before = model.swarm().material.clone();
    let (from, width) = ([2.6, 0.65], 0.1);
    let (length, angle) = (0.3f64, 40f64.to_radians());
    let to = [from[0] + length * angle.cos(), from[1] + length * angle.sin()];
    let report = model.paint(&Stroke::Line { from, to, width }, fault).expect("paint");
    let s = model.swarm();
    let (tx, tz) = (angle.cos(), angle.sin());
    let mut inside = 0;
    let mut farthest = 0.0f64;
    for (p, &was) in before.iter().enumerate() {
        let (qx, qz) = (s.x[p] - from[0], s.z[p] - from[1]);
        let (along, across) = (qx * tx + qz * tz, -qx * tz + qz * tx);
        let within = (0.0..=length).contains(&along) && across.abs() <= 0.5 * width;
        let changed = s.material[p] != was;
        assert_eq!(
            changed,
            within && was != fault as u16,
            "particle {p} at ({along}, {across})"
        );
        assert_eq!(s.material[p] == fault as u16, within || was == fault as u16);
        if within {
            inside += 1;
            farthest = farthest.max(across.abs());
        }
    }
    let area_per_particle = 4.0 / s.len() as f64;
    let area = inside as f64 * area_per_particle;
    println!(
        "{inside} inside, farthest {farthest:.4}, area {area:.4} against {:.4}",
        width * length
    );
    assert_eq!(report.changed, inside);
    let spacing = 4.0 / 32.0 / 4.0;
    assert!(
        farthest <= 0.5 * width && farthest > 0.5 * width - spacing,
        "farthest {farthest}"
    );
    assert!((area - width * length).abs() < 0.04 * width * length, "area {area}");
}

/// A rectangle given by its corners in either order paints the particles
/// within it, counted from the rectangle's ranges. Measured: 95 particles
/// in 0.4 × 0.09 of the air.
#[test]
fn rectangle_paints_its_particles() {
    let mut model = subduction();
    let plate = material_index(&model, "plate");
    let (a, b) = ([3.3, 0.97], [2.9, 0.88]);
    let report = model.paint(&Stroke::Rectangle { a, b }, plate).expect("paint");
    let s = model.swarm();
    let inside = (0..s.len())
        .filter(|&p| (2.9..=3.3).contains(&s.x[p]) && (0.88..=0.97).contains(&s.z[p]))
        .count();
    println!("{inside} inside");
    assert_eq!((report.inside, report.changed), (inside, inside));
    let plate_count = s.material.iter().filter(|&&m| m == plate as u16).count();
    let in_layer = (0..s.len()).filter(|&p| (0.7..=0.8).contains(&s.z[p])).count();
    assert!(plate_count > in_layer, "the plate did not grow");
}

/// Bad edits are refused with a message and change nothing, bit for bit,
/// and the model steps on as if they had not been asked for: a material
/// outside the table, a stroke wholly outside the box, a brush without a
/// radius, a line whose ends coincide, and any stroke in a scene
/// integrated at fixed Gauss points (Blankenbach's one material).
#[test]
fn bad_edits_are_refused_and_change_nothing() {
    let mut model = subduction();
    let mut twin = subduction();
    model.step().expect("step");
    twin.step().expect("step");
    let fault = material_index(&model, "fault");
    let before = state_bits(&model);
    let refused = [
        (
            Stroke::Rectangle {
                a: [1.0, 0.5],
                b: [1.2, 0.6],
            },
            9,
        ),
        (
            Stroke::Rectangle {
                a: [4.5, 0.5],
                b: [5.0, 0.6],
            },
            fault,
        ),
        (
            Stroke::Brush {
                path: vec![[-0.5, 1.5]],
                radius: 0.2,
            },
            fault,
        ),
        (
            Stroke::Brush {
                path: vec![[1.0, 0.5]],
                radius: 0.0,
            },
            fault,
        ),
        (
            Stroke::Line {
                from: [1.0, 0.5],
                to: [1.0, 0.5],
                width: 0.1,
            },
            fault,
        ),
    ];
    for (stroke, material) in &refused {
        let e = model.paint(stroke, *material).expect_err("refused");
        println!("{}: {e}", stroke.describe());
        assert_eq!(state_bits(&model), before, "{} changed the model", stroke.describe());
    }
    let (a, b) = (model.step().expect("step"), twin.step().expect("step"));
    assert_eq!(a.probes, b.probes, "a refused edit changed the next step");

    let scene = load("blankenbach-1a.toml", &["mesh.nx=8", "mesh.nz=8"]);
    let mut gauss = Model::new(scene.spec).expect("model");
    let e = gauss
        .paint(
            &Stroke::Rectangle {
                a: [0.1, 0.1],
                b: [0.3, 0.3],
            },
            0,
        )
        .expect_err("refused");
    println!("{e}");
    assert!(e.to_string().contains("Gauss points"), "{e}");
}

/// Runs `steps` steps, writing the CSV to `path`; returns its rows without
/// the wall-time columns (`wall_s`, `*_s`).
fn csv_rows(model: &mut Model, steps: usize, path: &std::path::Path) -> Vec<Vec<String>> {
    let mut csv = vepic::output::csv::CsvWriter::create(path, model).expect("csv");
    for _ in 0..steps {
        let r = model.step().expect("step");
        csv.write(model, &r).expect("row");
    }
    drop(csv);
    let text = std::fs::read_to_string(path).expect("csv");
    let mut lines = text.lines();
    let keep: Vec<bool> = lines
        .next()
        .expect("header")
        .split(',')
        .map(|c| !c.ends_with("_s"))
        .collect();
    lines
        .map(|l| {
            l.split(',')
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(c, _)| c.to_string())
                .collect()
        })
        .collect()
}

/// A scene saved from a model painted before its first step (a brush, a
/// line and a rectangle: every shape a stroke writes) runs to the same CSV,
/// every column but the wall times, as the painted model: the saved
/// `[[geometry]]` entries lay out the same materials, and a painted
/// particle starts as the scene would have laid it (no stress). Both runs
/// are 4 steps of the subduction scene at 32 × 16.
#[test]
fn saved_scene_of_a_painted_start_runs_like_the_painted_model() {
    let scene = load("subduction-initiation.toml", &["mesh.nx=32", "mesh.nz=16"]);
    let mut model = Model::new(scene.spec.clone()).expect("model");
    let (fault, mantle, plate) = (
        material_index(&model, "fault"),
        material_index(&model, "mantle"),
        material_index(&model, "plate"),
    );
    let strokes = vec![
        (
            Stroke::Brush {
                path: vec![[2.71, 0.66], [2.93, 0.78], [2.93, 0.78], [3.1, 0.73]],
                radius: 0.043,
            },
            fault,
        ),
        (
            Stroke::Line {
                from: [1.1, 0.69],
                to: [1.37, 0.81],
                width: 0.037,
            },
            fault,
        ),
        (
            Stroke::Rectangle {
                a: [0.5, 0.71],
                b: [0.7, 0.79],
            },
            mantle,
        ),
        // The scene's weak zone painted over: its entry owns no particle now.
        (
            Stroke::Rectangle {
                a: [1.85, 0.69],
                b: [2.15, 0.81],
            },
            plate,
        ),
    ];
    for (stroke, material) in &strokes {
        assert!(model.paint(stroke, *material).expect("paint").changed > 0);
    }
    let text = vepic::scene::save::with_strokes(&scene, &strokes).expect("save");
    let dir = std::env::temp_dir().join(format!("vepic-paint-save-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let saved_path = dir.join("painted.toml");
    std::fs::write(&saved_path, &text).expect("write");
    let saved = vepic::scene::Scene::load(&saved_path, &[]).expect("the saved scene loads");
    let mut rerun = Model::new(saved.spec).expect("model");
    assert_eq!(
        rerun.swarm().material,
        model.swarm().material,
        "the saved scene's materials"
    );
    assert!(
        !text.contains("shape = \"polygon\""),
        "the painted-over weak zone is still in the scene"
    );
    let painted = csv_rows(&mut model, 4, &dir.join("painted.csv"));
    let from_scene = csv_rows(&mut rerun, 4, &dir.join("saved.csv"));
    assert_eq!(painted.len(), 4);
    assert_eq!(painted, from_scene);
}

/// A load painted on the flexure scene's plate and erased again, through
/// the model's own methods. The plate starts unloaded (the scene's load
/// painted over with plate), rests a step, takes the load (its rectangle
/// painted with `load`), and after t = 6 its deflection under the load is
/// that of thin-plate theory; the load is erased (plate painted over a
/// rectangle that covers it as it sank) and after the same time the plate
/// has sprung back. Measured at 120 × 21, dt 0.2: at rest |w_load| 3.5e-16;
/// loaded at t = 6.2, w_load −9.847e-3 against −1.0e-2 (1.53 %); erased,
/// w_load −2.79e-3 one step later, −3.9e-4 after five, −1.565e-4 after
/// thirty (t = 12.2): a spring-back of 9.690e-3, 1.59 % short of the
/// deflection. What is left is the bending stress the load's particles
/// held: erased, they start unstressed as fresh plate. The plate's own
/// relaxation (Maxwell time η/μ ≈ 1.1e4) takes a further 6e-4 of it over
/// the six loaded time units (t μ/η, an estimate).
#[test]
fn a_painted_load_bends_the_plate_and_its_erasure_unbends_it() {
    let scene = load("plate-flexure.toml", &[]);
    let mut model = Model::new(scene.spec).expect("model");
    let (plate, load_material) = (material_index(&model, "plate"), material_index(&model, "load"));
    let load_rectangle = Stroke::Rectangle {
        a: [0.0, 0.55],
        b: [0.15, 0.65],
    };
    let unloaded = model.paint(&load_rectangle, plate).expect("unload the start");
    let rest = model.step().expect("step");
    println!(
        "unloaded: {} particles, w_load at rest {:.3e}",
        unloaded.changed, rest.probes[0]
    );
    assert!(
        rest.probes[0].abs() < 1e-12,
        "the unloaded plate moved: {}",
        rest.probes[0]
    );
    let loaded = model.paint(&load_rectangle, load_material).expect("load");
    assert_eq!(loaded.changed, unloaded.changed, "the load's particles");
    let run = |model: &mut Model, steps: usize| -> Vec<vepic::StepReport> {
        (0..steps).map(|_| model.step().expect("step")).collect()
    };
    let loading = run(&mut model, 30);
    let last = loading.last().expect("steps");
    let (w, theory) = (last.probes[0], last.analytic[0].expect("analytic"));
    let error = (w - theory).abs() / theory.abs();
    println!(
        "loaded at t = {:.2}: w_load {w:.4e} against {theory:.4e} ({:.2} %)",
        last.time,
        100.0 * error
    );
    assert!(error < 0.02, "w_load {w} against {theory}");
    let erased = model
        .paint(
            &Stroke::Rectangle {
                a: [0.0, 0.5],
                b: [0.2, 0.7],
            },
            plate,
        )
        .expect("erase");
    assert_eq!(erased.changed, loaded.changed, "every load particle erased");
    assert!(!model.swarm().material.contains(&(load_material as u16)));
    let unloading = run(&mut model, 30);
    for (k, r) in unloading
        .iter()
        .enumerate()
        .filter(|(k, _)| [0, 1, 4, 9, 29].contains(k))
    {
        println!(
            "unloaded, step {}: t = {:.2}, w_load {:.4e}",
            k + 1,
            r.time,
            r.probes[0]
        );
    }
    let after = unloading.last().expect("steps").probes[0];
    let spring_back = after - w;
    let off = (spring_back + w).abs() / w.abs();
    println!(
        "spring-back {spring_back:.4e} of {w:.4e} ({:.2} % off), left {after:.3e}",
        100.0 * off
    );
    assert!(off < 0.02, "spring-back {spring_back} of {w}");
}

/// A checkpoint carries an edit: the painted particles' materials and
/// reset histories come back in a model built from the scene, and the
/// steps after it are the edited model's, bit for bit.
#[test]
fn a_checkpoint_carries_the_edit() {
    use vepic::checkpoint::{Checkpoint, RunInfo};
    let scene = load("subduction-initiation.toml", &["mesh.nx=32", "mesh.nz=16"]);
    let mut model = Model::new(scene.spec.clone()).expect("model");
    model.step().expect("step");
    let fault = material_index(&model, "fault");
    let stroke = Stroke::Line {
        from: [0.8, 0.68],
        to: [1.3, 0.83],
        width: 0.05,
    };
    assert!(model.paint(&stroke, fault).expect("paint").changed > 0);
    let dir = std::env::temp_dir().join(format!("vepic-paint-ck-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("edited.npz");
    let run = RunInfo {
        scene_path: scene.path.clone(),
        scene_text: scene.text.clone(),
        overrides: Vec::new(),
        until: None,
    };
    Checkpoint::of(&model, &run).write(&path).expect("write");
    let mut resumed = Model::new(scene.spec).expect("model");
    resumed
        .restore_state(Checkpoint::read(&path).expect("read").state)
        .expect("restore");
    assert_eq!(state_bits(&resumed), state_bits(&model));
    let (a, b) = (model.step().expect("step"), resumed.step().expect("step"));
    assert_eq!(a.probes, b.probes);
}

/// A `band` entry of a scene file is checked field by field, each problem
/// named by file, line and field: a width that is not positive, ends that
/// coincide, an end that is not a pair. A good one loads and owns the
/// particles within w/2 of its segment.
#[test]
fn bad_band_entries_are_refused_at_their_field() {
    let base = r#"title = "t"
units = "nondimensional"
[mesh]
x = [0.0, 1.0]
z = [0.0, 1.0]
nx = 8
nz = 8
[materials.a]
density = 1.0
viscosity = 1.0
[materials.b]
density = 1.0
viscosity = 2.0
[[geometry]]
shape = "everywhere"
material = "a"
[boundary]
left = "free_slip"
right = "free_slip"
bottom = "free_slip"
top = "free_slip"
[time]
end = 1.0
dt_max = 0.1
"#;
    let band = |from: &str, to: &str, width: &str| {
        format!("{base}[[geometry]]\nshape = \"band\"\nmaterial = \"b\"\nfrom = {from}\nto = {to}\nwidth = {width}\n")
    };
    let path = std::path::Path::new("bad.toml");
    for (text, field, needle) in [
        (
            band("[0.1, 0.2]", "[0.9, 0.7]", "0.0"),
            "geometry.1.width",
            "width = 0.0",
        ),
        (
            band("[0.1, 0.2]", "[0.1, 0.2]", "0.1"),
            "geometry.1.to",
            "to = [0.1, 0.2]",
        ),
        (band("[0.1]", "[0.9, 0.7]", "0.1"), "geometry.1.from", "from = [0.1]"),
    ] {
        let (line, at, message) = crate::common::scene_error("bad.toml", &text, &[]);
        println!("bad.toml:{line:?}: {message}");
        assert_eq!(at.as_deref(), Some(field), "{message}");
        assert_eq!(line, Some(crate::common::line_of(&text, needle)), "{message}");
    }
    let text = band("[0.1, 0.2]", "[0.9, 0.7]", "0.1");
    let scene = vepic::scene::Scene::from_text(path, &text, &[]).expect("a good band");
    let model = Model::new(scene.spec).expect("model");
    let s = model.swarm();
    for p in 0..s.len() {
        let d = distance_to_segment([s.x[p], s.z[p]], [0.1, 0.2], [0.9, 0.7]);
        let along = (s.x[p] - 0.1) * 0.8 + (s.z[p] - 0.2) * 0.5;
        let on_segment = (0.0..=0.89).contains(&along);
        assert_eq!(s.material[p] == 1, d <= 0.05 && on_segment, "particle {p}");
    }
}
