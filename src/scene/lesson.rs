//! A scene's lesson (`[lesson]`): what the scene shows, and three to five
//! "try this" steps, each with what to do, what to look at and the number
//! to read there. The window's Lesson panel shows it beside the model.
//!
//! ```toml
//! [lesson]
//! shows = "An elastic plate bent by a load: …"
//!
//! [[lesson.steps]]
//! do = "Press play and let the plate settle (t ≈ 3)."
//! look = "the w profile against its dashed thin-plate curve"
//! read = "w_load → −0.0100 (w0 = V0 α³ / 8D)"
//! probe = "w_load"            # optional: the panel shows its value now
//! ```
//!
//! Each text must say something (not empty or blank), and a lesson has 3 to
//! 5 steps: both are checked while the file is read, so the message names
//! the line. A step's `probe` must be one of the scene's probes, checked
//! once the probes are known, at the probe field's line.

use std::path::Path;

use serde::Deserialize;

use super::locate::{locate, scene_error};
use crate::error::Result;
use crate::probe::Probe;

/// Fewest and most "try this" steps of a lesson.
pub const STEPS: std::ops::RangeInclusive<usize> = 3..=5;

/// The `[lesson]` table as read.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LessonFile {
    pub shows: LessonText,
    pub steps: LessonSteps,
}

/// One `[[lesson.steps]]` entry as read.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LessonStepFile {
    /// What to do (`do` in the file).
    #[serde(rename = "do")]
    pub action: LessonText,
    pub look: LessonText,
    pub read: LessonText,
    pub probe: Option<String>,
}

/// A lesson's text: not empty, not only blanks.
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "String")]
pub struct LessonText(String);

impl TryFrom<String> for LessonText {
    type Error = String;
    fn try_from(s: String) -> std::result::Result<Self, String> {
        if s.trim().is_empty() {
            Err("a lesson's text must say something (it is empty)".into())
        } else {
            Ok(LessonText(reflow(&s)))
        }
    }
}

/// `s` as paragraphs: the line breaks of a text wrapped in the file joined
/// by spaces, a blank line kept as the break between two paragraphs (the
/// window wraps the text to its panel's width).
pub fn reflow(s: &str) -> String {
    s.trim()
        .split("\n\n")
        .map(|p| p.split_whitespace().collect::<Vec<_>>().join(" "))
        .filter(|p| !p.is_empty())
        .collect::<Vec<_>>()
        .join("\n\n")
}

/// A lesson's steps: [`STEPS`] of them.
#[derive(Debug, Deserialize)]
#[serde(try_from = "Vec<LessonStepFile>")]
pub struct LessonSteps(Vec<LessonStepFile>);

impl TryFrom<Vec<LessonStepFile>> for LessonSteps {
    type Error = String;
    fn try_from(steps: Vec<LessonStepFile>) -> std::result::Result<Self, String> {
        if STEPS.contains(&steps.len()) {
            Ok(LessonSteps(steps))
        } else {
            Err(format!(
                "a lesson has {} to {} \"try this\" steps ([[lesson.steps]]), not {}",
                STEPS.start(),
                STEPS.end(),
                steps.len()
            ))
        }
    }
}

/// A validated lesson.
#[derive(Clone, Debug, PartialEq)]
pub struct Lesson {
    /// What the scene shows.
    pub shows: String,
    pub steps: Vec<LessonStep>,
}

/// One "try this" step.
#[derive(Clone, Debug, PartialEq)]
pub struct LessonStep {
    /// What to do.
    pub action: String,
    /// What to look at.
    pub look: String,
    /// The number to read, and what it should be.
    pub read: String,
    /// The probe whose value the step reads: its name and its index in the
    /// scene's probes.
    pub probe: Option<(String, usize)>,
}

impl LessonFile {
    /// The lesson, its probes found among the scene's (`path`, `text` and
    /// `overridden` place an error).
    pub(super) fn validate(self, probes: &[Probe], path: &Path, text: &str, overridden: &[String]) -> Result<Lesson> {
        let steps = self
            .steps
            .0
            .into_iter()
            .enumerate()
            .map(|(k, s)| {
                let probe = match s.probe {
                    None => None,
                    Some(name) => match probes.iter().position(|p| p.name == name) {
                        Some(i) => Some((name, i)),
                        None => {
                            let field = format!("lesson.steps.{k}.probe");
                            let known: Vec<&str> = probes.iter().map(|p| p.name.as_str()).collect();
                            let message = if known.is_empty() {
                                format!("the step reads probe `{name}`, but the scene has no probes")
                            } else {
                                format!(
                                    "the step reads probe `{name}`, which the scene does not have; its probes: {}",
                                    known.join(", ")
                                )
                            };
                            return Err(scene_error(
                                path,
                                overridden,
                                locate(text, &field),
                                Some(field),
                                message,
                            ));
                        }
                    },
                };
                Ok(LessonStep {
                    action: s.action.0,
                    look: s.look.0,
                    read: s.read.0,
                    probe,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Lesson {
            shows: self.shows.0,
            steps,
        })
    }
}
