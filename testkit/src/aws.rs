//! The AWS RoboMaker small house: its world file and its own route's waypoints.

use std::path::PathBuf;

/// routes/route.yaml, x and y of its 9 poses.
pub const ROUTE: [(f64, f64); 9] = [
    (5.18359947205, 1.49744713306),
    (8.28222084045, 2.15264034271),
    (8.30155944824, 1.45175802708),
    (2.79818558693, -3.52509260178),
    (2.74850773811, -1.83957350254),
    (-5.90015792847, -3.1342818737),
    (-5.64541149139, -2.90587878227),
    (-5.38433218002, -3.19463539124),
    (-5.41667556763, -3.14395284653),
];

/// The world file in ../shared/data.
pub fn world_file() -> PathBuf {
    crate::shared::world("aws_small_house/worlds/small_house.world")
}
