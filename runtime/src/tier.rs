//! Which engine runs a predicate: the compiled tier (the predicate lowered to stpr-ir
//! inside the guest, then compiled to straight-line Wasm) or the interpreted tier
//! (RustPython in the guest).

use serde::{Deserialize, Serialize};

/// What a load asks for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Tier {
    /// Compiled when the predicate lowers, compiles and agrees with the interpreter on
    /// its bounding box; else interpreted, with the reason in the audit.
    #[default]
    Auto,
    /// Compiled or not loaded at all (the rejection says why).
    Compiled,
    /// Always RustPython.
    Interpreted,
}

impl Tier {
    /// The CLI and config spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Tier::Auto => "auto",
            Tier::Compiled => "compiled",
            Tier::Interpreted => "interpreted",
        }
    }
}

impl std::fmt::Display for Tier {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Tier {
    type Err = String;
    fn from_str(s: &str) -> Result<Tier, String> {
        match s {
            "auto" => Ok(Tier::Auto),
            "compiled" => Ok(Tier::Compiled),
            "interpreted" => Ok(Tier::Interpreted),
            _ => Err(format!(
                "unknown tier {s:?} (auto, compiled or interpreted)"
            )),
        }
    }
}

/// The tier a loaded predicate's points actually run on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TierUsed {
    /// The compiled Wasm module.
    Compiled,
    /// RustPython.
    #[default]
    Interpreted,
}

impl TierUsed {
    /// `"compiled"` or `"interpreted"`.
    pub fn as_str(self) -> &'static str {
        match self {
            TierUsed::Compiled => "compiled",
            TierUsed::Interpreted => "interpreted",
        }
    }
}

impl std::fmt::Display for TierUsed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}
