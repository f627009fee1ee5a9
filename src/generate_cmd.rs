//! `stpr prompt`, `stpr generate` and `stpr replies add`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, ValueEnum};
use stpr_planner::world::{load_world, ModelPath, World};

use crate::generate::{Generated, Generator, Transcript};
use crate::llm::openai::{ClientConfig, OpenAiBackend};
use crate::llm::replay::{ReplayBackend, ReplyBook, StoredReply};
use crate::llm::{conversation_hash, Backend, Message, Params};
use crate::prompts::{self, Templates};
use crate::scenario::Scenario;
use crate::UsageError;

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum LlmKind {
    /// Stored replies (offline; the default).
    Replay,
    /// A live OpenAI-compatible chat-completions server.
    Openai,
}

#[derive(Args, Clone, Debug)]
pub struct LlmArgs {
    #[arg(long, value_enum, default_value = "replay")]
    pub llm: LlmKind,
    /// e.g. http://127.0.0.1:8000/v1 (vLLM), http://127.0.0.1:11434/v1 (Ollama).
    #[arg(long, default_value = "http://127.0.0.1:8000/v1")]
    pub base_url: String,
    #[arg(long, default_value = "llama-3.1-70b-instruct")]
    pub model: String,
    /// The environment variable that holds the API key (never printed).
    #[arg(long, default_value = "OPENAI_API_KEY")]
    pub api_key_env: String,
    #[arg(long, default_value_t = 0.2)]
    pub temperature: f64,
    #[arg(long, default_value_t = 0.7)]
    pub top_p: f64,
    #[arg(long, default_value_t = 1024)]
    pub max_tokens: u32,
    /// Sent to servers that support it.
    #[arg(long)]
    pub llm_seed: Option<u64>,
    #[arg(long, default_value_t = 10.0)]
    pub connect_timeout_s: f64,
    #[arg(long, default_value_t = 120.0)]
    pub read_timeout_s: f64,
    /// Retries on 429 and 5xx.
    #[arg(long, default_value_t = 3)]
    pub retries: u32,
    /// Repair turns after a reply fails validation.
    #[arg(long, default_value_t = 2)]
    pub max_repairs: u32,
    /// Do not use the reply cache of live runs.
    #[arg(long)]
    pub no_cache: bool,
    /// Store live replies in the scenario's replies file, for replay.
    #[arg(long)]
    pub record: bool,
    /// Your own prompt templates (a directory like prompts/).
    #[arg(long, value_name = "DIR")]
    pub prompts: Option<PathBuf>,
}

impl LlmArgs {
    /// The command line's defaults: replay, the paper's sampling parameters.
    pub fn replay_defaults() -> LlmArgs {
        use clap::Parser;
        #[derive(Parser)]
        struct Only {
            #[command(flatten)]
            llm: LlmArgs,
        }
        Only::parse_from(["stpr"]).llm
    }

    pub fn params(&self) -> Params {
        Params {
            model: self.model.clone(),
            temperature: self.temperature,
            top_p: self.top_p,
            max_tokens: self.max_tokens,
            seed: self.llm_seed,
        }
    }

    pub fn templates(&self) -> Result<Templates, UsageError> {
        Templates::load(self.prompts.as_deref().unwrap_or(&prompts::default_dir()))
    }

    pub fn backend(&self, s: &Scenario) -> anyhow::Result<Box<dyn Backend>> {
        Ok(match self.llm {
            LlmKind::Replay => Box::new(ReplayBackend::open(&s.replies_path())?),
            LlmKind::Openai => {
                let live = OpenAiBackend::new(ClientConfig {
                    base_url: self.base_url.clone(),
                    api_key_env: self.api_key_env.clone(),
                    connect_timeout: Duration::from_secs_f64(self.connect_timeout_s),
                    read_timeout: Duration::from_secs_f64(self.read_timeout_s),
                    retries: self.retries,
                    cache_dir: if self.no_cache {
                        None
                    } else {
                        crate::llm_cache_dir()
                    },
                    ..ClientConfig::default()
                })?;
                if self.record {
                    Box::new(Recorder {
                        inner: live,
                        book_path: s.replies_path(),
                        scenario: s.id(),
                    })
                } else {
                    Box::new(live)
                }
            }
        })
    }
}

/// Wraps a live backend and stores each reply for later replay.
struct Recorder {
    inner: OpenAiBackend,
    book_path: PathBuf,
    scenario: String,
}

impl Backend for Recorder {
    fn name(&self) -> &str {
        "openai"
    }
    fn complete(
        &mut self,
        messages: &[Message],
        params: &Params,
    ) -> anyhow::Result<crate::llm::Reply> {
        let r = self.inner.complete(messages, params)?;
        let mut book = ReplyBook::load_or_default(&self.book_path, &self.scenario)?;
        let attempt = messages.iter().filter(|m| m.role == "assistant").count() as u32 + 1;
        // The label is for people reading the file; the stock signature template names
        // the object ("Rename <OBJ> to NAME."), a user's template may not.
        let object = messages
            .get(1)
            .and_then(|m| m.content.split("Rename <OBJ> to ").nth(1))
            .and_then(|rest| {
                rest.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                    .next()
            })
            .unwrap_or("")
            .to_owned();
        book.replies.insert(
            conversation_hash(messages),
            StoredReply {
                object,
                attempt,
                model: r.model.clone(),
                content: r.content.clone(),
            },
        );
        book.save(&self.book_path)?;
        Ok(r)
    }
}

pub fn load_scenario_world(path: &Path) -> anyhow::Result<(Scenario, World)> {
    let s = Scenario::load(path)?;
    let wp = s.world_path();
    let world = load_world(&wp, &ModelPath::for_file(&wp, &s.model_paths()))
        .map_err(|e| UsageError(format!("{} (field `world` of {})", e, path.display())))?;
    Ok((s, world))
}

#[derive(Args, Debug)]
pub struct PromptArgs {
    pub scenario: PathBuf,
    #[arg(long, value_name = "DIR")]
    pub prompts: Option<PathBuf>,
}

pub fn prompt(args: &PromptArgs) -> anyhow::Result<ExitCode> {
    let (s, world) = load_scenario_world(&args.scenario)?;
    let t = Templates::load(args.prompts.as_deref().unwrap_or(&prompts::default_dir()))?;
    for c in &s.constraints {
        let p = prompts::render(&t, &s, &world, c)?;
        println!(
            "=== constraint '{}' — system message\n{}\n\n=== user message\n{}\n",
            p.object, p.system, p.user
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Args, Debug)]
pub struct GenerateArgs {
    pub scenario: PathBuf,
    #[command(flatten)]
    pub llm: LlmArgs,
    /// Where the predicate files and transcript.json go.
    #[arg(long, default_value = "generated")]
    pub out: PathBuf,
}

/// Generates and validates a scenario's predicates (shared by generate and plan).
pub fn generate_predicates(
    s: &Scenario,
    world: &World,
    llm: &LlmArgs,
    sandbox: &stpr_runtime::Sandbox,
) -> anyhow::Result<(Vec<Result<Generated, String>>, Transcript)> {
    let templates = llm.templates()?;
    let mut backend = llm.backend(s)?;
    let g = Generator {
        templates: &templates,
        sandbox,
        params: llm.params(),
        max_repairs: llm.max_repairs,
    };
    g.run(s, world, backend.as_mut())
}

pub fn generate(args: &GenerateArgs) -> anyhow::Result<ExitCode> {
    let (s, world) = load_scenario_world(&args.scenario)?;
    let sandbox = stpr_runtime::Sandbox::new()?;
    let (results, transcript) = generate_predicates(&s, &world, &args.llm, &sandbox)?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| UsageError(format!("cannot create {}: {e}", args.out.display())))?;
    let mut ok = true;
    for r in &results {
        match r {
            Ok(g) => {
                let path = args.out.join(format!("{}.py", g.object));
                let header = format!(
                    "# Generated by stpr for scenario '{}' ({} backend, model {}), validated in the sandbox after {} attempt(s).\n# Bounding box: {:?}\n",
                    s.name, transcript.backend, transcript.params.model, g.attempts, g.bbox
                );
                std::fs::write(&path, format!("{header}{}\n", g.source))?;
                println!("ok      {}  -> {}", g.function, path.display());
            }
            Err(e) => {
                ok = false;
                println!("failed  {}", e.lines().next().unwrap_or(e));
            }
        }
    }
    let tpath = args.out.join("transcript.json");
    std::fs::write(&tpath, serde_json::to_string_pretty(&transcript)?)?;
    println!("transcript -> {}", tpath.display());
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

#[derive(Args, Debug)]
pub struct RepliesArgs {
    pub scenario: PathBuf,
    /// The constraint's object.
    #[arg(long)]
    pub object: String,
    /// A file holding the reply text, as an LLM would send it.
    #[arg(long)]
    pub reply: PathBuf,
    /// Earlier replies of the same conversation, in order: each is validated, and its
    /// error becomes the repair turn the stored reply answers.
    #[arg(long, value_name = "FILE")]
    pub previous: Vec<PathBuf>,
    #[arg(long, value_name = "DIR")]
    pub prompts: Option<PathBuf>,
}

/// Stores a first-turn reply for one constraint, keyed by the prompt as rendered now.
pub fn replies_add(args: &RepliesArgs) -> anyhow::Result<ExitCode> {
    let (s, world) = load_scenario_world(&args.scenario)?;
    let t = Templates::load(args.prompts.as_deref().unwrap_or(&prompts::default_dir()))?;
    let c = s
        .constraints
        .iter()
        .find(|c| c.object == args.object)
        .ok_or_else(|| {
            UsageError(format!(
                "{} has no constraint for object '{}'",
                args.scenario.display(),
                args.object
            ))
        })?;
    let p = prompts::render(&t, &s, &world, c)?;
    let mut messages = vec![Message::system(p.system), Message::user(p.user)];
    let read = |f: &Path| {
        std::fs::read_to_string(f)
            .map_err(|e| UsageError(format!("cannot read {}: {e}", f.display())))
    };
    let sandbox = if args.previous.is_empty() {
        None
    } else {
        Some(stpr_runtime::Sandbox::new()?)
    };
    for prev in &args.previous {
        let text = read(prev)?;
        let error = crate::generate::extract_code(&text)
            .map_err(|e| e.to_string())
            .and_then(|code| {
                crate::generate::validate(sandbox.as_ref().unwrap(), &code, &c.object)
                    .map_err(|(_, e)| e)
            });
        let Err(error) = error else {
            return Err(UsageError(format!(
                "{} passes validation, so no repair turn would follow it",
                prev.display()
            ))
            .into());
        };
        messages.push(Message::assistant(text));
        messages.push(Message::user(prompts::repair_message(&t, &error)?));
    }
    let content = read(&args.reply)?;
    let path = s.replies_path();
    let mut book = ReplyBook::load_or_default(&path, &s.id())?;
    let attempt = args.previous.len() as u32 + 1;
    book.replies.insert(
        conversation_hash(&messages),
        StoredReply {
            object: c.object.clone(),
            attempt,
            model: None,
            content,
        },
    );
    book.save(&path)?;
    println!("stored the reply for '{}' in {}", c.object, path.display());
    Ok(ExitCode::SUCCESS)
}
