//! Which LLM a run asks, and how: the one configuration that the CLI's flags fill in
//! and that `generate`, `plan` and `eval` take.

use std::path::PathBuf;
use std::time::Duration;

use super::openai::{ClientConfig, OpenAiBackend};
use super::recorder::Recorder;
use super::replay::ReplayBackend;
use super::{Backend, Params};
use crate::defaults;
use crate::prompts::{self, Templates};
use crate::scenario::Scenario;
use crate::InputError;

/// Where replies come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LlmKind {
    /// Stored replies (offline; the default).
    Replay,
    /// A live OpenAI-compatible chat-completions server.
    Openai,
}

/// Everything about the LLM side of a run.
#[derive(Clone, Debug)]
pub struct LlmConfig {
    /// Replay or a live server.
    pub kind: LlmKind,
    /// e.g. `http://127.0.0.1:8000/v1` (vLLM), `http://127.0.0.1:11434/v1` (Ollama).
    pub base_url: String,
    /// The model asked for.
    pub model: String,
    /// The environment variable that holds the API key (never printed).
    pub api_key_env: String,
    /// Sampling temperature.
    pub temperature: f64,
    /// Nucleus sampling.
    pub top_p: f64,
    /// Tokens one reply may use.
    pub max_tokens: u32,
    /// Sent to servers that support it.
    pub seed: Option<u64>,
    /// Connecting to the server.
    pub connect_timeout: Duration,
    /// Waiting for a reply.
    pub read_timeout: Duration,
    /// Retries on 429 and 5xx.
    pub retries: u32,
    /// Repair turns after a reply fails validation.
    pub max_repairs: u32,
    /// Answer repeated live requests from the reply cache (opt-in: a cached reply is
    /// the same answer again, not a new one).
    pub cache: bool,
    /// Store live replies in the scenario's replies file, for replay.
    pub record: bool,
    /// The user's own prompt templates (a directory like prompts/).
    pub prompts: Option<PathBuf>,
}

impl Default for LlmConfig {
    fn default() -> Self {
        LlmConfig {
            kind: LlmKind::Replay,
            base_url: defaults::LLM_BASE_URL.into(),
            model: defaults::LLM_MODEL.into(),
            api_key_env: defaults::LLM_API_KEY_ENV.into(),
            temperature: defaults::LLM_TEMPERATURE,
            top_p: defaults::LLM_TOP_P,
            max_tokens: defaults::LLM_MAX_TOKENS,
            seed: None,
            connect_timeout: Duration::from_secs_f64(defaults::LLM_CONNECT_TIMEOUT_S),
            read_timeout: Duration::from_secs_f64(defaults::LLM_READ_TIMEOUT_S),
            retries: defaults::LLM_RETRIES,
            max_repairs: defaults::MAX_REPAIRS,
            cache: false,
            record: false,
            prompts: None,
        }
    }
}

impl LlmConfig {
    /// The sampling parameters sent with each request.
    pub fn params(&self) -> Params {
        Params {
            model: self.model.clone(),
            temperature: self.temperature,
            top_p: self.top_p,
            max_tokens: self.max_tokens,
            seed: self.seed,
        }
    }

    /// The prompt templates: the user's, or the stock ones.
    pub fn templates(&self) -> Result<Templates, InputError> {
        Templates::load(self.prompts.as_deref().unwrap_or(&prompts::default_dir()))
    }

    /// The backend that answers for scenario `s`.
    pub fn backend(&self, s: &Scenario) -> anyhow::Result<Box<dyn Backend>> {
        Ok(match self.kind {
            LlmKind::Replay => Box::new(ReplayBackend::open(&s.replies_path())?),
            LlmKind::Openai => {
                let live = OpenAiBackend::new(ClientConfig {
                    base_url: self.base_url.clone(),
                    api_key_env: self.api_key_env.clone(),
                    connect_timeout: self.connect_timeout,
                    read_timeout: self.read_timeout,
                    retries: self.retries,
                    cache_dir: if self.cache {
                        crate::llm_cache_dir()
                    } else {
                        None
                    },
                    ..ClientConfig::default()
                })?;
                if self.record {
                    Box::new(Recorder::new(live, s.replies_path(), s.id()))
                } else {
                    Box::new(live)
                }
            }
        })
    }
}
