//! Constraint generation: prompt, extract the code, validate it in the sandbox, and
//! send the error back for repair; every exchange goes into the transcript.

use std::time::Instant;

use serde::Serialize;
use stpr_planner::world::World;
use stpr_runtime::{PointError, Sandbox, Verdict};

use crate::llm::{conversation_hash, Backend, LlmConfig, Message, Params, Usage};
use crate::prompts::{render, repair_message, Templates};
use crate::scenario::Scenario;

/// A predicate that passed validation.
#[derive(Clone, Debug, Serialize)]
pub struct Generated {
    pub object: String,
    pub source: String,
    pub function: String,
    pub bbox: [f64; 6],
    /// Attempts it took (1 = no repair).
    pub attempts: u32,
}

#[derive(Clone, Debug, Serialize)]
#[serde(tag = "result", rename_all = "snake_case")]
pub enum Validation {
    Ok {
        function: String,
        bbox: [f64; 6],
    },
    /// `stage`: request, extract, load, probe.
    Failed {
        stage: String,
        error: String,
    },
}

#[derive(Clone, Debug, Serialize)]
pub struct Exchange {
    pub object: String,
    pub attempt: u32,
    pub conversation_sha256: String,
    pub messages: Vec<Message>,
    pub reply: Option<String>,
    pub reply_source: Option<String>,
    pub model: Option<String>,
    pub latency_seconds: f64,
    pub usage: Option<Usage>,
    pub validation: Validation,
}

#[derive(Clone, Debug, Serialize)]
pub struct ObjectResult {
    pub object: String,
    pub ok: bool,
    pub attempts: u32,
    pub error: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Transcript {
    pub scenario: String,
    pub scenario_file: String,
    pub backend: String,
    pub params: Params,
    pub max_repairs: u32,
    pub exchanges: Vec<Exchange>,
    pub results: Vec<ObjectResult>,
    pub prompting_seconds: f64,
}

/// The code of a reply: its fenced blocks (```python, ```py or bare ```) that define
/// something, joined in order (a predicate and its box may come in two blocks; a later
/// definition replaces an earlier one, as in Python); or the whole reply when it is
/// only code.
pub fn extract_code(reply: &str) -> Result<String, String> {
    let mut blocks = Vec::new();
    let mut lines = reply.lines();
    while let Some(line) = lines.next() {
        let t = line.trim_start();
        if let Some(info) = t.strip_prefix("```") {
            let lang = info.trim().to_ascii_lowercase();
            let mut body = Vec::new();
            for l in lines.by_ref() {
                if l.trim_start().starts_with("```") {
                    break;
                }
                body.push(l);
            }
            if lang.is_empty() || lang == "python" || lang == "py" || lang == "python3" {
                blocks.push(body.join("\n"));
            }
        }
    }
    let defining: Vec<String> = blocks.into_iter().filter(|b| b.contains("def ")).collect();
    if !defining.is_empty() {
        return Ok(defining.join("\n\n"));
    }
    if reply.contains("def is_in_constraints_") && !reply.contains("```") {
        return Ok(reply.trim().to_owned());
    }
    Err("the reply has no Python code block defining the functions".into())
}

fn defined_functions(code: &str, prefix: &str) -> Vec<String> {
    code.lines()
        .filter_map(|l| l.trim_start().strip_prefix("def "))
        .filter_map(|rest| rest.split('(').next())
        .map(str::trim)
        .filter(|name| name.starts_with(prefix))
        .map(str::to_owned)
        .collect()
}

/// Runs the code in the sandbox: it must load, define both functions, give a valid
/// box, answer only bools on probe points, and forbid nothing outside its box.
pub fn validate(
    sandbox: &Sandbox,
    code: &str,
    object: &str,
) -> Result<(String, [f64; 6]), (String, String)> {
    let want = format!("is_in_constraints_{object}");
    let want_box = format!("get_bounding_box_{object}");
    let defs = defined_functions(code, "is_in_constraints_");
    if !defs.contains(&want) {
        let found = if defs.is_empty() {
            "none".to_owned()
        } else {
            defs.join(", ")
        };
        return Err((
            "extract".into(),
            format!("the code must define {want}(x, y, z); it defines: {found}"),
        ));
    }
    if !defined_functions(code, "get_bounding_box_").contains(&want_box) {
        return Err(("extract".into(), format!("the code must also define {want_box}() returning (xmin, xmax, ymin, ymax, zmin, zmax)")));
    }
    let mut p = sandbox.load(code, Some(object)).map_err(|r| {
        (
            "load".to_owned(),
            format!(
                "{}: {}",
                r.audit.outcome,
                r.audit.message.unwrap_or_default()
            ),
        )
    })?;
    let info = p.info().clone();
    if let Some(e) = &info.bbox_error {
        return Err(("load".into(), format!("{want_box}() failed: {e}")));
    }
    let b = info
        .bbox
        .ok_or_else(|| ("load".to_owned(), format!("{want_box}() is missing")))?;
    // Probes: a 12^3 lattice in the box, and points around it in a box twice as large.
    let mut probes = Vec::new();
    let n = 12;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let f = |lo: f64, hi: f64, t: usize| lo + (hi - lo) * (t as f64 + 0.5) / n as f64;
                probes.push([f(b[0], b[1], i), f(b[2], b[3], j), f(b[4], b[5], k)]);
            }
        }
    }
    let inside = probes.len();
    let grow = |lo: f64, hi: f64| {
        let m = ((hi - lo) / 2.0).max(0.5);
        (lo - m, hi + m)
    };
    let (gx, gy, gz) = (grow(b[0], b[1]), grow(b[2], b[3]), grow(b[4], b[5]));
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let f = |r: (f64, f64), t: usize| r.0 + (r.1 - r.0) * (t as f64 + 0.5) / n as f64;
                let q = [f(gx, i), f(gy, j), f(gz, k)];
                let out = q[0] < b[0]
                    || q[0] > b[1]
                    || q[1] < b[2]
                    || q[1] > b[3]
                    || q[2] < b[4]
                    || q[2] > b[5];
                if out {
                    probes.push(q);
                }
            }
        }
    }
    let e = p.evaluate(&probes);
    for (i, v) in e.verdicts.iter().enumerate() {
        let q = probes[i];
        match v {
            Verdict::Error(PointError::Raised | PointError::NotBool) => {
                let m = p.evaluate(&[q]).message.unwrap_or_default();
                return Err(("probe".into(), format!("at the point ({}, {}, {}): {}", q[0], q[1], q[2], m.split_once(": ").map(|x| x.1).unwrap_or(&m))));
            }
            Verdict::Error(kind) => return Err(("probe".into(), format!("at the point ({}, {}, {}) the sandbox stopped it: {kind:?}. {}", q[0], q[1], q[2], e.message.clone().unwrap_or_default()))),
            Verdict::Forbidden if i >= inside => {
                return Err((
                    "probe".into(),
                    format!(
                        "{want}({}, {}, {}) is True, but that point is outside the box {want_box}() returned ({}, {}, {}, {}, {}, {}): the box must contain every forbidden point",
                        q[0], q[1], q[2], b[0], b[1], b[2], b[3], b[4], b[5]
                    ),
                ))
            }
            _ => {}
        }
    }
    Ok((info.function, b))
}

pub struct Generator<'a> {
    pub templates: &'a Templates,
    pub sandbox: &'a Sandbox,
    pub params: Params,
    pub max_repairs: u32,
}

impl Generator<'_> {
    /// Generates every constraint of the scenario. Per object: a validated predicate or
    /// the error that ended its attempts.
    pub fn run(
        &self,
        s: &Scenario,
        world: &World,
        backend: &mut dyn Backend,
    ) -> anyhow::Result<(Vec<Result<Generated, String>>, Transcript)> {
        let started = Instant::now();
        let mut transcript = Transcript {
            scenario: s.name.clone(),
            scenario_file: s.file.display().to_string(),
            backend: backend.name().to_owned(),
            params: self.params.clone(),
            max_repairs: self.max_repairs,
            exchanges: Vec::new(),
            results: Vec::new(),
            prompting_seconds: 0.0,
        };
        let mut out = Vec::new();
        for c in &s.constraints {
            let prompt = render(self.templates, s, world, c)?;
            let mut messages = vec![Message::system(prompt.system), Message::user(prompt.user)];
            let mut result = Err(String::new());
            let mut attempt = 0;
            while attempt <= self.max_repairs {
                attempt += 1;
                let hash = conversation_hash(&messages);
                let reply = match backend.complete(&messages, &self.params) {
                    Ok(r) => r,
                    Err(e) => {
                        let error = format!("{e:#}");
                        transcript.exchanges.push(Exchange {
                            object: c.object.clone(),
                            attempt,
                            conversation_sha256: hash,
                            messages: messages.clone(),
                            reply: None,
                            reply_source: None,
                            model: None,
                            latency_seconds: 0.0,
                            usage: None,
                            validation: Validation::Failed {
                                stage: "request".into(),
                                error: error.clone(),
                            },
                        });
                        result = Err(error);
                        break; // a failed request is not the model's mistake: no repair turn
                    }
                };
                let checked = extract_code(&reply.content)
                    .map_err(|e| ("extract".to_owned(), e))
                    .and_then(|code| {
                        validate(self.sandbox, &code, &c.object).map(|(f, b)| (code, f, b))
                    });
                let validation = match &checked {
                    Ok((_, f, b)) => Validation::Ok {
                        function: f.clone(),
                        bbox: *b,
                    },
                    Err((stage, e)) => Validation::Failed {
                        stage: stage.clone(),
                        error: e.clone(),
                    },
                };
                transcript.exchanges.push(Exchange {
                    object: c.object.clone(),
                    attempt,
                    conversation_sha256: hash,
                    messages: messages.clone(),
                    reply: Some(reply.content.clone()),
                    reply_source: Some(reply.source.clone()),
                    model: reply.model.clone(),
                    latency_seconds: reply.latency_seconds,
                    usage: reply.usage.clone(),
                    validation,
                });
                match checked {
                    Ok((code, function, bbox)) => {
                        result = Ok(Generated {
                            object: c.object.clone(),
                            source: code,
                            function,
                            bbox,
                            attempts: attempt,
                        });
                        break;
                    }
                    Err((_, e)) => {
                        result = Err(format!("attempt {attempt}: {e}"));
                        messages.push(Message::assistant(reply.content));
                        messages.push(Message::user(repair_message(self.templates, &e)?));
                    }
                }
            }
            transcript.results.push(ObjectResult {
                object: c.object.clone(),
                ok: result.is_ok(),
                attempts: attempt,
                error: result.as_ref().err().cloned(),
            });
            out.push(result);
        }
        transcript.prompting_seconds = started.elapsed().as_secs_f64();
        Ok((out, transcript))
    }
}

/// Generates and validates a scenario's predicates with the configured LLM: per
/// constraint, a validated predicate or the error that ended its attempts.
pub fn generate_predicates(
    s: &Scenario,
    world: &World,
    llm: &LlmConfig,
    sandbox: &Sandbox,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn code_comes_out_of_every_kind_of_reply() {
        let f = "def is_in_constraints_a(x, y, z):\n    return x > 0";
        assert_eq!(
            extract_code(&format!("Here:\n```python\n{f}\n```\nDone.")).unwrap(),
            f
        );
        assert_eq!(extract_code(&format!("```py\n{f}\n```")).unwrap(), f);
        assert_eq!(extract_code(&format!("```\n{f}\n```")).unwrap(), f);
        assert_eq!(extract_code(f).unwrap(), f);
        let two = format!("```python\n{f}\n```\nand the box:\n```python\ndef get_bounding_box_a():\n    return (0, 1, 0, 1, 0, 1)\n```");
        let code = extract_code(&two).unwrap();
        assert!(code.contains("is_in_constraints_a") && code.contains("get_bounding_box_a"));
        // Non-Python blocks are ignored; prose alone is an error.
        assert!(extract_code("```bash\nrm -rf /\n```\nno code").is_err());
        assert!(extract_code("I cannot help with that.").is_err());
    }

    #[test]
    fn defined_names_are_found() {
        let code = "import math\ndef is_in_constraints_fire(x, y, z):\n    pass\n  def get_bounding_box_fire():\n    pass";
        assert_eq!(
            defined_functions(code, "is_in_constraints_"),
            vec!["is_in_constraints_fire"]
        );
        assert_eq!(
            defined_functions(code, "get_bounding_box_"),
            vec!["get_bounding_box_fire"]
        );
    }
}
