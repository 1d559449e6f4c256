//! `docs/extending.md` stays true: its `rust` blocks are doc-tests of this crate (the file
//! is included under `cfg(doctest)` in `lib.rs`); the only other Rust blocks allowed are
//! `rust,ignore` excerpts of crate-internal code whose first line names their source file,
//! and each must appear there verbatim.

use std::path::PathBuf;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The fenced blocks of `text`: (info string, body), with the fence's indentation removed
/// from every line of the body.
fn blocks(text: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut open: Option<(usize, String, String)> = None;
    for line in text.lines() {
        let trimmed = line.trim_start();
        let indent = line.len() - trimmed.len();
        match &mut open {
            None => {
                if let Some(info) = trimmed.strip_prefix("```") {
                    open = Some((indent, info.trim().to_string(), String::new()));
                }
            }
            Some((ind, info, body)) => {
                if trimmed == "```" {
                    out.push((std::mem::take(info), std::mem::take(body)));
                    open = None;
                } else {
                    body.push_str(line.get(*ind..).unwrap_or(trimmed));
                    body.push('\n');
                }
            }
        }
    }
    assert!(open.is_none(), "an unclosed code block");
    out
}

#[test]
fn rust_blocks_are_doctests_or_verbatim_excerpts() {
    let text = std::fs::read_to_string(repo().join("docs/extending.md")).unwrap();
    let all = blocks(&text);
    let doctests = all.iter().filter(|(info, _)| info == "rust").count();
    // A model, a sensor and an estimator.
    assert!(doctests >= 3, "{doctests} doc-tests");
    let mut excerpts = 0;
    for (info, body) in &all {
        if !info.starts_with("rust") || info == "rust" {
            continue;
        }
        assert_eq!(
            info, "rust,ignore",
            "only doc-tests and checked excerpts: {body}"
        );
        let (first, rest) = body.split_once('\n').unwrap();
        let path = first
            .strip_prefix("// ")
            .unwrap_or_else(|| panic!("an excerpt names its file on its first line: {first}"));
        let source =
            std::fs::read_to_string(repo().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"));
        assert!(
            source.contains(rest),
            "the excerpt of {path} is not verbatim in it:\n{rest}"
        );
        excerpts += 1;
    }
    assert!(excerpts >= 1, "the figure's excerpt");
}
