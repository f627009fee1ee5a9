//! The node on ROS 2's wire: a DDS participant (`ros2-client`, on RustDDS) with the
//! topics the node publishes. The mask, the filter info and the status are reliable
//! and transient-local with depth 1 (as Nav2's map and filter-info servers publish), so
//! a subscriber that joins late gets the latest of each.

use std::fmt::Debug;
use std::thread::JoinHandle;

use anyhow::anyhow;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile,
};
use serde::Serialize;

use super::msgs::{
    CostmapFilterInfo, OccupancyGrid, StringMsg, TypeName, COSTMAP_FILTER_INFO, OCCUPANCY_GRID,
    STRING,
};
use crate::InputError;

/// Where the node lives on the ROS graph.
#[derive(Clone, Debug)]
pub struct Topics {
    /// The node's name (no namespace).
    pub node_name: String,
    /// `nav_msgs/msg/OccupancyGrid`, the mask.
    pub mask: String,
    /// `nav2_msgs/msg/CostmapFilterInfo`.
    pub filter_info: String,
    /// `std_msgs/msg/String` with JSON.
    pub status: String,
    /// The DDS domain (ROS_DOMAIN_ID).
    pub domain_id: u16,
}

/// An absolute topic name (`/a/b`) as ros2-client's [`Name`]; anything else is an
/// [`InputError`] naming it.
pub fn topic_name(what: &str, name: &str) -> Result<Name, InputError> {
    let bad = |why: String| InputError(format!("bad {what} topic '{name}': {why}"));
    if !name.starts_with('/') {
        return Err(bad("it must be absolute (start with '/')".into()));
    }
    Name::parse(name).map_err(|e| bad(format!("{e}")))
}

/// The reliable, transient-local, depth-1 profile of the node's topics.
pub fn latched_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

fn create_err(what: &str, e: impl Debug) -> anyhow::Error {
    anyhow!("ROS 2: cannot create {what}: {e:?}")
}

/// The participant, the node and its publishers. Dropping it leaves the graph.
pub struct RosNode {
    /// The spinner's thread (ROS graph discovery info); it ends with the node.
    _spinner: Option<JoinHandle<()>>,
    mask: Publisher<OccupancyGrid>,
    info: Publisher<CostmapFilterInfo>,
    status: Publisher<StringMsg>,
    // Last: the publishers above belong to it.
    _node: Node,
}

impl RosNode {
    /// Joins the DDS domain and creates the node's topics and publishers.
    pub fn new(t: &Topics) -> anyhow::Result<RosNode> {
        let names = [
            topic_name("mask", &t.mask)?,
            topic_name("filter info", &t.filter_info)?,
            topic_name("status", &t.status)?,
        ];
        let node_name = NodeName::new("/", &t.node_name)
            .map_err(|e| InputError(format!("bad node name '{}': {e}", t.node_name)))?;
        let context = Context::with_options(ContextOptions::new().domain_id(t.domain_id))
            .map_err(|e| create_err("the DDS participant", e))?;
        let mut node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| create_err("the node", e))?;
        let qos = latched_qos();
        let [mask_name, info_name, status_name] = names;
        let mask = publisher(&mut node, &mask_name, OCCUPANCY_GRID, &qos)?;
        let info = publisher(&mut node, &info_name, COSTMAP_FILTER_INFO, &qos)?;
        let status = publisher(&mut node, &status_name, STRING, &qos)?;
        // The spinner answers ROS 2's graph queries (`ros2 node list`); publishing works
        // without it, so a spinner that cannot start is not fatal.
        let spinner = node.spinner().ok().map(|s| {
            std::thread::spawn(move || {
                let _ = futures::executor::block_on(s.spin());
            })
        });
        Ok(RosNode {
            _spinner: spinner,
            mask,
            info,
            status,
            _node: node,
        })
    }

    /// Publishes the mask.
    pub fn publish_mask(&self, m: OccupancyGrid) -> anyhow::Result<()> {
        self.mask
            .publish(m)
            .map_err(|e| anyhow!("ROS 2: cannot publish the mask: {e}"))
    }

    /// Publishes the filter info.
    pub fn publish_info(&self, m: CostmapFilterInfo) -> anyhow::Result<()> {
        self.info
            .publish(m)
            .map_err(|e| anyhow!("ROS 2: cannot publish the filter info: {e}"))
    }

    /// Publishes a status (JSON).
    pub fn publish_status(&self, json: String) -> anyhow::Result<()> {
        self.status
            .publish(StringMsg { data: json })
            .map_err(|e| anyhow!("ROS 2: cannot publish the status: {e}"))
    }
}

fn publisher<M: Serialize>(
    node: &mut Node,
    name: &Name,
    ty: TypeName,
    qos: &QosProfile,
) -> anyhow::Result<Publisher<M>> {
    let topic = node
        .create_topic(name, MessageTypeName::new(ty.package, ty.name), qos)
        .map_err(|e| create_err(&format!("topic {name}"), e))?;
    node.create_publisher(&topic, None)
        .map_err(|e| create_err(&format!("a publisher on {name}"), e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names_must_be_absolute_and_well_formed() {
        assert!(topic_name("mask", "/keepout_filter_mask").is_ok());
        assert!(topic_name("mask", "/stpr/status").is_ok());
        for bad in ["keepout", "/", "/a b", "/1x", "/a//b", ""] {
            let e = topic_name("mask", bad).unwrap_err();
            assert!(e.0.contains("bad mask topic"), "{bad}: {e}");
        }
    }
}
