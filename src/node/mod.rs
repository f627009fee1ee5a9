//! `stpr node`: stpr on the robot, as a ROS 2 node. It loads a scenario's predicates
//! into the sandbox once, proves a keepout mask for the robot's body ([`mask`]) and
//! publishes what Nav2's KeepoutFilter reads ([`ros`], messages in [`msgs`]): a
//! `nav_msgs/msg/OccupancyGrid` and the `nav2_msgs/msg/CostmapFilterInfo` pointing at
//! it, both transient-local, plus a JSON status ([`status`]).
//!
//! Plans on request, live instructions and moving objects are not here yet (issue 27).

pub mod mask;
pub mod msgs;
pub mod ros;
pub mod status;

use std::path::Path;

use stpr_planner::region::Region;
use stpr_runtime::Sandbox;

use crate::generate::generate_predicates;
use crate::llm::LlmConfig;
use crate::pipeline::regions::{self, SandboxRegion};
use crate::pipeline::search::Problem;
use crate::scenario::{BodyModel, Scenario};

use mask::{prove_mask, MaskGrid, ProvedMask};
use msgs::{CostmapFilterInfo, Header, MapMetaData, OccupancyGrid, Point, Pose, Time};
use ros::{RosNode, Topics};
use status::{to_json, Failed, MaskPublished};

/// The node's settings (the CLI's flags).
#[derive(Clone, Debug)]
pub struct NodeConfig {
    /// Node name, topics and DDS domain.
    pub topics: Topics,
    /// The mask's frame.
    pub frame: String,
    /// Cell side, metres.
    pub resolution: f64,
    /// The corner of cell (0, 0); default the world's lowest corner.
    pub origin: Option<[f64; 2]>,
    /// Cells along x and y; default enough to cover the world's bounds.
    pub size: Option<[usize; 2]>,
    /// How often an undecided cell is split in four before it is left keepout.
    pub split_depth: u32,
    /// The body model, overriding the scenario's.
    pub body: Option<BodyModel>,
}

/// The defaults of Nav2's keepout filter tutorial, stpr's status topic, 5 cm cells.
impl Default for NodeConfig {
    fn default() -> Self {
        NodeConfig {
            topics: Topics {
                node_name: "stpr".into(),
                mask: "/keepout_filter_mask".into(),
                filter_info: "/costmap_filter_info".into(),
                status: "/stpr/status".into(),
                domain_id: 0,
            },
            frame: "map".into(),
            resolution: 0.05,
            origin: None,
            size: None,
            split_depth: 2,
            body: None,
        }
    }
}

/// A node that is up: what it published (or why it published nothing but a status).
pub struct Running {
    /// The status it published.
    pub outcome: Result<MaskPublished, String>,
    _ros: RosNode,
}

impl Running {
    /// Serves until the process is stopped (transient-local topics keep answering late
    /// subscribers; DDS runs on its own threads).
    pub fn serve(self) -> ! {
        loop {
            std::thread::park();
        }
    }
}

/// Loads the scenario (errors in it are [`crate::InputError`]s, before anything joins
/// the DDS domain), joins the domain, loads and proves, and publishes. A failure after
/// joining is published on the status topic and returned in [`Running::outcome`].
pub fn start(
    path: &Path,
    llm: &LlmConfig,
    sandbox: &Sandbox,
    cfg: &NodeConfig,
) -> anyhow::Result<Running> {
    for (what, name) in [
        ("mask", &cfg.topics.mask),
        ("filter info", &cfg.topics.filter_info),
        ("status", &cfg.topics.status),
    ] {
        ros::topic_name(what, name)?;
    }
    if cfg.frame.is_empty() {
        return Err(crate::InputError("the mask's frame must not be empty".into()).into());
    }
    let (scenario, world) = Scenario::load_with_world(path)?;
    let problem = Problem::new(&scenario, &world, cfg.body);
    let grid = MaskGrid::covering(&problem.bounds, cfg.resolution, cfg.origin, cfg.size)?;
    let ros = RosNode::new(&cfg.topics)?;
    let outcome = match prove(
        &scenario,
        &world,
        &problem,
        &grid,
        llm,
        sandbox,
        cfg.split_depth,
    ) {
        Ok((m, predicates, warnings)) => {
            let status = published(&scenario, cfg, &problem, &m, predicates, warnings);
            publish(&ros, cfg, &m).map(|()| status)
        }
        Err(e) => Err(e),
    };
    let outcome = outcome.map_err(|e| format!("{e:#}"));
    let json = match &outcome {
        Ok(s) => to_json(s),
        Err(e) => to_json(&Failed::new(&scenario.name, e.clone())),
    };
    ros.publish_status(json)?;
    Ok(Running { outcome, _ros: ros })
}

type Proof = (ProvedMask, Vec<String>, Vec<String>);

/// The predicates, generated (or replayed) and loaded once, and the mask they prove.
fn prove(
    scenario: &Scenario,
    world: &stpr_planner::world::World,
    problem: &Problem,
    grid: &MaskGrid,
    llm: &LlmConfig,
    sandbox: &Sandbox,
    split_depth: u32,
) -> anyhow::Result<Proof> {
    let (results, _) = generate_predicates(scenario, world, llm, sandbox)?;
    let mut generated = Vec::new();
    for g in results {
        generated.push(g.map_err(|e| anyhow::anyhow!("constraint generation failed: {e}"))?);
    }
    let mut loaded: Vec<SandboxRegion> = regions::load_regions(&generated, sandbox)?;
    let statics = world.statics(problem.body, problem.height);
    let m = {
        let mut dyn_regions: Vec<&mut dyn Region> =
            loaded.iter_mut().map(|r| r as &mut dyn Region).collect();
        prove_mask(grid, &statics, &mut dyn_regions, split_depth)
    };
    let audits: Vec<_> = loaded.iter().map(|r| r.predicate.audit()).collect();
    let predicates = audits
        .iter()
        .map(|a| format!("{} ({})", a.function, a.tier))
        .collect();
    let mut warnings: Vec<String> = crate::pipeline::prove::not_compiled(&loaded)
        .into_iter()
        .map(|n| format!("{n} is not compiled: it answers no box queries, so every cell it could reach is keepout"))
        .collect();
    warnings.extend(regions::warnings(&audits));
    Ok((m, predicates, warnings))
}

fn published(
    scenario: &Scenario,
    cfg: &NodeConfig,
    problem: &Problem,
    m: &ProvedMask,
    predicates: Vec<String>,
    warnings: Vec<String>,
) -> MaskPublished {
    let (z0, z1) = problem.body.z_band(problem.height, problem.radius());
    MaskPublished {
        event: "mask_published",
        scenario: scenario.name.clone(),
        mask_topic: cfg.topics.mask.clone(),
        filter_info_topic: cfg.topics.filter_info.clone(),
        frame: cfg.frame.clone(),
        width: m.grid.width,
        height: m.grid.height,
        resolution: m.grid.resolution,
        origin: m.grid.origin,
        cells: m.grid.len(),
        free: m.free,
        blocked: m.blocked,
        undecided: m.undecided,
        box_queries: m.box_queries,
        robot_radius: problem.radius(),
        z_band: [z0, z1],
        seconds: m.seconds,
        predicates,
        warnings,
    }
}

/// The mask and the filter info, as Nav2 reads them.
fn publish(ros: &RosNode, cfg: &NodeConfig, m: &ProvedMask) -> anyhow::Result<()> {
    let now = Time::now();
    let header = Header {
        stamp: now,
        frame_id: cfg.frame.clone(),
    };
    ros.publish_mask(occupancy_grid(header.clone(), m))?;
    ros.publish_info(CostmapFilterInfo {
        header,
        filter_type: msgs::KEEPOUT_FILTER,
        filter_mask_topic: cfg.topics.mask.clone(),
        base: 0.0,
        multiplier: 1.0,
    })
}

/// The mask as a `nav_msgs/msg/OccupancyGrid`.
pub fn occupancy_grid(header: Header, m: &ProvedMask) -> OccupancyGrid {
    let g = &m.grid;
    OccupancyGrid {
        info: MapMetaData {
            map_load_time: header.stamp,
            resolution: g.resolution as f32,
            width: g.width as u32,
            height: g.height as u32,
            origin: Pose {
                position: Point {
                    x: g.origin[0],
                    y: g.origin[1],
                    z: 0.0,
                },
                ..Default::default()
            },
        },
        header,
        data: m.data.clone(),
    }
}
