//! Source files, spans and diagnostics rendered with a caret under the
//! offending source, in the style of rustc:
//!
//! ```text
//! error: unknown symbol `J_X`
//!  --> models/beanie.model:7:35
//!   |
//! 7 | lagrangian = 1/2*m*|p_f'|^2 + 1/2*J_X*theta'^2
//!   |                                   ^^^ not declared
//!   = hint: did you mean `J_J`?
//! ```
//!
//! Rendering is deterministic (no colours, no terminal probing), so rendered
//! messages can be snapshot-tested.

use std::fmt;

/// Index of a file in [`Sources`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SourceId(pub u32);

/// A byte range in one source file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Span {
    /// The file.
    pub file: SourceId,
    /// First byte.
    pub start: u32,
    /// One past the last byte.
    pub end: u32,
}

impl Span {
    /// A span in `file`.
    pub fn new(file: SourceId, start: usize, end: usize) -> Span {
        Span {
            file,
            start: start as u32,
            end: end.max(start) as u32,
        }
    }

    /// The smallest span covering both (same file assumed).
    pub fn to(self, other: Span) -> Span {
        Span {
            file: self.file,
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }
}

/// One loaded source file.
#[derive(Debug, Clone)]
pub struct SourceFile {
    /// The name shown in messages (the path as given).
    pub name: String,
    /// The text.
    pub text: String,
}

/// The files a diagnostic may point into.
#[derive(Debug, Clone, Default)]
pub struct Sources {
    files: Vec<SourceFile>,
}

impl Sources {
    /// No files.
    pub fn new() -> Sources {
        Sources::default()
    }

    /// Adds a file and returns its id.
    pub fn add(&mut self, name: impl Into<String>, text: impl Into<String>) -> SourceId {
        self.files.push(SourceFile {
            name: name.into(),
            text: text.into(),
        });
        SourceId(self.files.len() as u32 - 1)
    }

    /// A file by id.
    pub fn get(&self, id: SourceId) -> &SourceFile {
        &self.files[id.0 as usize]
    }

    /// The text a span covers.
    pub fn slice(&self, span: Span) -> &str {
        let text = &self.get(span.file).text;
        let (s, e) = (span.start as usize, span.end as usize);
        text.get(s.min(text.len())..e.min(text.len())).unwrap_or("")
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, file: SourceId, byte: usize) -> (usize, usize) {
        let text = &self.get(file).text;
        let mut byte = byte.min(text.len());
        while !text.is_char_boundary(byte) {
            byte -= 1;
        }
        let before = &text[..byte];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        (line, before[line_start..].chars().count() + 1)
    }

    /// The text of a 1-based line, with tabs and control characters made
    /// printable so the caret line stays aligned.
    pub fn line_text(&self, file: SourceId, line: usize) -> String {
        self.get(file)
            .text
            .split('\n')
            .nth(line - 1)
            .unwrap_or("")
            .trim_end_matches('\r')
            .chars()
            .map(printable)
            .collect()
    }
}

fn printable(c: char) -> char {
    match c {
        '\t' => ' ',
        c if c.is_control() => '?',
        c => c,
    }
}

/// A secondary location shown under a diagnostic ("first declared here").
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Note {
    /// Where.
    pub span: Span,
    /// What it is.
    pub message: String,
}

/// One problem in a source file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    /// What is wrong, in one line.
    pub message: String,
    /// Where; `None` for problems not tied to a place (an unreadable file).
    pub span: Option<Span>,
    /// A short label printed after the caret.
    pub label: Option<String>,
    /// How to fix it, where a hint helps.
    pub hint: Option<String>,
    /// Related locations.
    pub notes: Vec<Note>,
}

impl Diagnostic {
    /// An error at a span.
    pub fn error(span: Span, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            message: message.into(),
            span: Some(span),
            label: None,
            hint: None,
            notes: Vec::new(),
        }
    }

    /// An error with no source location.
    pub fn global(message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            message: message.into(),
            span: None,
            label: None,
            hint: None,
            notes: Vec::new(),
        }
    }

    /// Adds the caret label.
    pub fn label(mut self, label: impl Into<String>) -> Diagnostic {
        self.label = Some(label.into());
        self
    }

    /// Adds a hint.
    pub fn hint(mut self, hint: impl Into<String>) -> Diagnostic {
        self.hint = Some(hint.into());
        self
    }

    /// Adds a related location.
    pub fn note(mut self, span: Span, message: impl Into<String>) -> Diagnostic {
        self.notes.push(Note {
            span,
            message: message.into(),
        });
        self
    }
}

/// Diagnostics together with the sources they point into; `Display`
/// renders them all.
#[derive(Debug, Clone)]
pub struct Diagnostics {
    /// The files.
    pub sources: Sources,
    /// The problems, in source order.
    pub items: Vec<Diagnostic>,
}

impl Diagnostics {
    /// Renders one diagnostic.
    pub fn render_one(&self, d: &Diagnostic, out: &mut String) {
        out.push_str("error: ");
        out.push_str(&d.message);
        out.push('\n');
        let mut gutter = 1;
        if let Some(span) = d.span {
            let (line, _) = self.sources.line_col(span.file, span.start as usize);
            gutter = line.to_string().len();
            for n in &d.notes {
                let (l, _) = self.sources.line_col(n.span.file, n.span.start as usize);
                gutter = gutter.max(l.to_string().len());
            }
            self.snippet(span, d.label.as_deref(), gutter, out);
            for n in &d.notes {
                out.push_str(&format!("{:gutter$} = note: {}\n", "", n.message));
                self.snippet(n.span, None, gutter, out);
            }
        }
        if let Some(h) = &d.hint {
            out.push_str(&format!("{:gutter$} = hint: {h}\n", ""));
        }
    }

    fn snippet(&self, span: Span, label: Option<&str>, gutter: usize, out: &mut String) {
        let file = self.sources.get(span.file);
        let (line, col) = self.sources.line_col(span.file, span.start as usize);
        let (end_line, end_col) = self.sources.line_col(span.file, span.end as usize);
        let text = self.sources.line_text(span.file, line);
        let width = if end_line == line {
            end_col.saturating_sub(col).max(1)
        } else {
            (text.chars().count() + 1).saturating_sub(col).max(1)
        };
        out.push_str(&format!("{:gutter$}--> {}:{line}:{col}\n", "", file.name));
        out.push_str(&format!("{:gutter$} |\n", ""));
        out.push_str(&format!("{line:>gutter$} | {text}\n"));
        out.push_str(&format!(
            "{:gutter$} | {}{}",
            "",
            " ".repeat(col - 1),
            "^".repeat(width)
        ));
        if let Some(l) = label {
            out.push(' ');
            out.push_str(l);
        }
        out.push('\n');
    }

    /// Number of problems.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// Most diagnostics rendered in full; the rest are counted.
pub const MAX_RENDERED: usize = 50;

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut out = String::new();
        for (i, d) in self.items.iter().take(MAX_RENDERED).enumerate() {
            if i > 0 {
                out.push('\n');
            }
            self.render_one(d, &mut out);
        }
        if self.items.len() > MAX_RENDERED {
            out.push_str(&format!(
                "\n... and {} more\n",
                self.items.len() - MAX_RENDERED
            ));
        }
        if self.items.len() > 1 {
            out.push_str(&format!("\n{} problems found\n", self.items.len()));
        }
        f.write_str(out.trim_end_matches('\n'))
    }
}

impl std::error::Error for Diagnostics {}

/// The closest of `candidates` to `name` by edit distance, if close enough
/// to be a likely typo (for "did you mean" hints).
pub fn did_you_mean<'a>(
    name: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    let limit = (name.chars().count() / 3).clamp(1, 3);
    let mut best: Option<(usize, &str)> = None;
    for c in candidates {
        if c == name {
            continue;
        }
        let d = edit_distance(name, c);
        let lower = name.eq_ignore_ascii_case(c);
        if (d <= limit || lower) && best.is_none_or(|(bd, bc)| (d, c) < (bd, bc)) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_caret_label_and_hint() {
        let mut s = Sources::new();
        let f = s.add("m.model", "model m\nlagrangian = J_X*theta'^2\n");
        let start = "model m\nlagrangian = ".len();
        let d = Diagnostic::error(Span::new(f, start, start + 3), "unknown symbol `J_X`")
            .label("not declared")
            .hint("did you mean `J_J`?");
        let ds = Diagnostics {
            sources: s,
            items: vec![d],
        };
        assert_eq!(
            ds.to_string(),
            "error: unknown symbol `J_X`\n --> m.model:2:14\n  |\n2 | lagrangian = J_X*theta'^2\n  |              ^^^ not declared\n  = hint: did you mean `J_J`?"
        );
    }

    #[test]
    fn suggestions() {
        assert_eq!(did_you_mean("J_X", ["J_J", "J_B", "m"]), Some("J_B"));
        assert_eq!(did_you_mean("thta", ["theta", "phi"]), Some("theta"));
        assert_eq!(did_you_mean("q", ["theta", "phi"]), None);
    }
}
