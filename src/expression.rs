//! Formulas in scene files: the initial temperature `T(x, z)` and the
//! initial topography `h(x)` of a free surface.
//!
//! Parsing and evaluation are `exmex`'s (a maintained expression crate:
//! operators `+ − * / ^`, functions `sin cos tan exp ln log10 sqrt abs
//! signum …`, constants `PI`, `π`, `E`); this module fixes which variables a
//! formula may name and turns each failure into a message that says what is
//! wrong, for the scene's error at the field's line.
//!
//! Numbers may be written in scientific notation (`2.8e6`, `1E-3`), as SI
//! scenes are: exmex's own number literal stops at the `e`, which it then
//! reads as Euler's constant, so this module gives exmex a literal matcher
//! that takes the exponent ([`ScientificLiteral`]). A formula that still does
//! not parse is checked by a small recogniser of the grammar
//! ([`syntax_error`]) so that the message names what is wrong and at which
//! column, in our words rather than the parser's.

use exmex::prelude::*;
use exmex::{FloatOpsFactory, MakeOperators, MatchLiteral};

/// A number literal: digits, an optional fraction and an optional exponent
/// (`12`, `0.5`, `.5`, `3.`, `2.8e6`, `1E-3`). Signs are operators.
#[derive(Clone, Copy, Debug, Default)]
pub struct ScientificLiteral;

impl MatchLiteral for ScientificLiteral {
    fn is_literal(text: &str) -> Option<&str> {
        let n = number_length(text);
        (n > 0).then(|| &text[..n])
    }
}

/// The length in bytes of the number literal at the start of `text` (0: none).
fn number_length(text: &str) -> usize {
    let b = text.as_bytes();
    let digits = |mut i: usize| {
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        i
    };
    let int_end = digits(0);
    let mut end = int_end;
    if end < b.len() && b[end] == b'.' {
        let frac_end = digits(end + 1);
        if int_end == 0 && frac_end == end + 1 {
            return 0; // a lone "."
        }
        end = frac_end;
    }
    if end == 0 {
        return 0;
    }
    // An exponent only where digits follow it: `2e` is 2 times e.
    if end < b.len() && (b[end] == b'e' || b[end] == b'E') {
        let mut i = end + 1;
        if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
            i += 1;
        }
        let exp_end = digits(i);
        if exp_end > i {
            end = exp_end;
        }
    }
    end
}

type Flat = exmex::FlatEx<f64, FloatOpsFactory<f64>, ScientificLiteral>;

/// A parsed formula in named variables.
#[derive(Clone, Debug)]
pub struct Expression {
    text: String,
    flat: Flat,
    /// For each of the formula's variables (exmex's order: alphabetical),
    /// its index in the caller's list of allowed variables.
    slots: Vec<usize>,
}

/// The longest text a message echoes whole, in characters.
const SHOWN_CHARS: usize = 120;

/// `text` for a message: whole up to [`SHOWN_CHARS`] characters, else its
/// start, an ellipsis and its length.
pub fn cut(text: &str) -> String {
    let n = text.chars().count();
    if n <= SHOWN_CHARS {
        return text.to_string();
    }
    let head: String = text.chars().take(SHOWN_CHARS - 40).collect();
    format!("{head}… ({n} characters)")
}

impl Expression {
    /// Parses `text`, which may use only the variables in `allowed` (each
    /// at most once in the list; the formula need not use them all).
    pub fn parse(text: &str, allowed: &[&str]) -> Result<Expression, String> {
        // `pi` as users write it; exmex spells the constant `PI`.
        let spelled = replace_word(text, "pi", "PI");
        let shown = cut(text);
        let flat = Flat::parse(&spelled).map_err(|e| match syntax_error(text) {
            Some(what) => format!("`{shown}` does not parse: {what}"),
            None => format!(
                "`{shown}` does not parse (the formula parser says: {})",
                cut(&e.to_string())
            ),
        })?;
        let mut slots = Vec::new();
        for name in flat.var_names() {
            match allowed.iter().position(|a| a == name) {
                Some(k) => slots.push(k),
                None => {
                    return Err(format!(
                        "`{shown}` names `{}`, which is not a variable here (allowed: {}; constants: pi, E)",
                        cut(name),
                        allowed.join(", ")
                    ));
                }
            }
        }
        Ok(Expression {
            text: text.to_string(),
            flat,
            slots,
        })
    }

    /// The formula's value for the allowed variables' values `vars` (in the
    /// order given to [`Expression::parse`]); NaN where it is undefined.
    pub fn eval(&self, vars: &[f64]) -> f64 {
        let mut args = [0.0f64; 8];
        for (a, &k) in args.iter_mut().zip(&self.slots) {
            *a = vars[k];
        }
        self.flat.eval(&args[..self.slots.len()]).unwrap_or(f64::NAN)
    }

    pub fn text(&self) -> &str {
        &self.text
    }
}

/// What is wrong with `text`'s syntax, with the 1-based column, or `None`
/// where the recogniser finds nothing wrong. The grammar:
///
/// ```text
///   sum     := product (('+' | '-') product)*
///   product := unary (('*' | '/') unary)*
///   unary   := ('+' | '-')* power
///   power   := atom ('^' unary)?
///   atom    := number | name '(' sum ')' | name | '(' sum ')'
/// ```
///
/// with `name` a variable, a constant or one of exmex's functions. Names
/// are not checked against the allowed variables here ([`Expression::parse`]
/// does that after parsing).
pub fn syntax_error(text: &str) -> Option<String> {
    let functions: Vec<&str> = FloatOpsFactory::<f64>::make()
        .iter()
        .filter(|op| op.has_unary() && op.constant().is_none())
        .map(|op| op.repr())
        .filter(|r| r.chars().all(char::is_alphanumeric))
        .collect();
    let mut r = Recogniser {
        chars: text.char_indices().collect(),
        text,
        at: 0,
        functions,
    };
    match r.sum() {
        Err(m) => Some(m),
        Ok(()) => {
            r.skip_space();
            match r.peek() {
                None => None,
                Some(')') => Some(format!("`)` at column {} closes no `(`", r.column())),
                Some(c) => Some(format!(
                    "`{c}` at column {}: expected an operator (+ - * / ^)",
                    r.column()
                )),
            }
        }
    }
}

/// A recursive-descent recogniser of the formula grammar ([`syntax_error`]).
struct Recogniser<'a> {
    chars: Vec<(usize, char)>,
    text: &'a str,
    at: usize,
    functions: Vec<&'a str>,
}

impl Recogniser<'_> {
    fn peek(&self) -> Option<char> {
        self.chars.get(self.at).map(|&(_, c)| c)
    }

    fn column(&self) -> usize {
        self.at + 1
    }

    fn skip_space(&mut self) {
        while self.peek().is_some_and(char::is_whitespace) {
            self.at += 1;
        }
    }

    fn sum(&mut self) -> Result<(), String> {
        self.product()?;
        loop {
            self.skip_space();
            match self.peek() {
                Some('+' | '-') => {
                    self.at += 1;
                    self.product()?;
                }
                _ => return Ok(()),
            }
        }
    }

    fn product(&mut self) -> Result<(), String> {
        self.unary()?;
        loop {
            self.skip_space();
            match self.peek() {
                Some('*' | '/') => {
                    self.at += 1;
                    self.unary()?;
                }
                _ => return Ok(()),
            }
        }
    }

    fn unary(&mut self) -> Result<(), String> {
        self.skip_space();
        while matches!(self.peek(), Some('+' | '-')) {
            self.at += 1;
            self.skip_space();
        }
        self.atom()?;
        self.skip_space();
        if self.peek() == Some('^') {
            self.at += 1;
            self.unary()?;
        }
        Ok(())
    }

    fn atom(&mut self) -> Result<(), String> {
        self.skip_space();
        let column = self.column();
        let Some(c) = self.peek() else {
            return Err("the formula ends where a number, a name or `(` should follow".to_string());
        };
        if c == '(' {
            self.at += 1;
            self.sum()?;
            self.skip_space();
            return match self.peek() {
                Some(')') => {
                    self.at += 1;
                    Ok(())
                }
                _ => Err(format!("the `(` at column {column} is not closed")),
            };
        }
        let offset = self.chars[self.at].0;
        let n = number_length(&self.text[offset..]);
        if n > 0 {
            let end = offset + n;
            while self.chars.get(self.at).is_some_and(|&(i, _)| i < end) {
                self.at += 1;
            }
            return Ok(());
        }
        if c.is_alphabetic() || c == '_' {
            let start = self.at;
            while self.peek().is_some_and(|c| c.is_alphanumeric() || c == '_') {
                self.at += 1;
            }
            let name: String = self.chars[start..self.at].iter().map(|&(_, c)| c).collect();
            let save = self.at;
            self.skip_space();
            if self.peek() == Some('(') {
                if !self.functions.contains(&name.as_str()) {
                    return Err(format!(
                        "`{name}` at column {column} is not a function (functions: {})",
                        self.functions.join(", ")
                    ));
                }
                return self.atom();
            }
            self.at = save;
            return Ok(());
        }
        Err(format!("`{c}` at column {column}: expected a number, a name or `(`"))
    }
}

/// `text` with each whole-word `from` replaced by `to`.
fn replace_word(text: &str, from: &str, to: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let chars: Vec<char> = text.chars().collect();
    let f: Vec<char> = from.chars().collect();
    let word = |c: char| c.is_alphanumeric() || c == '_';
    let mut i = 0;
    while i < chars.len() {
        let at_start = i == 0 || !word(chars[i - 1]);
        let matches = chars[i..].starts_with(&f) && chars.get(i + f.len()).is_none_or(|&c| !word(c));
        if at_start && matches {
            out.push_str(to);
            i += f.len();
        } else {
            out.push(chars[i]);
            i += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blankenbach_initial_temperature() {
        let e = Expression::parse("(1 - z) + 0.01*cos(pi*x)*sin(pi*z)", &["x", "z"]).unwrap();
        let (x, z) = (0.3f64, 0.6f64);
        let want = (1.0 - z) + 0.01 * (std::f64::consts::PI * x).cos() * (std::f64::consts::PI * z).sin();
        assert!((e.eval(&[x, z]) - want).abs() < 1e-15);
        // The variables are the caller's order, whatever the formula's.
        let e = Expression::parse("z - 2*x", &["x", "z"]).unwrap();
        assert_eq!(e.eval(&[1.0, 5.0]), 3.0);
    }

    #[test]
    fn scientific_notation_parses() {
        // The initial topography of an SI scene (7 km over a 2800 km wavelength).
        let e = Expression::parse("7000*cos(2*pi*x/2.8e6)", &["x"]).unwrap();
        let x = 3.5e5f64;
        let want = 7000.0 * (2.0 * std::f64::consts::PI * x / 2.8e6).cos();
        assert!((e.eval(&[x]) - want).abs() < 1e-9, "{} vs {want}", e.eval(&[x]));
        for (text, want) in [
            ("1E-3", 1e-3),
            ("2.5e+2", 250.0),
            (".5e1", 5.0),
            ("3.", 3.0),
            ("1e0*2", 2.0),
        ] {
            assert_eq!(Expression::parse(text, &["x"]).unwrap().eval(&[0.0]), want, "{text}");
        }
        // Without digits after it, `e` stays Euler's number: `2*e` is 2e, and `2e` alone
        // (a literal followed by a constant) is refused.
        let e = Expression::parse("2*e", &["x"]).unwrap();
        assert!((e.eval(&[0.0]) - 2.0 * std::f64::consts::E).abs() < 1e-15);
        assert!(Expression::parse("2e", &["x"]).is_err());
    }

    #[test]
    fn unknown_variables_and_bad_syntax_are_named() {
        let err = Expression::parse("y + 1", &["x", "z"]).unwrap_err();
        assert!(err.contains("`y`"), "{err}");
        let err = Expression::parse("(1 - z", &["x", "z"]).unwrap_err();
        assert!(err.contains("does not parse"), "{err}");
        let err = Expression::parse("1 + * x", &["x"]).unwrap_err();
        assert!(err.contains("column 5"), "{err}");
        let err = Expression::parse("2 3", &["x"]).unwrap_err();
        assert!(
            err.contains("column 3") && err.contains("expected an operator"),
            "{err}"
        );
        let err = Expression::parse("sine(x)", &["x"]).unwrap_err();
        assert!(err.contains("`sine` at column 1 is not a function"), "{err}");
        let err = Expression::parse("x)", &["x"]).unwrap_err();
        assert!(err.contains("column 2 closes no"), "{err}");
        let err = Expression::parse("x *", &["x"]).unwrap_err();
        assert!(err.contains("ends where"), "{err}");
        // `pi` inside a word is not the constant.
        assert_eq!(replace_word("pi*x + spin", "pi", "PI"), "PI*x + spin");
    }
}
