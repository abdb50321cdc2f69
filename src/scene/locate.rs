//! Where a problem lies in the scene text: 1-based line and column of a
//! byte offset, the dotted field whose value spans an offset, the span of
//! a dotted field, and the located [`Error::Scene`] built from them.

use std::path::Path;

use crate::error::{Error, SceneLocation};

use super::overrides::{canonical_field, set_by_override};

/// 1-based line and byte column of a byte offset into raw bytes (the
/// file before it is known to be UTF-8).
pub(super) fn line_col_bytes(bytes: &[u8], offset: usize) -> (usize, usize) {
    let before = &bytes[..offset.min(bytes.len())];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let column = before.len() - before.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}

/// 1-based line and column of a byte offset.
pub(super) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    line_col_bytes(text.as_bytes(), offset)
}

/// The dotted key whose value spans `offset`, found in the parsed document.
/// A material field written with the paper's symbol (`eta`, `mu`, …) is
/// named by its full name, as the cross-field rules and `--set` name it.
pub(super) fn field_at(text: &str, offset: usize) -> Option<String> {
    let doc = toml_edit::Document::parse(text.to_string()).ok()?;
    fn walk(item: &toml_edit::Item, offset: usize, path: &mut Vec<String>) -> bool {
        let contains = |span: Option<std::ops::Range<usize>>| span.is_some_and(|s| s.contains(&offset));
        match item {
            toml_edit::Item::Table(t) => {
                for (k, v) in t.iter() {
                    path.push(k.to_string());
                    if walk(v, offset, path) {
                        return true;
                    }
                    path.pop();
                }
                false
            }
            toml_edit::Item::ArrayOfTables(a) => {
                for (i, t) in a.iter().enumerate() {
                    path.push(i.to_string());
                    for (k, v) in t.iter() {
                        path.push(k.to_string());
                        if walk(v, offset, path) {
                            return true;
                        }
                        path.pop();
                    }
                    path.pop();
                }
                false
            }
            toml_edit::Item::Value(v) => {
                if let toml_edit::Value::InlineTable(t) = v {
                    for (k, v) in t.iter() {
                        path.push(k.to_string());
                        if contains(v.span()) {
                            return true;
                        }
                        path.pop();
                    }
                }
                contains(v.span())
            }
            toml_edit::Item::None => false,
        }
    }
    let mut path = Vec::new();
    walk(doc.as_item(), offset, &mut path).then(|| canonical_field(&path.join(".")))
}

/// Span (line, column) of the value at a dotted path, if present in the text.
pub(super) fn locate(text: &str, field: &str) -> (Option<usize>, Option<usize>) {
    let Ok(doc) = toml_edit::Document::parse(text.to_string()) else {
        return (None, None);
    };
    let mut item = doc.as_item();
    // An entry of an array of tables, to look the next segment up in.
    let mut entry: Option<&toml_edit::Table> = None;
    let mut span = None;
    for seg in field.split('.') {
        if let Some(t) = entry.take() {
            let Some(i) = t.get(seg) else { break };
            if i.span().is_some() {
                span = i.span();
            }
            item = i;
            continue;
        }
        let next = match (item, seg.parse::<usize>()) {
            (toml_edit::Item::ArrayOfTables(a), Ok(i)) => {
                let Some(t) = a.get(i) else { break };
                if t.span().is_some() {
                    span = t.span();
                }
                entry = Some(t);
                continue;
            }
            (toml_edit::Item::Value(toml_edit::Value::Array(a)), Ok(i)) => a.get(i).map(|v| (None, v.span())),
            (toml_edit::Item::Value(toml_edit::Value::InlineTable(t)), _) => t.get(seg).map(|v| (None, v.span())),
            (it, _) => it.get(seg).map(|i| (Some(i), i.span())),
        };
        let Some((next_item, next_span)) = next else { break };
        if next_span.is_some() {
            span = next_span;
        }
        match next_item {
            Some(i) => item = i,
            None => break,
        }
    }
    match span {
        Some(s) => {
            let (l, c) = line_col(text, s.start);
            (Some(l), Some(c))
        }
        None => (None, None),
    }
}

/// A scene error at `(line, column)` of `path`, for `field`, noting when an
/// override set the value there.
pub(super) fn scene_error(
    path: &Path,
    overridden: &[String],
    (line, column): (Option<usize>, Option<usize>),
    field: Option<String>,
    mut message: String,
) -> Error {
    if field.as_deref().is_some_and(|f| set_by_override(overridden, f)) {
        message.push_str(" (value set with --set)");
    }
    Error::Scene {
        location: SceneLocation {
            file: path.to_path_buf(),
            line,
            column,
            field,
        },
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column() {
        assert_eq!(line_col("a\nbc\nd", 4), (2, 3));
    }
}
