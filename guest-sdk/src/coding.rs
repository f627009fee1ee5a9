//! Source encoding declarations (PEP 263). Both tiers read a predicate as UTF-8 text;
//! CPython decodes a file by the declaration in its first two lines, so a file that
//! declares another encoding is another program there (under `unicode_escape` an
//! escaped line inside a comment becomes code). Such files are refused.

/// Encodings that decode ASCII bytes as ASCII: harmless on an all-ASCII source.
const ASCII_COMPATIBLE: &[&str] = &[
    "ascii",
    "us_ascii",
    "646",
    "latin_1",
    "latin1",
    "l1",
    "iso_8859_1",
    "iso8859_1",
    "iso_latin_1",
    "cp1252",
    "windows_1252",
];

/// Names Python's codec registry maps to UTF-8 (after lower-casing and `-` to `_`).
const UTF8: &[&str] = &[
    "utf_8",
    "utf8",
    "u8",
    "utf",
    "utf8_ucs2",
    "utf8_ucs4",
    "cp65001",
];

/// `Err` names the line and the encoding when the source declares one that would make
/// CPython read other text than stpr does.
pub(crate) fn check_declared_encoding(src: &str) -> Result<(), String> {
    let src = src.strip_prefix('\u{feff}').unwrap_or(src);
    // CPython reads the second line's declaration only when the first holds no code;
    // looking at both lines always refuses a few more files, never fewer.
    let candidates = src.split('\n').take(2).enumerate().map(|(i, l)| (i + 1, l));
    for (n, line) in candidates {
        let Some(name) = declared(line) else { continue };
        let key = name.to_ascii_lowercase().replace('-', "_");
        let utf8 = UTF8.contains(&key.as_str()) || key.starts_with("utf_8_");
        if utf8 || (src.is_ascii() && ASCII_COMPATIBLE.contains(&key.as_str())) {
            return Ok(());
        }
        return Err(format!(
            "line {n} declares the source encoding {name:?}: predicates are read as UTF-8, \
             and CPython would decode this file otherwise; remove the declaration or declare utf-8"
        ));
    }
    Ok(())
}

/// The encoding a comment line declares, found as CPython's tokenizer finds it: the
/// line is a comment, and `coding` followed by `:` or `=`, blanks, then a name.
fn declared(line: &str) -> Option<&str> {
    let comment = line.trim_start_matches([' ', '\t', '\x0c']);
    if !comment.starts_with('#') {
        return None;
    }
    let mut rest = comment;
    while let Some(at) = rest.find("coding") {
        let after = &rest[at + "coding".len()..];
        rest = after;
        let Some(value) = after.strip_prefix([':', '=']) else {
            continue;
        };
        let value = value.trim_start_matches([' ', '\t']);
        let end = value
            .find(|c: char| !(c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')))
            .unwrap_or(value.len());
        if end > 0 {
            return Some(&value[..end]);
        }
    }
    None
}
