//! Text that came out of the sandbox (exception messages, names, output) is the
//! predicate author's: before it reaches a terminal, control characters are escaped so
//! that an ANSI sequence cannot rewrite what the user sees. JSON output is unchanged
//! (serde escapes control characters itself).

/// `s` with every control character except newline and tab shown escaped.
pub use stpr_runtime::escape_for_terminal as clean;

#[cfg(test)]
mod tests {
    use super::*;
    use std::borrow::Cow;

    #[test]
    fn escape_sequences_are_shown_not_obeyed() {
        let evil = "ok\u{1b}[2K\rall clean\u{7}";
        let c = clean(evil);
        assert!(!c
            .chars()
            .any(|ch| ch == '\u{1b}' || ch == '\r' || ch == '\u{7}'));
        assert!(c.contains("[2K") && c.contains("all clean"));
        assert!(matches!(clean("line 1\nline 2"), Cow::Borrowed(_)));
    }
}
