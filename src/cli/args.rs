//! Flags shared by several commands, the checks clap runs on values before anything
//! is built, and their conversion into the library's configuration types.

use std::path::PathBuf;
use std::time::Duration;

use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, ValueEnum};
use stpr::defaults;
use stpr::llm::{LlmConfig, LlmKind};
use stpr::pipeline::{PlannerKind, Sampling};
use stpr::scenario::BodyModel;

/// A finite number greater than zero.
pub fn positive(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v > 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(format!("must be a finite number above 0, got {s}"))
    }
}

/// A finite number not below zero.
pub fn non_negative(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v >= 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(format!("must be a finite number, 0 or above, got {s}"))
    }
}

/// A whole number of at least 1.
pub fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(v) if v >= 1 => Ok(v),
        Ok(_) => Err("must be at least 1, got 0".into()),
        Err(_) => Err(format!("'{s}' is not a whole number of at least 1")),
    }
}

/// `cylinder` or `sphere`.
pub fn body_parser() -> impl clap::builder::TypedValueParser<Value = BodyModel> {
    PossibleValuesParser::new(["cylinder", "sphere"])
        .map(|s| s.parse::<BodyModel>().expect("a listed body model parses"))
}

/// `astar` or `rrtstar`.
pub fn planner_parser() -> impl clap::builder::TypedValueParser<Value = PlannerKind> {
    PossibleValuesParser::new(PlannerKind::ALL.map(PlannerKind::as_str))
        .map(|s| s.parse::<PlannerKind>().expect("a listed planner parses"))
}

/// `auto`, `certified` or `random`.
pub fn sampling_parser() -> impl clap::builder::TypedValueParser<Value = Sampling> {
    PossibleValuesParser::new(Sampling::ALL.map(Sampling::as_str))
        .map(|s| s.parse::<Sampling>().expect("a listed mode parses"))
}

/// Sandbox limits shared by the commands that run predicates.
#[derive(Args, Clone, Debug, Default)]
pub struct LimitArgs {
    /// Fuel one point may use (default 10,000,000; about 12 fuel per ns).
    #[arg(long, value_name = "F", value_parser = clap::value_parser!(u64).range(1..))]
    pub fuel: Option<u64>,
    /// Linear memory cap of the guest, MiB (default 256).
    #[arg(long, value_name = "M", value_parser = clap::value_parser!(u64).range(1..=4096))]
    pub memory_mb: Option<u64>,
    /// Wall-clock deadline of one call into the sandbox, ms (default 10,000).
    #[arg(long, value_name = "T", value_parser = clap::value_parser!(u64).range(1..))]
    pub deadline_ms: Option<u64>,
    #[command(flatten)]
    pub tier: TierArg,
}

/// Which tier runs the predicates.
#[derive(Args, Clone, Copy, Debug, Default)]
pub struct TierArg {
    /// auto: compiled when the predicate compiles (else interpreted, with the reason in
    /// its audit); compiled: refuse predicates that do not compile; interpreted:
    /// always RustPython.
    #[arg(long = "tier", value_name = "TIER", default_value = "auto", value_parser = tier_parser())]
    pub tier: stpr_runtime::Tier,
}

/// `auto`, `compiled` or `interpreted`.
pub fn tier_parser() -> impl clap::builder::TypedValueParser<Value = stpr_runtime::Tier> {
    PossibleValuesParser::new(["auto", "compiled", "interpreted"]).map(|s| {
        s.parse::<stpr_runtime::Tier>()
            .expect("a listed tier parses")
    })
}

impl TierArg {
    /// A sandbox with the default limits on this tier.
    pub fn sandbox(&self) -> anyhow::Result<stpr_runtime::Sandbox> {
        LimitArgs {
            tier: *self,
            ..Default::default()
        }
        .sandbox()
    }
}

impl From<&LimitArgs> for stpr_runtime::Limits {
    fn from(a: &LimitArgs) -> Self {
        let mut l = stpr_runtime::Limits::default();
        if let Some(f) = a.fuel {
            l.fuel_per_point = f;
        }
        if let Some(m) = a.memory_mb {
            l.memory_bytes = m << 20;
        }
        if let Some(t) = a.deadline_ms {
            l.deadline = Duration::from_millis(t);
        }
        l
    }
}

impl LimitArgs {
    /// A sandbox with these limits.
    pub fn sandbox(&self) -> anyhow::Result<stpr_runtime::Sandbox> {
        super::noted(stpr_runtime::Sandbox::with_options(
            stpr_runtime::SandboxOptions {
                limits: self.into(),
                tier: self.tier.tier,
                ..Default::default()
            },
        ))
    }
}

/// Where replies come from.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum LlmArg {
    /// Stored replies (offline; the default).
    Replay,
    /// A live OpenAI-compatible chat-completions server.
    Openai,
}

/// The LLM flags of generate, plan and eval.
#[derive(Args, Clone, Debug)]
pub struct LlmArgs {
    #[arg(long, value_enum, default_value = "replay")]
    pub llm: LlmArg,
    /// e.g. http://127.0.0.1:8000/v1 (vLLM), http://127.0.0.1:11434/v1 (Ollama).
    #[arg(long, default_value = defaults::LLM_BASE_URL)]
    pub base_url: String,
    #[arg(long, default_value = defaults::LLM_MODEL)]
    pub model: String,
    /// The environment variable that holds the API key (never printed).
    #[arg(long, default_value = defaults::LLM_API_KEY_ENV)]
    pub api_key_env: String,
    #[arg(long, default_value_t = defaults::LLM_TEMPERATURE, value_parser = non_negative)]
    pub temperature: f64,
    #[arg(long, default_value_t = defaults::LLM_TOP_P, value_parser = positive)]
    pub top_p: f64,
    #[arg(long, default_value_t = defaults::LLM_MAX_TOKENS, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_tokens: u32,
    /// Sent to servers that support it.
    #[arg(long)]
    pub llm_seed: Option<u64>,
    #[arg(long, default_value_t = defaults::LLM_CONNECT_TIMEOUT_S, value_parser = positive)]
    pub connect_timeout_s: f64,
    #[arg(long, default_value_t = defaults::LLM_READ_TIMEOUT_S, value_parser = positive)]
    pub read_timeout_s: f64,
    /// Retries on 429 and 5xx.
    #[arg(long, default_value_t = defaults::LLM_RETRIES)]
    pub retries: u32,
    /// Repair turns after a reply fails validation.
    #[arg(long, default_value_t = defaults::MAX_REPAIRS)]
    pub max_repairs: u32,
    /// Answer repeated live requests from the reply cache (off by default: a cached
    /// reply is not a new answer; `stpr eval` never uses it).
    #[arg(long)]
    pub cache: bool,
    /// Store live replies in the scenario's replies file, for replay.
    #[arg(long)]
    pub record: bool,
    /// Your own prompt templates (a directory like prompts/).
    #[arg(long, value_name = "DIR")]
    pub prompts: Option<PathBuf>,
}

impl From<&LlmArgs> for LlmConfig {
    fn from(a: &LlmArgs) -> Self {
        LlmConfig {
            kind: match a.llm {
                LlmArg::Replay => LlmKind::Replay,
                LlmArg::Openai => LlmKind::Openai,
            },
            base_url: a.base_url.clone(),
            model: a.model.clone(),
            api_key_env: a.api_key_env.clone(),
            temperature: a.temperature,
            top_p: a.top_p,
            max_tokens: a.max_tokens,
            seed: a.llm_seed,
            connect_timeout: Duration::from_secs_f64(a.connect_timeout_s),
            read_timeout: Duration::from_secs_f64(a.read_timeout_s),
            retries: a.retries,
            max_repairs: a.max_repairs,
            cache: a.cache,
            record: a.record,
            prompts: a.prompts.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Only {
        #[command(flatten)]
        llm: LlmArgs,
    }

    #[test]
    fn the_flags_defaults_are_the_librarys() {
        let from_flags = LlmConfig::from(&Only::parse_from(["stpr"]).llm);
        let lib = LlmConfig::default();
        assert_eq!(format!("{from_flags:?}"), format!("{lib:?}"));
    }

    #[test]
    fn numbers_are_checked() {
        assert!(positive("0").is_err() && positive("-1").is_err() && positive("inf").is_err());
        assert!(positive("nan").is_err() && positive("x").is_err());
        assert_eq!(positive("0.05"), Ok(0.05));
        assert!(non_negative("0").is_ok() && non_negative("-0.1").is_err());
        assert!(at_least_one("0").is_err() && at_least_one("-3").is_err());
        assert_eq!(at_least_one("20"), Ok(20));
    }
}
