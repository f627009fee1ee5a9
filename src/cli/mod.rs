//! The command line: flags become the library's configuration, the library does the
//! work, and this module prints. Nothing outside `src/cli/` and `main.rs` knows clap.

mod args;
mod audit;
mod demo;
mod eval;
mod fuzz;
mod generate;
mod node;
mod plan;
mod term;
mod world;

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use stpr::InputError;

#[derive(Parser)]
#[command(
    name = "stpr",
    version,
    about = "Plan robot paths that obey \"don't do that\" constraints; LLM-written predicates run in a wasm sandbox.",
    after_help = stpr::outcome::EXIT_CODES
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a predicate on sample points in the sandbox and print its audit.
    Audit(audit::AuditArgs),
    /// Throw random and edge-case points at a predicate and report every finding.
    Fuzz(fuzz::FuzzArgs),
    /// List every collision element of a Gazebo SDF world with its world bounding box.
    World(world::WorldArgs),
    /// Run A* on every problem of a MovingAI scenario and check the optimal lengths.
    Movingai(world::MovingAiArgs),
    /// Plan a scenario end to end: predicates, then proofs on cells (certified) or
    /// sampling, planning and a certificate (the paper's method).
    Plan(plan::PlanArgs),
    /// Reproduce the paper's tables over scenarios, planners, seeds and K.
    Eval(eval::EvalArgs),
    /// Print the rendered prompts of a scenario.
    Prompt(generate::PromptArgs),
    /// Ask the LLM for a scenario's predicates, validate them in the sandbox, write them.
    Generate(generate::GenerateArgs),
    /// Store a reply for offline replay.
    #[command(subcommand)]
    Replies(RepliesCommand),
    /// The offline demo: every bundled scenario end to end, an audit and a fuzz run.
    Demo(demo::DemoArgs),
    /// A ROS 2 node: publish the scenario's proved keepout mask for Nav2's
    /// KeepoutFilter, with its filter info and a JSON status, and serve until stopped.
    Node(node::NodeArgs),
}

#[derive(Subcommand)]
enum RepliesCommand {
    /// Store a reply for one constraint, keyed by the prompt as rendered now.
    Add(generate::RepliesArgs),
}

/// A sandbox whose set-up notes (an unsafe or read-only cache directory: the guest
/// was compiled in memory) are printed as warnings.
fn noted(sandbox: anyhow::Result<stpr_runtime::Sandbox>) -> anyhow::Result<stpr_runtime::Sandbox> {
    let sandbox = sandbox?;
    for note in sandbox.cache_notes() {
        eprintln!("stpr: warning: {}", term::clean(note));
    }
    Ok(sandbox)
}

/// A sandbox with the default limits.
fn default_sandbox() -> anyhow::Result<stpr_runtime::Sandbox> {
    noted(stpr_runtime::Sandbox::new())
}

/// Parses the command line, runs the command and maps errors to exit codes: 2 for
/// [`InputError`]s (and clap's own usage errors), 1 for every other failure.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Audit(a) => audit::run(&a),
        Command::Fuzz(a) => fuzz::run(&a),
        Command::World(a) => world::world(&a),
        Command::Movingai(a) => world::movingai(&a),
        Command::Plan(a) => plan::run(&a),
        Command::Eval(a) => eval::run(&a),
        Command::Prompt(a) => generate::prompt(&a),
        Command::Generate(a) => generate::generate(&a),
        Command::Replies(RepliesCommand::Add(a)) => generate::replies_add(&a),
        Command::Demo(a) => demo::run(&a),
        Command::Node(a) => node::run(&a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("stpr: error: {}", term::clean(&format!("{e:#}")));
            if e.downcast_ref::<InputError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
