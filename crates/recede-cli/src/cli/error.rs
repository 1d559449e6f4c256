//! Errors of the command line and their exit codes: 2 for bad input, 1 for a failure.

use std::fmt;

use recede::scenario::ScenarioError;

/// Exit code of a successful command.
pub const EXIT_OK: u8 = 0;
/// Exit code of a failure (an I/O error while writing, a solve that failed, a bug).
pub const EXIT_FAILURE: u8 = 1;
/// Exit code of bad input (a bad scenario, CLI value, noise file, output folder ...).
pub const EXIT_BAD_INPUT: u8 = 2;

/// Which kind of error, deciding the exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The user gave something recede cannot use: exit code 2.
    BadInput,
    /// Something went wrong while doing the work: exit code 1.
    Failure,
}

/// An error the command line reports as `error: <message>` on stderr.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CliError {
    /// Bad input or failure.
    pub kind: ErrorKind,
    /// The message, naming the field (or option, or file) and the reason.
    pub message: String,
}

impl CliError {
    /// Bad input (exit code 2).
    pub fn bad_input(message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::BadInput,
            message: message.into(),
        }
    }

    /// A failure (exit code 1).
    pub fn failure(message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::Failure,
            message: message.into(),
        }
    }

    /// The process exit code for this error.
    pub fn exit_code(&self) -> u8 {
        match self.kind {
            ErrorKind::BadInput => EXIT_BAD_INPUT,
            ErrorKind::Failure => EXIT_FAILURE,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl From<ScenarioError> for CliError {
    fn from(e: ScenarioError) -> Self {
        match e {
            // Writing a scenario as TOML is ours to get right, not the user's.
            ScenarioError::Serialize(_) => CliError::failure(e.to_string()),
            _ => CliError::bad_input(e.to_string()),
        }
    }
}

impl From<recede_cli::atomic::OutputError> for CliError {
    fn from(e: recede_cli::atomic::OutputError) -> Self {
        match e {
            recede_cli::atomic::OutputError::Refused(_) => CliError::bad_input(e.to_string()),
            _ => CliError::failure(e.to_string()),
        }
    }
}

/// The longest line of a message echoed as it is; a longer one (a TOML line the user
/// wrote, quoted by the parser) is cut around the column the error points at.
pub const MAX_LINE: usize = 160;
/// The longest line of a message that is not a quoted source line; longer ones (a huge
/// value echoed back) are cut at this length.
pub const MAX_PLAIN_LINE: usize = 600;
/// Numbers written with more characters than this are printed compactly (`1e308`).
const LONG_NUMBER: usize = 24;

/// A message made readable for the terminal:
///
/// - a TOML parse error puts its reason (`missing field `goal_tolerance``) on the first
///   line, with the line and column, instead of after the quoted source;
/// - a quoted source line longer than [`MAX_LINE`] is cut to a window around the error's
///   column (its caret line with it), any other line at [`MAX_PLAIN_LINE`];
/// - a number longer than 24 characters (`1000...0` with 309 digits) is printed in its
///   shortest exponent form (`1e308`).
pub fn tidy(message: &str) -> String {
    let message = hoist_toml_reason(message);
    let message = compact_numbers(&message);
    cut_long_lines(&message)
}

/// `PREFIX: TOML parse error at line L, column C\n<snippet>\nREASON` becomes
/// `PREFIX: REASON (TOML parse error at line L, column C)\n<snippet>`; for a missing field the snippet (which
/// points at the start of the file or table, not at anything the user wrote) is dropped.
fn hoist_toml_reason(message: &str) -> String {
    const MARK: &str = "TOML parse error at ";
    let Some(at) = message.find(MARK) else {
        return message.to_string();
    };
    let (prefix, rest) = message.split_at(at);
    let mut lines: Vec<&str> = rest.lines().collect();
    if lines.len() < 2 {
        return message.to_string();
    }
    let place = lines[0][MARK.len()..].trim().to_string();
    // The reason: the lines after the snippet (which are all `  |` or `N |` lines).
    let first_reason = lines
        .iter()
        .skip(1)
        .position(|l| !is_snippet_line(l))
        .map(|i| i + 1);
    let Some(first_reason) = first_reason else {
        return message.to_string();
    };
    let reason = lines.split_off(first_reason).join("\n");
    let snippet = &lines[1..];
    let mut out = format!("{prefix}{} (TOML parse error at {place})", reason.trim());
    if !reason.starts_with("missing field") {
        for l in snippet {
            out.push('\n');
            out.push_str(l);
        }
    }
    out
}

fn is_snippet_line(line: &str) -> bool {
    let t = line.trim_start();
    match t.split_once('|') {
        Some((num, _)) => num.trim().chars().all(|c| c.is_ascii_digit()),
        None => t.is_empty(),
    }
}

/// Replaces every run of number characters longer than [`LONG_NUMBER`] that parses as a
/// float by its shortest exponent form; not inside a word or a path (`run-000...0/`).
fn compact_numbers(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut token = String::new();
    let flush = |token: &mut String, out: &mut String| {
        let in_word = out
            .chars()
            .last()
            .is_some_and(|c| c.is_alphanumeric() || "/\\_.~".contains(c));
        if token.len() > LONG_NUMBER && !in_word {
            if let Ok(v) = token.parse::<f64>() {
                out.push_str(&compact(v));
                token.clear();
                return;
            }
        }
        out.push_str(token);
        token.clear();
    };
    for c in message.chars() {
        let continues = c.is_ascii_digit()
            || (c == '.' && !token.is_empty())
            || ((c == 'e' || c == 'E') && !token.is_empty() && !token.contains(['e', 'E']))
            || ((c == '-' || c == '+') && (token.is_empty() || token.ends_with(['e', 'E'])));
        if continues {
            token.push(c);
        } else {
            flush(&mut token, &mut out);
            out.push(c);
        }
    }
    flush(&mut token, &mut out);
    out
}

/// A float in its shortest exponent form: `1e308`, `-2.5e-300`, `inf`.
pub fn compact(v: f64) -> String {
    if !v.is_finite() || v == 0.0 || (1e-4..1e16).contains(&v.abs()) {
        return format!("{v}");
    }
    format!("{v:e}")
}

/// Cuts lines longer than [`MAX_LINE`]: a quoted source line (`N | text`) and the caret line
/// below it to the same window around the caret, any other line at its end.
fn cut_long_lines(message: &str) -> String {
    let lines: Vec<&str> = message.lines().collect();
    let mut out: Vec<String> = Vec::with_capacity(lines.len());
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        let caret = lines
            .get(i + 1)
            .filter(|l| l.trim_start().starts_with('|') && l.contains('^'));
        if line.chars().count() > MAX_LINE && line.contains(" | ") && caret.is_some() {
            let caret_line = caret.copied().unwrap_or("");
            let bar = line.find(" | ").map_or(0, |b| b + 3);
            let (head, text) = line.split_at(bar);
            let cbar = caret_line.find("| ").map_or(0, |b| b + 2);
            let (chead, ctext) = caret_line.split_at(cbar.min(caret_line.len()));
            let col = ctext.chars().position(|c| c == '^').unwrap_or(0);
            let width = MAX_LINE.saturating_sub(head.len() + 2).max(20);
            let start = col.saturating_sub(width / 3);
            let window = |s: &str| -> String {
                let total = s.chars().count();
                let mut w: String = s.chars().skip(start).take(width).collect();
                if start > 0 {
                    w.insert(0, '…');
                }
                if start + width < total {
                    w.push('…');
                }
                w
            };
            out.push(format!("{head}{}", window(text)));
            let mut c = window(ctext);
            if start > 0 {
                // The ellipsis takes the place of one character above.
                c = c.replacen('…', " ", 1);
            }
            out.push(format!("{chead}{}", c.trim_end_matches('…')));
            i += 2;
            continue;
        }
        if line.chars().count() > MAX_PLAIN_LINE {
            let cut: String = line.chars().take(MAX_PLAIN_LINE).collect();
            out.push(format!(
                "{cut}… ({} more characters)",
                line.chars().count() - MAX_PLAIN_LINE
            ));
        } else {
            out.push(line.to_string());
        }
        i += 1;
    }
    let mut s = out.join("\n");
    if message.ends_with('\n') {
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_field_is_named_on_the_first_line() {
        let m = "a.toml: TOML parse error at line 1, column 1\n  |\n1 | # comment\n  | ^\n\
                 missing field `goal_tolerance`\n";
        let t = tidy(m);
        assert_eq!(
            t.lines().next().unwrap(),
            "a.toml: missing field `goal_tolerance` (TOML parse error at line 1, column 1)"
        );
        assert!(!t.contains("# comment"), "{t}");
    }

    #[test]
    fn long_numbers_are_compact() {
        let big = format!("1{}", "0".repeat(308));
        assert_eq!(tidy(&format!("dt = {big}, got 40")), "dt = 1e308, got 40");
        assert_eq!(tidy("x = 0.30000000000000004"), "x = 0.30000000000000004");
        let path = format!("runs/r{big}/x");
        assert_eq!(tidy(&path), path, "not inside a path");
        assert_eq!(compact(-2.5e-300), "-2.5e-300");
        assert_eq!(compact(40.0), "40");
    }

    #[test]
    fn long_source_lines_are_cut_around_the_caret() {
        let long = format!("bogus = [{}]", "1,".repeat(400));
        let m = format!(
            "f: TOML parse error at line 9, column 1\n  |\n9 | {long}\n  | ^^^^^\nunknown field `bogus`"
        );
        let t = tidy(&m);
        assert!(
            t.starts_with("f: unknown field `bogus` (TOML parse error at line 9, column 1)"),
            "{t}"
        );
        for l in t.lines() {
            assert!(l.chars().count() <= MAX_LINE + 2, "{l}");
        }
        assert!(t.contains("9 | bogus = [1,1"), "{t}");
        assert!(t.contains("  | ^^^^^"), "{t}");
    }
}
