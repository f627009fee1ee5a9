//! A client for the OpenAI chat-completions wire format (vLLM, Ollama's /v1, the
//! llama.cpp server, LM Studio and OpenAI all speak it), with retries on 429 and 5xx
//! that honour Retry-After, timeouts, and a reply cache for live runs.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{Backend, Message, Params, Reply, Usage};

#[derive(Clone, Debug)]
pub struct ClientConfig {
    /// e.g. `http://127.0.0.1:8000/v1` (the `/chat/completions` path is appended).
    pub base_url: String,
    /// The environment variable holding the API key (its value is never printed).
    pub api_key_env: String,
    pub connect_timeout: Duration,
    pub read_timeout: Duration,
    /// Retries after the first try, on 429 and 5xx only.
    pub retries: u32,
    /// First back-off; doubled each retry, capped at 30 s. Retry-After wins when given.
    pub backoff: Duration,
    /// Where live replies are cached; `None` disables the cache.
    pub cache_dir: Option<PathBuf>,
}

impl Default for ClientConfig {
    fn default() -> Self {
        ClientConfig {
            base_url: crate::defaults::LLM_BASE_URL.into(),
            api_key_env: crate::defaults::LLM_API_KEY_ENV.into(),
            connect_timeout: Duration::from_secs_f64(crate::defaults::LLM_CONNECT_TIMEOUT_S),
            read_timeout: Duration::from_secs_f64(crate::defaults::LLM_READ_TIMEOUT_S),
            retries: crate::defaults::LLM_RETRIES,
            backoff: Duration::from_millis(500),
            cache_dir: crate::llm_cache_dir(),
        }
    }
}

/// Why a request failed, in words a user can act on.
#[derive(Debug, thiserror::Error)]
pub enum LlmError {
    #[error("{url} refused the request ({status}): check the API key in ${env}{detail}")]
    Unauthorized {
        url: String,
        status: u16,
        env: String,
        detail: String,
    },
    #[error("{url} answered {status}: {body}")]
    Http {
        url: String,
        status: u16,
        body: String,
    },
    #[error("{url} kept answering {status} after {attempts} attempts: {body}")]
    RetriesExhausted {
        url: String,
        status: u16,
        attempts: u32,
        body: String,
    },
    #[error("no answer from {url} within {seconds:.1} s (read timeout)")]
    Timeout { url: String, seconds: f64 },
    #[error("cannot connect to {url}: {message}")]
    Connect { url: String, message: String },
    #[error("{url} sent a reply that is not chat-completions JSON ({message}): {body}")]
    InvalidJson {
        url: String,
        message: String,
        body: String,
    },
    #[error("{url} sent a reply with no choices")]
    NoChoices { url: String },
    #[error(
        "the reply was cut off by the token limit (max_tokens = {max_tokens}); raise --max-tokens"
    )]
    CutOff { max_tokens: u32 },
}

#[derive(Serialize)]
struct Request<'a> {
    model: &'a str,
    messages: &'a [Message],
    temperature: f64,
    top_p: f64,
    max_tokens: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    seed: Option<u64>,
    stream: bool,
}

#[derive(Deserialize)]
struct Response {
    #[serde(default)]
    model: Option<String>,
    #[serde(default)]
    choices: Vec<Choice>,
    #[serde(default)]
    usage: Option<Usage>,
}

#[derive(Deserialize)]
struct Choice {
    message: ChoiceMessage,
    #[serde(default)]
    finish_reason: Option<String>,
}

#[derive(Deserialize)]
struct ChoiceMessage {
    #[serde(default)]
    content: Option<String>,
}

pub struct OpenAiBackend {
    cfg: ClientConfig,
    http: reqwest::blocking::Client,
    /// Sleeps between retries (the tests record them instead of waiting long).
    pub slept: Vec<Duration>,
}

fn snippet(s: &str) -> String {
    let s = s.trim();
    if s.len() <= 300 {
        s.to_owned()
    } else {
        let mut end = 300;
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        format!("{}...", &s[..end])
    }
}

impl OpenAiBackend {
    pub fn new(cfg: ClientConfig) -> anyhow::Result<OpenAiBackend> {
        let http = reqwest::blocking::Client::builder()
            .connect_timeout(cfg.connect_timeout)
            .timeout(cfg.read_timeout)
            .build()?;
        Ok(OpenAiBackend {
            cfg,
            http,
            slept: Vec::new(),
        })
    }

    fn url(&self) -> String {
        format!(
            "{}/chat/completions",
            self.cfg.base_url.trim_end_matches('/')
        )
    }

    fn cache_key(messages: &[Message], params: &Params, url: &str) -> String {
        let json = serde_json::json!({"url": url, "messages": messages, "params": params});
        hex::encode(Sha256::digest(json.to_string().as_bytes()))
    }

    fn send(&mut self, messages: &[Message], params: &Params) -> Result<Reply, LlmError> {
        let url = self.url();
        let body = Request {
            model: &params.model,
            messages,
            temperature: params.temperature,
            top_p: params.top_p,
            max_tokens: params.max_tokens,
            seed: params.seed,
            stream: false,
        };
        let key = std::env::var(&self.cfg.api_key_env)
            .ok()
            .filter(|k| !k.is_empty());
        let mut attempt = 0;
        loop {
            attempt += 1;
            let started = Instant::now();
            let mut req = self.http.post(&url).json(&body);
            if let Some(k) = &key {
                req = req.bearer_auth(k);
            }
            let resp = req.send().map_err(|e| self.transport_error(&url, e))?;
            let status = resp.status().as_u16();
            let retry_after = resp
                .headers()
                .get("retry-after")
                .and_then(|v| v.to_str().ok())
                .and_then(|v| v.trim().parse::<f64>().ok())
                .filter(|s| s.is_finite() && *s >= 0.0)
                .map(|s| Duration::from_secs_f64(s.min(300.0)));
            let text = resp.text().map_err(|e| self.transport_error(&url, e))?;
            if status == 401 || status == 403 {
                let detail = if key.is_none() {
                    " (it is not set)".to_owned()
                } else {
                    String::new()
                };
                return Err(LlmError::Unauthorized {
                    url,
                    status,
                    env: self.cfg.api_key_env.clone(),
                    detail,
                });
            }
            if status == 429 || (500..600).contains(&status) {
                if attempt > self.cfg.retries {
                    return Err(LlmError::RetriesExhausted {
                        url,
                        status,
                        attempts: attempt,
                        body: snippet(&text),
                    });
                }
                let backoff = self.cfg.backoff * 2u32.saturating_pow(attempt - 1);
                let wait = retry_after.unwrap_or(backoff).min(Duration::from_secs(30));
                self.slept.push(wait);
                std::thread::sleep(wait);
                continue;
            }
            if !(200..300).contains(&status) {
                return Err(LlmError::Http {
                    url,
                    status,
                    body: snippet(&text),
                });
            }
            let parsed: Response =
                serde_json::from_str(&text).map_err(|e| LlmError::InvalidJson {
                    url: url.clone(),
                    message: e.to_string(),
                    body: snippet(&text),
                })?;
            let Some(choice) = parsed.choices.into_iter().next() else {
                return Err(LlmError::NoChoices { url });
            };
            if choice.finish_reason.as_deref() == Some("length") {
                return Err(LlmError::CutOff {
                    max_tokens: params.max_tokens,
                });
            }
            return Ok(Reply {
                content: choice.message.content.unwrap_or_default(),
                model: parsed.model,
                usage: parsed.usage,
                latency_seconds: started.elapsed().as_secs_f64(),
                source: "openai".into(),
            });
        }
    }

    fn transport_error(&self, url: &str, e: reqwest::Error) -> LlmError {
        if e.is_timeout() {
            LlmError::Timeout {
                url: url.to_owned(),
                seconds: self.cfg.read_timeout.as_secs_f64(),
            }
        } else {
            // reqwest's top-level message is vague; its source says what happened.
            let mut msg = e.to_string();
            let mut src = std::error::Error::source(&e);
            while let Some(s) = src {
                msg = format!("{msg}: {s}");
                src = s.source();
            }
            LlmError::Connect {
                url: url.to_owned(),
                message: msg,
            }
        }
    }
}

impl Backend for OpenAiBackend {
    fn name(&self) -> &str {
        "openai"
    }

    fn complete(&mut self, messages: &[Message], params: &Params) -> anyhow::Result<Reply> {
        let url = self.url();
        let cached = self
            .cfg
            .cache_dir
            .as_ref()
            .map(|d| d.join(format!("{}.json", Self::cache_key(messages, params, &url))));
        if let Some(path) = &cached {
            if let Ok(text) = std::fs::read_to_string(path) {
                if let Ok(mut r) = serde_json::from_str::<Reply>(&text) {
                    r.source = "cache".into();
                    r.latency_seconds = 0.0;
                    return Ok(r);
                }
            }
        }
        let reply = self.send(messages, params)?;
        if let Some(path) = &cached {
            if let Some(dir) = path.parent() {
                let _ = std::fs::create_dir_all(dir);
            }
            let _ = std::fs::write(path, serde_json::to_string(&reply)?);
        }
        Ok(reply)
    }
}
