//! Scene lessons (`[lesson]`): every teaching scene carries one, and a bad
//! lesson is refused with the file, the line and the field.

use std::path::Path;

use vepic::scene::Scene;

use crate::common::{line_of, load};

const SCENE: &str = r#"title = "t"
units = "nondimensional"
[mesh]
x = [0.0, 1.0]
z = [0.0, 1.0]
nx = 8
nz = 8
[materials.a]
density = 1.0
viscosity = 1.0
[[geometry]]
shape = "everywhere"
material = "a"
[boundary]
left = "free_slip"
right = "free_slip"
bottom = "free_slip"
top = "free_slip"
[[probes]]
name = "vrms"
quantity = "vrms"
[lesson]
shows = "a fluid at rest"
[[lesson.steps]]
do = "play"
look = "vrms"
read = "0"
probe = "vrms"
[[lesson.steps]]
do = "step"
look = "the view"
read = "nothing moves"
[[lesson.steps]]
do = "reset"
look = "the step count"
read = "0"
"#;

fn error_of(text: &str) -> (Option<usize>, Option<String>, String) {
    crate::common::scene_error("lesson.toml", text, &[])
}

#[test]
fn a_lesson_is_read_with_its_steps_and_probes() {
    let s = Scene::from_text(Path::new("lesson.toml"), SCENE, &[]).expect("scene");
    let l = s.lesson.expect("lesson");
    assert_eq!(l.shows, "a fluid at rest");
    assert_eq!(l.steps.len(), 3);
    assert_eq!(l.steps[0].action, "play");
    assert_eq!(l.steps[0].probe, Some(("vrms".to_string(), 0)));
    assert_eq!(l.steps[1].probe, None);
}

#[test]
fn bad_lessons_name_the_line_and_field() {
    // Too few steps.
    let cut = SCENE.find("[[lesson.steps]]\ndo = \"reset\"").expect("third step");
    let (_, _, msg) = error_of(&SCENE[..cut]);
    assert!(msg.contains("3 to 5") && msg.contains("not 2"), "{msg}");
    // An empty text.
    let text = SCENE.replace("look = \"the view\"", "look = \"  \"");
    let (line, _, msg) = error_of(&text);
    assert_eq!(line, Some(line_of(&text, "look = \"  \"")), "{msg}");
    assert!(msg.contains("must say something"), "{msg}");
    // A probe the scene does not have.
    let text = SCENE.replace("probe = \"vrms\"\n[[lesson", "probe = \"speed\"\n[[lesson");
    let (line, field, msg) = error_of(&text);
    assert_eq!(line, Some(line_of(&text, "probe = \"speed\"")), "{msg}");
    assert_eq!(field.as_deref(), Some("lesson.steps.0.probe"));
    assert!(msg.contains("`speed`") && msg.contains("vrms"), "{msg}");
    // An unknown key.
    let text = SCENE.replace("read = \"0\"\nprobe", "reed = \"0\"\nprobe");
    let (line, _, msg) = error_of(&text);
    assert!(line.is_some() && msg.contains("reed"), "{line:?} {msg}");
}

/// Each teaching scene has a lesson of 3 to 5 steps, each naming what to
/// do, look at and read, and a step's probe is one of the scene's.
#[test]
fn every_teaching_scene_has_a_lesson() {
    for name in [
        "plate-flexure.toml",
        "subduction-initiation.toml",
        "deborah.toml",
        "lid-regimes.toml",
        "rayleigh-taylor.toml",
        "blankenbach-1a.toml",
    ] {
        let s = load(name, &[]);
        let l = s.lesson.unwrap_or_else(|| panic!("{name} has no lesson"));
        assert!((3..=5).contains(&l.steps.len()), "{name}: {} steps", l.steps.len());
        for st in &l.steps {
            assert!(
                !(st.action.is_empty() || st.look.is_empty() || st.read.is_empty()),
                "{name}"
            );
        }
    }
}
