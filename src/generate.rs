//! Constraint generation: prompt, extract the code, validate it in the sandbox, and
//! send the error back for repair; every exchange goes into the transcript.

use std::time::Instant;

use serde::Serialize;
use stpr_planner::world::World;
use stpr_runtime::{PointError, Sandbox, Verdict, BBOX_PREFIX, PREDICATE_PREFIX};

use rand::{Rng, SeedableRng};

use crate::llm::{conversation_hash, Backend, LlmConfig, LlmKind, Message, Params, Usage};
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
    /// `stage`: `request`, or the first problem's stage (`extract`, `parse`, `names`,
    /// `load`, `box`, `answers`); `error`: the problems as the repair turn lists them.
    Failed {
        stage: String,
        error: String,
        #[serde(skip_serializing_if = "Vec::is_empty")]
        problems: Vec<Problem>,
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
    /// Textual fixes made before validation (an added `import math`, a reordered box).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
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
    /// The requests' own latencies, summed (cache and replay answer in 0 s).
    pub llm_latency_seconds: f64,
    /// Token counts the server reported, summed over every exchange.
    pub prompt_tokens: u64,
    pub completion_tokens: u64,
    /// Repair turns sent, over every constraint.
    pub repair_rounds: u32,
    /// Seed of the validation probes' jitter (live runs), to reproduce a validation.
    pub probe_seed: Option<u64>,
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
    if reply.contains(&format!("def {PREDICATE_PREFIX}")) && !reply.contains("```") {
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

/// One thing wrong with a reply, and what shows it (a line, a point).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Problem {
    /// In the order they are reported: `extract`, `parse`, `names`, `load`, `box`,
    /// `answers`.
    pub stage: String,
    /// One line that names the problem and where.
    pub message: String,
    /// The traceback or other evidence, when there is more than one line of it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
}

impl Problem {
    fn new(stage: &str, message: impl Into<String>) -> Problem {
        Problem {
            stage: stage.into(),
            message: message.into(),
            detail: None,
        }
    }
}

/// A reply that passed validation, as it will be loaded.
#[derive(Clone, Debug)]
pub struct Accepted {
    /// The code as the pipeline loads it (the extracted code plus any textual fix in
    /// `notes`).
    pub source: String,
    pub function: String,
    pub bbox: [f64; 6],
    /// Textual fixes stpr made, in words; none of them changes what is forbidden.
    pub notes: Vec<String>,
}

/// Why a reply was refused: every problem found, most basic first, and the textual
/// fixes already made.
#[derive(Clone, Debug)]
pub struct Refused {
    pub problems: Vec<Problem>,
    pub notes: Vec<String>,
}

const STAGES: [&str; 6] = ["extract", "parse", "names", "load", "box", "answers"];

/// A repair turn's text may list this much, so a huge traceback cannot crowd out the
/// other problems or the model's context.
const REPAIR_CAP: usize = 4000;
const DETAIL_CAP: usize = 900;

fn cut(s: &str, max: usize) -> String {
    if s.len() <= max {
        return s.to_owned();
    }
    let mut end = max;
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}\n[... cut at {max} characters]", &s[..end])
}

/// The problems as the repair turn lists them: numbered, most basic first, each with
/// its evidence, within [`REPAIR_CAP`] characters.
pub fn problems_text(problems: &[Problem]) -> String {
    let mut out = String::new();
    for (i, p) in problems.iter().enumerate() {
        let mut item = format!("{}. [{}] {}", i + 1, p.stage, p.message);
        if let Some(d) = &p.detail {
            for l in cut(d, DETAIL_CAP).lines() {
                item.push_str("\n   ");
                item.push_str(l);
            }
        }
        if out.len() + item.len() + 1 > REPAIR_CAP && i > 0 {
            out.push_str(&format!(
                "\n({} more problem(s) not shown)",
                problems.len() - i
            ));
            break;
        }
        if i > 0 {
            out.push('\n');
        }
        out.push_str(&item);
    }
    out
}

/// The first problem in one line, and how many others there were.
pub fn first_problem(problems: &[Problem]) -> String {
    match problems {
        [] => "no problem recorded".into(),
        [p] => format!("{}: {}", p.stage, p.message),
        [p, rest @ ..] => format!(
            "{}: {} (and {} more problem(s))",
            p.stage,
            p.message,
            rest.len()
        ),
    }
}

/// True when some line imports `math` as `math` (`import math`, `import math, x`).
fn imports_math(code: &str) -> bool {
    code.lines().any(|l| {
        l.trim_start()
            .strip_prefix("import ")
            .is_some_and(|rest| rest.split(',').any(|m| m.trim() == "math"))
    })
}

/// Uses of `math.` that are not part of a longer name.
fn uses_math(code: &str) -> bool {
    code.match_indices("math.").any(|(i, _)| {
        code[..i]
            .chars()
            .next_back()
            .is_none_or(|c| !(c.is_alphanumeric() || c == '_' || c == '.'))
    })
}

const MATH_NOTE: &str = "added `import math` before the code: it uses math without importing it (a textual fix: it binds the module the sandbox allows and cannot change what is forbidden)";

/// The sandbox's line numbers count the added `import math` line: give the model its
/// own.
fn shift_lines(msg: &str, by: usize) -> String {
    if by == 0 {
        return msg.to_owned();
    }
    let key = "\"<predicate>\", line ";
    let mut out = String::new();
    let mut rest = msg;
    while let Some(i) = rest.find(key) {
        out.push_str(&rest[..i + key.len()]);
        rest = &rest[i + key.len()..];
        let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
        if let Ok(n) = digits.parse::<usize>() {
            out.push_str(&n.saturating_sub(by).max(1).to_string());
            rest = &rest[digits.len()..];
        }
    }
    out.push_str(rest);
    out
}

/// The last line number a traceback names in the predicate's code.
fn traceback_line(msg: &str) -> Option<usize> {
    let key = "\"<predicate>\", line ";
    msg.rmatch_indices(key).next().and_then(|(i, _)| {
        msg[i + key.len()..]
            .chars()
            .take_while(char::is_ascii_digit)
            .collect::<String>()
            .parse()
            .ok()
    })
}

/// A traceback as one problem: its last line (the exception) with the line it points
/// at, and the whole traceback as evidence.
fn traceback_problem(stage: &str, msg: &str) -> Problem {
    let last = msg
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('^'))
        .unwrap_or("the sandbox gave no message");
    let message = match traceback_line(msg) {
        Some(n) => format!("line {n}: {last}"),
        None => last.to_owned(),
    };
    Problem {
        stage: stage.into(),
        message,
        detail: (msg.lines().count() > 1).then(|| msg.trim().to_owned()),
    }
}

fn fmt_point(q: [f64; 3]) -> String {
    format!("({}, {}, {})", q[0], q[1], q[2])
}

/// The six numbers read as (xmin, ymin, zmin, xmax, ymax, zmax), if that is a box.
fn as_min_max_order(b: [f64; 6]) -> Option<[f64; 6]> {
    let r = [b[0], b[3], b[1], b[4], b[2], b[5]];
    (r[0] <= r[1] && r[2] <= r[3] && r[4] <= r[5]).then_some(r)
}

/// Python appended to code whose box function returned min/max order when only that
/// reading is a box: the function is wrapped, not edited, and the predicate is untouched.
fn reorder_wrapper(object: &str) -> String {
    format!(
        "\n\n# Added by stpr: get_bounding_box_{object}() returned (xmin, ymin, zmin, xmax, ymax, zmax);\n# reordered to (xmin, xmax, ymin, ymax, zmin, zmax). The predicate is unchanged.\n_stpr_box_as_written_{object} = get_bounding_box_{object}\n\ndef get_bounding_box_{object}():\n    b = tuple(_stpr_box_as_written_{object}())\n    return (b[0], b[3], b[1], b[4], b[2], b[5])\n"
    )
}

/// Extracts the code of a reply and validates it; see [`validate`].
pub fn check_reply(sandbox: &Sandbox, reply: &str, object: &str) -> Result<Accepted, Refused> {
    check_reply_with(sandbox, reply, object, None)
}

/// [`check_reply`] with the probe points drawn from `probe_seed` (see [`validate_with`]).
pub fn check_reply_with(
    sandbox: &Sandbox,
    reply: &str,
    object: &str,
    probe_seed: Option<u64>,
) -> Result<Accepted, Refused> {
    match extract_code(reply) {
        Ok(code) => validate_with(sandbox, &code, object, probe_seed),
        Err(e) => Err(Refused {
            problems: vec![Problem::new("extract", e)],
            notes: vec![],
        }),
    }
}

/// Runs the code in the sandbox: it must parse, define both functions, load, give a
/// valid box, answer only bools on probe points, and forbid nothing outside its box.
/// Every problem found is returned, most basic first. Two textual fixes are made, each
/// reported in `notes`: `import math` before code that uses math without it, and a box
/// given in (xmin, ymin, zmin, xmax, ymax, zmax) order when only that reading is a box.
pub fn validate(sandbox: &Sandbox, code: &str, object: &str) -> Result<Accepted, Refused> {
    validate_with(sandbox, code, object, None)
}

/// [`validate`], with every probe point jittered inside its lattice cell by a generator
/// seeded with `probe_seed`. Live runs draw a fresh seed, so a predicate cannot pass
/// validation by recognising a fixed probe lattice; replay and `--record` keep the
/// lattice's cell centres (`None`), because a repair turn quotes the probe point that
/// failed and replies are keyed by the whole conversation.
pub fn validate_with(
    sandbox: &Sandbox,
    code: &str,
    object: &str,
    probe_seed: Option<u64>,
) -> Result<Accepted, Refused> {
    let want = format!("{PREDICATE_PREFIX}{object}");
    let want_box = format!("{BBOX_PREFIX}{object}");
    let mut notes = Vec::new();
    let mut problems = Vec::new();
    let (mut source, offset) = if !imports_math(code) && uses_math(code) {
        notes.push(MATH_NOTE.to_owned());
        (format!("import math\n{code}"), 1)
    } else {
        (code.to_owned(), 0)
    };
    // Names as written, for when the sandbox cannot say (the code does not load).
    let mut name_problems = Vec::new();
    let defs = defined_functions(code, PREDICATE_PREFIX);
    if !defs.contains(&want) {
        let found = if defs.is_empty() {
            "none".to_owned()
        } else {
            defs.join(", ")
        };
        name_problems.push(Problem::new(
            "names",
            format!("the code must define {want}(x, y, z); it defines: {found}"),
        ));
    }
    let missing_box = Problem::new(
        "names",
        format!(
            "the code must also define {want_box}() returning (xmin, xmax, ymin, ymax, zmin, zmax)"
        ),
    );
    if !defined_functions(code, BBOX_PREFIX).contains(&want_box) {
        name_problems.push(missing_box.clone());
    }
    let refused = |mut problems: Vec<Problem>, notes: Vec<String>| {
        problems.sort_by_key(|p| STAGES.iter().position(|s| *s == p.stage));
        Err(Refused { problems, notes })
    };
    let mut p = match sandbox.load(&source, Some(object)) {
        Ok(p) => p,
        Err(r) => {
            let msg = shift_lines(&r.audit.message.clone().unwrap_or_default(), offset);
            if msg.starts_with("no function named") {
                // The text's account names what is defined instead; the sandbox's is the
                // fallback (a predicate bound by assignment, say).
                if !name_problems.iter().any(|p| p.message.contains(&want)) {
                    problems.push(Problem::new("names", msg));
                }
                problems.extend(name_problems);
            } else {
                let parse = ["SyntaxError", "IndentationError", "TabError"]
                    .iter()
                    .any(|k| msg.contains(k))
                    && !msg.starts_with("running the module failed");
                if r.audit.outcome == stpr_runtime::Outcome::LoadError {
                    problems.push(traceback_problem(
                        if parse { "parse" } else { "load" },
                        &msg,
                    ));
                } else {
                    problems.push(Problem::new(
                        "load",
                        format!(
                            "the sandbox stopped the code while loading it ({}): {msg}",
                            r.audit.outcome
                        ),
                    ));
                }
                problems.extend(name_problems);
            }
            return refused(problems, notes);
        }
    };
    let mut info = p.info().clone();
    if info.bbox_function.is_none() {
        problems.push(missing_box);
    }
    let mut bbox = info.bbox;
    let mut reordered = false;
    if let Some(e) = info.bbox_error.clone() {
        let e = shift_lines(&e, offset);
        if e.contains(" is above ") {
            // Stated order is not a box; try reading it in min/max order, in the sandbox.
            let wrapped = format!("{source}{}", reorder_wrapper(object));
            if let Ok(q) = sandbox.load(&wrapped, Some(object)) {
                if let Some(b) = q.info().bbox {
                    notes.push(format!(
                        "{want_box}() returned its numbers in (xmin, ymin, zmin, xmax, ymax, zmax) order: read as written they are not a box ({e}), read in that order they are ({}, {}, {}, {}, {}, {}); a wrapper reorders them, the predicate is unchanged",
                        b[0], b[1], b[2], b[3], b[4], b[5]
                    ));
                    info = q.info().clone();
                    bbox = Some(b);
                    p = q;
                    source = wrapped;
                    reordered = true;
                }
            }
        }
        if !reordered {
            let mut pr = traceback_problem("box", &e);
            if pr.detail.is_none() {
                pr.message = format!("{want_box}() failed: {}", pr.message);
            } else {
                pr.message = format!("{want_box}() raised: {}", pr.message);
            }
            problems.push(pr);
        }
    }
    // Probes: a 12^3 lattice in the box and points around it in a box twice as large;
    // with no valid box, a coarse lattice over a 20 m floor, for the answers alone.
    let n = 12;
    let mut rng = probe_seed.map(rand_chacha::ChaCha8Rng::seed_from_u64);
    let mut lattice = |r: [(f64, f64); 3], n: usize| {
        let mut v = Vec::with_capacity(n * n * n);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let mut f = |r: (f64, f64), t: usize| {
                        // Where in its cell the probe sits: the centre, or at random.
                        // (This formula's exact rounding is in stored repair turns.)
                        let u = rng.as_mut().map_or(0.5, |g| g.random_range(0.05..0.95));
                        r.0 + (r.1 - r.0) * (t as f64 + u) / n as f64
                    };
                    let p = [f(r[0], i), f(r[1], j), f(r[2], k)];
                    v.push(p);
                }
            }
        }
        v
    };
    let (probes, inside) = match bbox {
        Some(b) => {
            let mut probes = lattice([(b[0], b[1]), (b[2], b[3]), (b[4], b[5])], n);
            let inside = probes.len();
            let grow = |lo: f64, hi: f64| {
                let m = ((hi - lo) / 2.0).max(0.5);
                (lo - m, hi + m)
            };
            let outside = |q: &[f64; 3]| {
                q[0] < b[0]
                    || q[0] > b[1]
                    || q[1] < b[2]
                    || q[1] > b[3]
                    || q[2] < b[4]
                    || q[2] > b[5]
            };
            probes.extend(
                lattice([grow(b[0], b[1]), grow(b[2], b[3]), grow(b[4], b[5])], n)
                    .into_iter()
                    .filter(outside),
            );
            // Six numbers that are a box in both orders: the min/max reading is probed too,
            // so a box meant that way shows up as forbidden points outside the stated
            // one (and goes back for repair) instead of passing by luck.
            if let Some(r) = as_min_max_order(b).filter(|r| !reordered && *r != b) {
                probes.extend(
                    lattice([(r[0], r[1]), (r[2], r[3]), (r[4], r[5])], n)
                        .into_iter()
                        .filter(outside),
                );
            }
            (probes, inside)
        }
        None => {
            let probes = lattice([(-10.0, 10.0), (-10.0, 10.0), (0.0, 2.0)], 8);
            let inside = probes.len();
            (probes, inside)
        }
    };
    let e = p.evaluate(&probes);
    // Per kind (raised, not a bool, stopped, forbidden outside): the first point, a count.
    let mut firsts: [Option<([f64; 3], Verdict)>; 4] = [None; 4];
    let mut counts = [0usize; 4];
    for (i, v) in e.verdicts.iter().enumerate() {
        let slot = match v {
            Verdict::Error(PointError::Raised) => 0,
            Verdict::Error(PointError::NotBool) => 1,
            Verdict::Error(PointError::NotRun) => continue,
            Verdict::Error(_) => 2,
            Verdict::Forbidden if i >= inside && bbox.is_some() => 3,
            _ => continue,
        };
        counts[slot] += 1;
        firsts[slot].get_or_insert((probes[i], *v));
    }
    let [raised, not_bool, stopped, outside] = firsts;
    let more = |c: usize| {
        if c > 1 {
            format!(" ({} of {} probe points)", c, probes.len())
        } else {
            String::new()
        }
    };
    for (slot, first) in [raised, not_bool].into_iter().enumerate() {
        if let Some((q, _)) = first {
            let m = shift_lines(&p.evaluate(&[q]).message.unwrap_or_default(), offset);
            let mut pr = traceback_problem("answers", &m);
            pr.message = format!(
                "{want}{}: {}{}",
                fmt_point(q),
                pr.message,
                more(counts[slot])
            );
            problems.push(pr);
        }
    }
    if let Some((q, v)) = stopped {
        problems.push(Problem::new(
            "answers",
            format!(
                "at the point {} the sandbox stopped {want}: {v:?}{}. {}",
                fmt_point(q),
                more(counts[2]),
                e.message.clone().unwrap_or_default()
            ),
        ));
    }
    if let (Some((q, _)), Some(b)) = (outside, bbox) {
        let hint = match as_min_max_order(b) {
            Some(_) if !reordered => " (if these six numbers are meant as (xmin, ymin, zmin, xmax, ymax, zmax), return them as (xmin, xmax, ymin, ymax, zmin, zmax))",
            _ => "",
        };
        problems.push(Problem::new(
            "answers",
            format!(
                "{want}{} is True, but that point is outside the box {want_box}() returned ({}, {}, {}, {}, {}, {}){}: the box must contain every forbidden point{hint}",
                fmt_point(q), b[0], b[1], b[2], b[3], b[4], b[5], more(counts[3])
            ),
        ));
    }
    match (problems.is_empty(), bbox) {
        (true, Some(bbox)) => Ok(Accepted {
            source,
            function: info.function,
            bbox,
            notes,
        }),
        _ => refused(problems, notes),
    }
}

pub struct Generator<'a> {
    pub templates: &'a Templates,
    pub sandbox: &'a Sandbox,
    pub params: Params,
    pub max_repairs: u32,
    /// Seed of the validation probes' jitter (`None`: the lattice's cell centres).
    pub probe_seed: Option<u64>,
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
            llm_latency_seconds: 0.0,
            prompt_tokens: 0,
            completion_tokens: 0,
            repair_rounds: 0,
            probe_seed: self.probe_seed,
        };
        let mut out = Vec::new();
        for c in &s.constraints {
            let prompt = render(self.templates, s, world, c)?;
            let mut messages = vec![Message::system(prompt.system), Message::user(prompt.user)];
            let mut result = Err(String::new());
            let mut attempt = 0;
            // One line per failed attempt: the first and the last end up in the error.
            let mut failures: Vec<String> = Vec::new();
            while attempt <= self.max_repairs {
                attempt += 1;
                let hash = conversation_hash(&messages);
                let reply = match backend.complete(&messages, &self.params) {
                    Ok(r) => r,
                    Err(e) => {
                        let mut error = format!("{e:#}");
                        if let Some(last) = failures.last() {
                            // A replay miss on a repair turn is caused by this.
                            error.push_str(&format!(
                                "; attempt {} failed validation: {last}",
                                attempt - 1
                            ));
                        }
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
                                problems: vec![],
                            },
                            notes: vec![],
                        });
                        result = Err(format!("attempt {attempt}: {error}"));
                        break; // a failed request is not the model's mistake: no repair turn
                    }
                };
                let checked =
                    check_reply_with(self.sandbox, &reply.content, &c.object, self.probe_seed);
                let (validation, notes) = match &checked {
                    Ok(a) => (
                        Validation::Ok {
                            function: a.function.clone(),
                            bbox: a.bbox,
                        },
                        a.notes.clone(),
                    ),
                    Err(r) => (
                        Validation::Failed {
                            stage: r
                                .problems
                                .first()
                                .map(|p| p.stage.clone())
                                .unwrap_or_default(),
                            error: problems_text(&r.problems),
                            problems: r.problems.clone(),
                        },
                        r.notes.clone(),
                    ),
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
                    notes,
                });
                match checked {
                    Ok(a) => {
                        result = Ok(Generated {
                            object: c.object.clone(),
                            source: a.source,
                            function: a.function,
                            bbox: a.bbox,
                            attempts: attempt,
                        });
                        break;
                    }
                    Err(r) => {
                        failures.push(first_problem(&r.problems));
                        let mut e = format!(
                            "no valid predicate for '{}' after {attempt} attempt(s); attempt {attempt} failed at {}",
                            c.object,
                            failures.last().expect("just pushed")
                        );
                        if attempt > 1 {
                            e.push_str(&format!("; attempt 1 failed at {}", failures[0]));
                        }
                        result = Err(e);
                        if attempt <= self.max_repairs {
                            transcript.repair_rounds += 1;
                            messages.push(Message::assistant(reply.content));
                            messages.push(Message::user(repair_message(
                                self.templates,
                                &problems_text(&r.problems),
                            )?));
                        }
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
        for x in &transcript.exchanges {
            transcript.llm_latency_seconds += x.latency_seconds;
            if let Some(u) = &x.usage {
                transcript.prompt_tokens += u.prompt_tokens.unwrap_or(0);
                transcript.completion_tokens += u.completion_tokens.unwrap_or(0);
            }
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
        // Live runs probe at fresh random points; replay and recording need the fixed
        // lattice so that repair turns (which quote probe points) stay the same.
        probe_seed: (llm.kind == LlmKind::Openai && !llm.record).then(rand::random::<u64>),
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

    #[test]
    fn math_is_added_only_where_it_is_used_and_missing() {
        assert!(imports_math("import math\n") && imports_math("  import os, math\n"));
        assert!(!imports_math("import mathutils\n") && !imports_math("from math import pi\n"));
        assert!(uses_math("return math.hypot(x, y)") && uses_math("(math.pi)"));
        assert!(!uses_math("mymath.pi") && !uses_math("np.math.pi") && !uses_math("no"));
    }

    #[test]
    fn line_numbers_are_the_models_own() {
        let m =
            "  File \"<predicate>\", line 5, in f\n  File \"<predicate>\", line 12\nSyntaxError: x";
        assert_eq!(
            shift_lines(m, 1),
            "  File \"<predicate>\", line 4, in f\n  File \"<predicate>\", line 11\nSyntaxError: x"
        );
        assert_eq!(shift_lines(m, 0), m);
        let p = traceback_problem("parse", &shift_lines(m, 1));
        assert_eq!(p.message, "line 11: SyntaxError: x");
        assert!(p.detail.unwrap().contains("line 4, in f"));
    }

    #[test]
    fn a_box_is_read_in_min_max_order_only_when_that_is_a_box() {
        // Stated order: x 0.5..-0.5 is not a box; min/max order is.
        assert_eq!(
            as_min_max_order([0.5, -0.5, 0.0, 1.5, 0.5, 0.5]),
            Some([0.5, 1.5, -0.5, 0.5, 0.0, 0.5])
        );
        assert_eq!(as_min_max_order([0.5, 1.5, -0.5, 0.5, 0.0, 0.5]), None);
    }

    #[test]
    fn the_repair_text_lists_every_problem_within_its_cap() {
        let ps = vec![
            Problem::new("parse", "line 3: SyntaxError: expected ':'"),
            Problem::new("names", "the code must also define get_bounding_box_a()"),
        ];
        let t = problems_text(&ps);
        assert!(t.starts_with("1. [parse] line 3: SyntaxError"), "{t}");
        assert!(t.contains("\n2. [names] the code must also define get_bounding_box_a()"));
        assert_eq!(
            first_problem(&ps),
            "parse: line 3: SyntaxError: expected ':' (and 1 more problem(s))"
        );
        let big: Vec<Problem> = (0..50)
            .map(|i| Problem {
                stage: "answers".into(),
                message: format!("problem {i}"),
                detail: Some("x".repeat(5000)),
            })
            .collect();
        let t = problems_text(&big);
        assert!(t.len() <= REPAIR_CAP + 100, "{}", t.len());
        assert!(t.contains("1. [answers] problem 0") && t.contains("more problem(s) not shown"));
        assert!(t.contains("[... cut at 900 characters]"));
    }
}
