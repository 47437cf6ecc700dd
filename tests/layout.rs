//! The layout rules of the developers' guide, checked on the source tree itself: no file in
//! `src/`, `core/src/`, `tests/`, `benches/` or `examples/` over 700 lines, no function there
//! over 100 lines, no `too_many_arguments` allowance, and
//! the inference side (`estimator`, `checkpoint`, `servo`) does not import the training code.
//!
//! The function lengths come from a small Rust lexer (comments, strings, raw strings, char
//! literals and lifetimes are skipped before braces are counted), itself tested below on
//! snippets whose lengths are known.

use std::path::{Path, PathBuf};

const MAX_FILE_LINES: usize = 700;
const MAX_FN_LINES: usize = 100;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn src_files() -> Vec<PathBuf> {
    files_under(&["src", "core/src"])
}

/// The tests, benchmarks and examples, held to the same rules as the library.
fn test_files() -> Vec<PathBuf> {
    files_under(&["tests", "benches", "examples"])
}

fn files_under(dirs: &[&str]) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for dir in dirs {
        rust_files(&root.join(dir), &mut files);
    }
    files.sort();
    assert!(
        files.len() > 20,
        "found only {} files under {dirs:?}",
        files.len()
    );
    files
}

/// The source with comments, string and char literals blanked to spaces (newlines kept), so
/// that braces and keywords can be found by plain scanning.
fn code_only(src: &str) -> String {
    let b: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == '/' && b.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if b[i] == '*' && b.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
        } else if let Some(j) = (c == 'r' && !ident_before(&b, i))
            .then(|| raw_string_end(&b, i))
            .flatten()
        {
            for &ch in &b[i..j] {
                out.push(blank(ch));
            }
            i = j;
        } else if c == '"' {
            out.push(' ');
            i += 1;
            while i < b.len() && b[i] != '"' {
                if b[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < b.len() {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c == '\'' {
            // A char literal ('x', '\n', '\u{7b}') or a lifetime ('a).
            let end = if next == Some('\\') {
                (i + 2..b.len()).find(|&k| b[k] == '\'')
            } else if b.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(e) => {
                    for _ in i..=e {
                        out.push(' ');
                    }
                    i = e + 1;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

/// Where the raw string literal that starts at `b[i]` (`r"…"`, `r#"…"#`) ends (one past its last
/// character), or `None` when no raw string starts there.
fn raw_string_end(b: &[char], i: usize) -> Option<usize> {
    let mut j = i + 1;
    let mut hashes = 0;
    while b.get(j) == Some(&'#') {
        hashes += 1;
        j += 1;
    }
    if b.get(j) != Some(&'"') {
        return None;
    }
    j += 1;
    while j < b.len() {
        if b[j] == '"' && (0..hashes).all(|k| b.get(j + 1 + k) == Some(&'#')) {
            return Some(j + 1 + hashes);
        }
        j += 1;
    }
    Some(b.len())
}

fn ident_before(b: &[char], i: usize) -> bool {
    i > 0 && (b[i - 1].is_alphanumeric() || b[i - 1] == '_')
}

/// Every function with a body: (name, first line, number of lines from `fn` to its closing
/// brace).
fn functions(src: &str) -> Vec<(String, usize, usize)> {
    let code = code_only(src);
    let chars: Vec<char> = code.chars().collect();
    let line_of = |pos: usize| chars[..pos].iter().filter(|&&c| c == '\n').count() + 1;
    let mut found = Vec::new();
    let mut i = 0;
    while i + 3 < chars.len() {
        let is_fn = chars[i] == 'f'
            && chars[i + 1] == 'n'
            && chars[i + 2].is_whitespace()
            && !ident_before(&chars, i);
        if !is_fn {
            i += 1;
            continue;
        }
        let name: String = chars[i + 3..]
            .iter()
            .skip_while(|c| c.is_whitespace())
            .take_while(|c| c.is_alphanumeric() || **c == '_')
            .collect();
        // The body starts at the first `{` before a `;` (a declaration without a body).
        let mut j = i;
        while j < chars.len() && chars[j] != '{' && chars[j] != ';' {
            j += 1;
        }
        if j >= chars.len() || chars[j] == ';' || name.is_empty() {
            i += 2;
            continue;
        }
        let mut depth = 0;
        let mut k = j;
        while k < chars.len() {
            match chars[k] {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        break;
                    }
                }
                _ => {}
            }
            k += 1;
        }
        let (first, last) = (line_of(i), line_of(k.min(chars.len() - 1)));
        found.push((name, first, last - first + 1));
        i += 2; // nested functions are found too
    }
    found
}

fn rel(path: &Path) -> String {
    path.strip_prefix(env!("CARGO_MANIFEST_DIR"))
        .unwrap_or(path)
        .display()
        .to_string()
}

#[test]
fn the_lexer_measures_known_functions() {
    let src = "fn a() {\n    let s = \"}\";\n    let c = '}';\n    // }\n}\n\
               fn b<'x>(v: &'x str) -> &'x str {\n    let r = r#\"{ \"# ;\n    /* { */ v\n}\n\
               fn decl();\nfn c() { if true { 1 } else { 2 }; }\n";
    let f = functions(src);
    let got: Vec<(&str, usize, usize)> = f.iter().map(|(n, a, b)| (n.as_str(), *a, *b)).collect();
    assert_eq!(got, vec![("a", 1, 5), ("b", 6, 4), ("c", 11, 1)]);
}

#[test]
fn no_source_file_is_over_700_lines() {
    let long: Vec<String> = src_files()
        .iter()
        .chain(test_files().iter())
        .filter_map(|p| {
            let n = std::fs::read_to_string(p).unwrap().lines().count();
            (n > MAX_FILE_LINES).then(|| format!("{} ({n} lines)", rel(p)))
        })
        .collect();
    assert!(long.is_empty(), "over {MAX_FILE_LINES} lines: {long:?}");
}

#[test]
fn no_function_is_over_100_lines() {
    let mut long = Vec::new();
    for p in src_files().into_iter().chain(test_files()) {
        let src = std::fs::read_to_string(&p).unwrap();
        for (name, line, n) in functions(&src) {
            if n > MAX_FN_LINES {
                long.push(format!("{}:{line} {name} ({n} lines)", rel(&p)));
            }
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FN_LINES} lines: {long:#?}"
    );
}

#[test]
fn no_too_many_arguments_allowance() {
    let hits: Vec<String> = src_files()
        .iter()
        .filter(|p| {
            std::fs::read_to_string(p)
                .unwrap()
                .contains("too_many_arguments")
        })
        .map(|p| rel(p))
        .collect();
    assert!(
        hits.is_empty(),
        "allow(clippy::too_many_arguments) in {hits:?}"
    );
}

#[test]
fn inference_does_not_import_training() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    // The inference side: the loaded network (`estimator`, once `policy`), the checkpoint
    // format it reads, and the servo.
    let mut files = vec![root.join("estimator.rs")];
    rust_files(&root.join("servo"), &mut files);
    rust_files(&root.join("checkpoint"), &mut files);
    assert!(files.iter().all(|p| p.exists()), "{files:?}");
    let hits: Vec<String> = files
        .iter()
        .filter(|p| {
            let code = code_only(&std::fs::read_to_string(p).unwrap());
            code.contains("crate::train") || code.contains("clf::train")
        })
        .map(|p| rel(p))
        .collect();
    assert!(hits.is_empty(), "policy/servo import train: {hits:?}");
}
