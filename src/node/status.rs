//! What the node says on its status topic: JSON in a `std_msgs/msg/String`, one object
//! per event, `"event"` naming it.

use serde::Serialize;

/// A mask went out.
#[derive(Clone, Debug, Serialize)]
pub struct MaskPublished {
    /// Always `mask_published`.
    pub event: &'static str,
    /// The scenario's name.
    pub scenario: String,
    /// The topics written.
    pub mask_topic: String,
    pub filter_info_topic: String,
    /// The frame of the mask.
    pub frame: String,
    /// The grid.
    pub width: usize,
    pub height: usize,
    pub resolution: f64,
    pub origin: [f64; 2],
    /// Cells: all, proved free (0), proved blocked and undecided (both 100).
    pub cells: usize,
    pub free: usize,
    pub blocked: usize,
    pub undecided: usize,
    /// Box queries asked of the predicates.
    pub box_queries: usize,
    /// The robot radius the mask keeps, and the heights its body spans.
    pub robot_radius: f64,
    pub z_band: [f64; 2],
    /// Seconds to prove the mask.
    pub seconds: f64,
    /// The predicates, each `name (tier)`.
    pub predicates: Vec<String>,
    /// Anything that made the mask more conservative than it could be (interpreted
    /// predicates, points without an answer).
    pub warnings: Vec<String>,
}

/// Something failed: nothing was published but this.
#[derive(Clone, Debug, Serialize)]
pub struct Failed {
    /// Always `error`.
    pub event: &'static str,
    /// The scenario's name or file.
    pub scenario: String,
    /// Why.
    pub message: String,
}

impl Failed {
    /// The status of a failure.
    pub fn new(scenario: &str, message: String) -> Failed {
        Failed {
            event: "error",
            scenario: scenario.to_string(),
            message,
        }
    }
}

/// As the status topic carries it.
pub fn to_json<T: Serialize>(s: &T) -> String {
    serde_json::to_string(s)
        .unwrap_or_else(|e| format!("{{\"event\":\"error\",\"message\":\"{e}\"}}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failure_is_json_with_its_event() {
        let s = to_json(&Failed::new("s2", "no \"reply\"".into()));
        let v: serde_json::Value = serde_json::from_str(&s).unwrap();
        assert_eq!(v["event"], "error");
        assert_eq!(v["message"], "no \"reply\"");
    }
}
