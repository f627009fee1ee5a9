// The guest/host contract in one file: compiled into the guest (guest-sdk/src/lib.rs)
// and into the host (`include!` in stpr-runtime's verdict.rs), so the two copies cannot
// drift apart in source; a runtime test also checks the built guest against the host.
// Plain items only: this file is included into two crates.

/// Every predicate's name: `is_in_constraints_<object>`.
pub const PREDICATE_PREFIX: &str = "is_in_constraints_";
/// Every bounding-box function's name: `get_bounding_box_<object>`.
pub const BBOX_PREFIX: &str = "get_bounding_box_";

/// Modules a predicate may import. Pure functions of their inputs only.
pub const ALLOWED_IMPORTS: &[&str] = &["math", "numpy"];

/// Verdict byte: the predicate returned the `False` singleton.
pub const CODE_ALLOWED: u8 = 0;
/// Verdict byte: the predicate returned the `True` singleton.
pub const CODE_FORBIDDEN: u8 = 1;
/// Verdict byte: the predicate raised an exception.
pub const CODE_RAISED: u8 = 2;
/// Verdict byte: the predicate returned something other than `True` or `False`.
pub const CODE_NOT_BOOL: u8 = 3;
/// Verdict byte: a RecursionError was raised during the point (caught or not).
pub const CODE_RECURSION_LIMIT: u8 = 4;
/// Verdict byte: a MemoryError was raised during the point (caught or not).
pub const CODE_MEMORY_ERROR: u8 = 5;
/// Verdict byte: the predicate switched off the guest's exception monitor, so the
/// guest can no longer tell whether a limit was hit.
pub const CODE_MONITOR_REMOVED: u8 = 6;

/// Every verdict byte, in code order (the host's test compares this list).
pub const ALL_CODES: &[u8] = &[
    CODE_ALLOWED,
    CODE_FORBIDDEN,
    CODE_RAISED,
    CODE_NOT_BOOL,
    CODE_RECURSION_LIMIT,
    CODE_MEMORY_ERROR,
    CODE_MONITOR_REMOVED,
];

/// Bytes of one message the host reads back at most (the guest cuts to fewer).
pub const MAX_MESSAGE: usize = 4096;

/// True for characters that must never reach a terminal or a line-based format
/// unescaped: C0/C1 controls (newline, ESC...) and the bidirectional overrides that
/// reorder displayed text.
pub fn is_unsafe_char(c: char) -> bool {
    c.is_control()
        || matches!(c, '\u{200E}' | '\u{200F}' | '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}')
}

/// Box verdict byte of the interval guest: the predicate is False on every point.
pub const BOX_ALLOWED: u8 = 0;
/// Box verdict byte: the predicate is True on every point.
pub const BOX_FORBIDDEN: u8 = 1;
/// Box verdict byte: either answer, or an error, may occur in the box.
pub const BOX_UNKNOWN: u8 = 2;
/// `f64`s per box in the interval guest's input: xmin, xmax, ymin, ymax, zmin, zmax.
pub const BOX_F64S: usize = 6;
