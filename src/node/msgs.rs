//! The ROS 2 messages the node publishes, as serde structs whose fields follow the
//! ROS 2 IDL order: CDR has no field names, so the order is the wire format. The DDS
//! type name of each is `<pkg>::msg::dds_::<Type>_` (see [`TypeName`]).

use serde::{Deserialize, Serialize};

/// A message type: its ROS 2 package and name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TypeName {
    /// `nav_msgs`, `nav2_msgs`, `std_msgs`.
    pub package: &'static str,
    /// `OccupancyGrid`, ...
    pub name: &'static str,
}

impl TypeName {
    /// The name DDS peers match on, as ROS 2's middlewares write it.
    pub fn dds(&self) -> String {
        format!("{}::msg::dds_::{}_", self.package, self.name)
    }
}

/// `nav_msgs/msg/OccupancyGrid`.
pub const OCCUPANCY_GRID: TypeName = TypeName {
    package: "nav_msgs",
    name: "OccupancyGrid",
};
/// `nav2_msgs/msg/CostmapFilterInfo`.
pub const COSTMAP_FILTER_INFO: TypeName = TypeName {
    package: "nav2_msgs",
    name: "CostmapFilterInfo",
};
/// `std_msgs/msg/String`.
pub const STRING: TypeName = TypeName {
    package: "std_msgs",
    name: "String",
};

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// The system clock now (zero before 1970 or after 2038, which no robot meets).
    pub fn now() -> Time {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        match i32::try_from(d.as_secs()) {
            Ok(sec) => Time {
                sec,
                nanosec: d.subsec_nanos(),
            },
            Err(_) => Time::default(),
        }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity rotation.
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// `nav_msgs/msg/MapMetaData`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapMetaData {
    pub map_load_time: Time,
    /// Metres per cell.
    pub resolution: f32,
    pub width: u32,
    pub height: u32,
    /// The corner of cell (0, 0) (its minimum x and y) in the frame.
    pub origin: Pose,
}

/// `nav_msgs/msg/OccupancyGrid`: row-major from the origin, x fastest; 0..=100 is the
/// probability of occupancy in percent, -1 unknown.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid {
    pub header: Header,
    pub info: MapMetaData,
    pub data: Vec<i8>,
}

/// `nav2_msgs/msg/CostmapFilterInfo`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CostmapFilterInfo {
    pub header: Header,
    /// 0: keepout (and lanes), 1: speed limit in percent, 2: speed limit in m/s.
    #[serde(rename = "type")]
    pub filter_type: u8,
    /// The topic the mask is published on.
    pub filter_mask_topic: String,
    /// A mask value v means `base + multiplier * v` to the filter.
    pub base: f32,
    pub multiplier: f32,
}

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}

/// CostmapFilterInfo's `type` of a keepout filter.
pub const KEEPOUT_FILTER: u8 = 0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_are_ros_2s() {
        assert_eq!(OCCUPANCY_GRID.dds(), "nav_msgs::msg::dds_::OccupancyGrid_");
        assert_eq!(
            COSTMAP_FILTER_INFO.dds(),
            "nav2_msgs::msg::dds_::CostmapFilterInfo_"
        );
        assert_eq!(STRING.dds(), "std_msgs::msg::dds_::String_");
    }

    #[test]
    fn the_time_is_split_into_seconds_and_nanoseconds() {
        let t = Time::now();
        assert!(t.sec > 1_600_000_000 && t.nanosec < 1_000_000_000);
    }
}
