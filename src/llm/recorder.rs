//! `--record`: a live backend whose replies are also stored for offline replay.

use std::path::PathBuf;

use super::openai::OpenAiBackend;
use super::replay::{ReplyBook, StoredReply};
use super::{conversation_hash, Backend, Message, Params, Reply};

/// Wraps a live backend and stores each reply in a scenario's replies file.
pub struct Recorder {
    inner: OpenAiBackend,
    book_path: PathBuf,
    scenario: String,
}

impl Recorder {
    /// Records the replies of `inner` into `book_path` under scenario id `scenario`.
    pub fn new(inner: OpenAiBackend, book_path: PathBuf, scenario: String) -> Recorder {
        Recorder {
            inner,
            book_path,
            scenario,
        }
    }
}

/// The object a conversation is about, for people reading the replies file: the stock
/// signature template names it ("Rename <OBJ> to NAME."), a user's template may not.
fn object_of(messages: &[Message]) -> String {
    messages
        .get(1)
        .and_then(|m| m.content.split("Rename <OBJ> to ").nth(1))
        .and_then(|rest| {
            rest.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .next()
        })
        .unwrap_or("")
        .to_owned()
}

impl Backend for Recorder {
    fn name(&self) -> &str {
        "openai"
    }
    fn complete(&mut self, messages: &[Message], params: &Params) -> anyhow::Result<Reply> {
        let r = self.inner.complete(messages, params)?;
        let mut book = ReplyBook::load_or_default(&self.book_path, &self.scenario)?;
        let attempt = messages.iter().filter(|m| m.role == "assistant").count() as u32 + 1;
        book.replies.insert(
            conversation_hash(messages),
            StoredReply {
                object: object_of(messages),
                attempt,
                model: r.model.clone(),
                content: r.content.clone(),
            },
        );
        book.save(&self.book_path)?;
        Ok(r)
    }
}
