//! `stpr node`: the ROS 2 node (the library's `node` module does the work).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use stpr::node::ros::Topics;
use stpr::node::{self, NodeConfig};
use stpr::scenario::BodyModel;
use stpr::InputError;

use super::args::{body_parser, positive, LlmArgs, TierArg};
use super::term::clean;

#[derive(Args, Debug)]
pub struct NodeArgs {
    pub scenario: PathBuf,
    /// Mask cell side (m).
    #[arg(long, default_value_t = 0.05, value_parser = positive)]
    pub resolution: f64,
    /// The corner of cell (0, 0) as X,Y in the frame (default: the world's lowest corner).
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true, value_parser = pair::<f64>)]
    pub origin: Option<[f64; 2]>,
    /// Cells along x and y as W,H (default: enough to cover the world).
    #[arg(long, value_name = "W,H", value_parser = pair::<usize>)]
    pub cells: Option<[usize; 2]>,
    /// How often an undecided cell is split in four before it is left keepout.
    #[arg(long, default_value_t = 2)]
    pub split_depth: u32,
    /// The mask's frame.
    #[arg(long, default_value = "map")]
    pub frame: String,
    #[arg(long, default_value = "/keepout_filter_mask")]
    pub mask_topic: String,
    #[arg(long, default_value = "/costmap_filter_info")]
    pub filter_info_topic: String,
    #[arg(long, default_value = "/stpr/status")]
    pub status_topic: String,
    #[arg(long, default_value = "stpr")]
    pub node_name: String,
    /// The DDS domain (default: $ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    pub domain_id: Option<u16>,
    /// The robot's body, overriding the scenario's.
    #[arg(long, value_parser = body_parser())]
    pub body: Option<BodyModel>,
    #[command(flatten)]
    pub llm: LlmArgs,
    #[command(flatten)]
    pub tier: TierArg,
}

/// `A,B` as two numbers.
fn pair<T: std::str::FromStr>(s: &str) -> Result<[T; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    match parts.as_slice() {
        [a, b] => match (a.parse(), b.parse()) {
            (Ok(a), Ok(b)) => Ok([a, b]),
            _ => Err(format!("expected two numbers A,B, got '{s}'")),
        },
        _ => Err(format!("expected two numbers A,B, got '{s}'")),
    }
}

fn domain_id(flag: Option<u16>) -> anyhow::Result<u16> {
    if let Some(d) = flag {
        return Ok(d);
    }
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => v.trim().parse().map_err(|_| {
            InputError(format!("ROS_DOMAIN_ID must be a number 0-232, got '{v}'")).into()
        }),
        _ => Ok(0),
    }
}

pub fn run(args: &NodeArgs) -> anyhow::Result<ExitCode> {
    let cfg = NodeConfig {
        topics: Topics {
            node_name: args.node_name.clone(),
            mask: args.mask_topic.clone(),
            filter_info: args.filter_info_topic.clone(),
            status: args.status_topic.clone(),
            domain_id: domain_id(args.domain_id)?,
        },
        frame: args.frame.clone(),
        resolution: args.resolution,
        origin: args.origin,
        size: args.cells,
        split_depth: args.split_depth,
        body: args.body,
    };
    let sandbox = args.tier.sandbox()?;
    let running = node::start(&args.scenario, &(&args.llm).into(), &sandbox, &cfg)?;
    match &running.outcome {
        Ok(s) => {
            println!(
                "stpr node: published a {} x {} mask at {} m on {} ({} free, {} blocked, {} undecided; {} box queries, {:.3} s) and the filter info on {}",
                s.width,
                s.height,
                s.resolution as f32,
                clean(&s.mask_topic),
                s.free,
                s.blocked,
                s.undecided,
                s.box_queries,
                s.seconds,
                clean(&s.filter_info_topic)
            );
            for w in &s.warnings {
                println!("  warning: {}", clean(w));
            }
        }
        Err(e) => eprintln!(
            "stpr: error: {} (said on {}; no mask published)",
            clean(e),
            clean(&cfg.topics.status)
        ),
    }
    println!("stpr node: serving until stopped (Ctrl-C)");
    running.serve()
}
