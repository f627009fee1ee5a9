//! Talking to an LLM: the chat-completions wire format, a live client, and replay.

mod config;
pub mod openai;
mod recorder;
pub mod replay;

pub use config::{LlmConfig, LlmKind};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Message {
    pub role: String,
    pub content: String,
}

impl Message {
    pub fn system(c: impl Into<String>) -> Message {
        Message {
            role: "system".into(),
            content: c.into(),
        }
    }
    pub fn user(c: impl Into<String>) -> Message {
        Message {
            role: "user".into(),
            content: c.into(),
        }
    }
    pub fn assistant(c: impl Into<String>) -> Message {
        Message {
            role: "assistant".into(),
            content: c.into(),
        }
    }
}

/// Sampling parameters; the paper's defaults are temperature 0.2 and top_p 0.7.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Params {
    pub model: String,
    pub temperature: f64,
    pub top_p: f64,
    pub max_tokens: u32,
    pub seed: Option<u64>,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            model: "llama-3.1-70b-instruct".into(),
            temperature: 0.2,
            top_p: 0.7,
            max_tokens: 1024,
            seed: None,
        }
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Usage {
    pub prompt_tokens: Option<u64>,
    pub completion_tokens: Option<u64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Reply {
    pub content: String,
    /// The model the server says answered.
    pub model: Option<String>,
    pub usage: Option<Usage>,
    pub latency_seconds: f64,
    /// Where it came from: "openai", "cache", "replay".
    pub source: String,
}

/// Something that answers a conversation.
pub trait Backend {
    fn name(&self) -> &str;
    fn complete(&mut self, messages: &[Message], params: &Params) -> anyhow::Result<Reply>;
}

/// The key of a conversation: sha256 of its messages as JSON (roles and contents).
pub fn conversation_hash(messages: &[Message]) -> String {
    let json = serde_json::to_string(messages).expect("messages serialise");
    hex::encode(Sha256::digest(json.as_bytes()))
}
