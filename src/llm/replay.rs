//! Replay: answers from stored replies, keyed by scenario and conversation hash, so the
//! whole pipeline runs with no LLM service.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{conversation_hash, Backend, Message, Params, Reply};
use crate::InputError;

/// A replies file: conversation hash -> the stored reply.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ReplyBook {
    pub scenario: String,
    pub replies: BTreeMap<String, StoredReply>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StoredReply {
    /// Which object's constraint and which attempt, for people reading the file.
    pub object: String,
    pub attempt: u32,
    pub model: Option<String>,
    pub content: String,
}

impl ReplyBook {
    pub fn load(path: &Path) -> Result<ReplyBook, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            InputError(format!(
                "cannot read stored replies {}: {e}",
                path.display()
            ))
        })?;
        serde_json::from_str(&text)
            .map_err(|e| InputError(format!("{}: not a replies file: {e}", path.display())))
    }

    pub fn load_or_default(path: &Path, scenario: &str) -> Result<ReplyBook, InputError> {
        if path.exists() {
            ReplyBook::load(path)
        } else {
            Ok(ReplyBook {
                scenario: scenario.into(),
                replies: BTreeMap::new(),
            })
        }
    }

    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        std::fs::write(path, serde_json::to_string_pretty(self)? + "\n")?;
        Ok(())
    }
}

pub struct ReplayBackend {
    book: ReplyBook,
    path: PathBuf,
}

impl ReplayBackend {
    pub fn open(path: &Path) -> Result<ReplayBackend, InputError> {
        Ok(ReplayBackend {
            book: ReplyBook::load(path)?,
            path: path.to_path_buf(),
        })
    }
}

impl Backend for ReplayBackend {
    fn name(&self) -> &str {
        "replay"
    }

    fn complete(&mut self, messages: &[Message], _params: &Params) -> anyhow::Result<Reply> {
        let key = conversation_hash(messages);
        let stored = self.book.replies.get(&key).ok_or_else(|| {
            // Which turn missed says why: a first turn's prompt changed; a repair turn
            // exists only because the stored reply before it failed validation.
            let repairs = messages.iter().filter(|m| m.role == "assistant").count();
            let why = if repairs == 0 {
                "for the first turn: the prompt changed since it was recorded (the templates, the scenario or its world). Re-store the reply with `stpr replies add`, or record one with `stpr generate --llm openai --record`".to_owned()
            } else {
                format!("for repair turn {repairs}: the stored reply to attempt {repairs} failed validation, so a repair was asked for, and no reply to it is stored. Fix that reply (its error follows) and re-store it with `stpr replies add`, or store the repaired reply with `--previous`")
            };
            InputError(format!(
                "no stored reply in {} (hash {}) {why}",
                self.path.display(),
                &key[..16]
            ))
        })?;
        Ok(Reply {
            content: stored.content.clone(),
            model: stored.model.clone(),
            usage: None,
            latency_seconds: 0.0,
            source: "replay".into(),
        })
    }
}
