//! Text that came out of the sandbox (exception messages, names, output) is the
//! predicate author's: before it reaches a terminal, control characters are escaped so
//! that an ANSI sequence cannot rewrite what the user sees. JSON output is unchanged
//! (serde escapes control characters itself).

use std::borrow::Cow;

/// `s` with every control character except newline and tab shown as `\u{..}`.
pub fn clean(s: &str) -> Cow<'_, str> {
    if !s.chars().any(|c| c.is_control() && c != '\n' && c != '\t') {
        return Cow::Borrowed(s);
    }
    Cow::Owned(
        s.chars()
            .map(|c| {
                if c.is_control() && c != '\n' && c != '\t' {
                    c.escape_unicode().to_string()
                } else {
                    c.to_string()
                }
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_sequences_are_shown_not_obeyed() {
        let evil = "ok\u{1b}[2K\rall clean\u{7}";
        let c = clean(evil);
        assert!(!c.chars().any(|ch| ch == '\u{1b}' || ch == '\r' || ch == '\u{7}'));
        assert!(c.contains("\\u{1b}[2K") && c.contains("all clean"));
        assert!(matches!(clean("line 1\nline 2"), Cow::Borrowed(_)));
    }
}
