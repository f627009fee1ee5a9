#!/usr/bin/env python3
"""A ROS 2 peer for `stpr node`, written with Eclipse Cyclone DDS (one of ROS 2's own
middlewares) and rosbags (ROS 2's message definitions and CDR, in pure Python).

It joins the DDS domain after the node has published and checks, independently of stpr:
  * the keepout mask arrives (transient local) as nav_msgs/msg/OccupancyGrid, from a
    writer of that DDS type name, with the expected size, resolution, origin and frame;
  * the nav2_msgs/msg/CostmapFilterInfo points the KeepoutFilter at the mask;
  * the status (JSON in std_msgs/msg/String) counts what the mask holds;
  * every mask cell within the robot radius of a point the predicates forbid (run here in
    CPython on a dense grid, at heights across the robot's body) is keepout (100), so
    cells proved free are free.
Every message is decoded twice: by Cyclone (its IDL types below) and by rosbags from the
raw CDR bytes; the two must agree.

Prints one JSON line with what it saw; exits 0 when every check passed, 1 otherwise.
"""

import argparse
import glob
import json
import math
import os
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Qos, Policy
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float32, float64, int8, int32, sequence, uint8, uint32
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

COSTMAP_FILTER_INFO_MSG = """
std_msgs/Header header
uint8 type
string filter_mask_topic
float32 base
float32 multiplier
"""


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class PointMsg(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: PointMsg
    orientation: Quaternion


@dataclass
class MapMetaData(IdlStruct, typename="nav_msgs::msg::dds_::MapMetaData_"):
    map_load_time: Time
    resolution: float32
    width: uint32
    height: uint32
    origin: Pose


@dataclass
class OccupancyGrid(IdlStruct, typename="nav_msgs::msg::dds_::OccupancyGrid_"):
    header: Header
    info: MapMetaData
    data: sequence[int8]


@dataclass
class CostmapFilterInfo(IdlStruct, typename="nav2_msgs::msg::dds_::CostmapFilterInfo_"):
    header: Header
    type: uint8
    filter_mask_topic: str
    base: float32
    multiplier: float32


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


RAW = {}


def keep_raw(cls):
    """Keeps the CDR bytes of every sample Cyclone decodes as `cls`."""
    decode = cls.deserialize

    def deserialize(data, has_header=True, use_version_2=None):
        RAW.setdefault(cls.__name__, []).append(bytes(data))
        return decode(data, has_header=has_header, use_version_2=use_version_2)

    cls.deserialize = deserialize
    return cls


def typestore():
    ts = get_typestore(Stores.ROS2_HUMBLE)
    ts.register(get_types_from_msg(COSTMAP_FILTER_INFO_MSG, "nav2_msgs/msg/CostmapFilterInfo"))
    return ts


class Failures:
    def __init__(self):
        self.items = []

    def check(self, ok, what):
        if not ok:
            self.items.append(what)
        return ok


def take_one(reader, deadline):
    while time.monotonic() < deadline:
        got = reader.take(N=1)
        if got:
            return got[0]
        time.sleep(0.05)
    return None


def load_predicates(folder):
    preds = []
    for path in sorted(glob.glob(os.path.join(folder, "*.py"))):
        env = {"__name__": "predicate"}
        with open(path, encoding="utf-8") as f:
            exec(compile(f.read(), path, "exec"), env)  # noqa: S102 - validated predicates, in a test
        names = [n for n in env if n.startswith("is_in_constraints_") and callable(env[n])]
        if len(names) != 1:
            raise SystemExit(f"{path}: expected one is_in_constraints_ function, found {names}")
        preds.append((os.path.basename(path), env[names[0]]))
    return preds


def frange(lo, hi, step):
    n = int(math.floor((hi - lo) / step + 1e-9))
    return [lo + i * step for i in range(n + 1)]


def check_mask_against_predicates(grid, predicates, radius, heights, spacing, f):
    """Every cell within `radius` of a forbidden point must be 100. Returns counts."""
    w, h, res = grid["width"], grid["height"], grid["resolution"]
    ox, oy = grid["origin"]
    data = grid["data"]
    forbidden = 0
    checked_cells = set()
    violations = []
    xs = frange(ox, ox + w * res, spacing)
    ys = frange(oy, oy + h * res, spacing)
    for name, pred in predicates:
        for y in ys:
            for x in xs:
                hit = False
                for z in heights:
                    try:
                        v = pred(x, y, z)
                    except Exception:  # an error counts as forbidden, as in stpr
                        v = True
                    if v is True or (v is not False and bool(v)):
                        hit = True
                        break
                if not hit:
                    continue
                forbidden += 1
                i0 = max(0, int(math.floor((x - radius - ox) / res)))
                i1 = min(w - 1, int(math.floor((x + radius - ox) / res)))
                j0 = max(0, int(math.floor((y - radius - oy) / res)))
                j1 = min(h - 1, int(math.floor((y + radius - oy) / res)))
                for j in range(j0, j1 + 1):
                    cy0, cy1 = oy + j * res, oy + (j + 1) * res
                    dy = max(cy0 - y, y - cy1, 0.0)
                    for i in range(i0, i1 + 1):
                        cx0, cx1 = ox + i * res, ox + (i + 1) * res
                        dx = max(cx0 - x, x - cx1, 0.0)
                        if math.hypot(dx, dy) <= radius:
                            checked_cells.add(j * w + i)
                            if data[j * w + i] != 100 and len(violations) < 10:
                                violations.append(
                                    {"predicate": name, "point": [x, y], "cell": [i, j], "value": data[j * w + i]}
                                )
    f.check(forbidden > 0, "the predicates forbid no point of the dense grid: the check would be vacuous")
    f.check(not violations, f"cells within the robot radius of forbidden points are not keepout: {violations}")
    return {"forbidden_points": forbidden, "cells_near_forbidden": len(checked_cells), "violations": len(violations)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--mask-topic", default="/keepout_filter_mask")
    ap.add_argument("--info-topic", default="/costmap_filter_info")
    ap.add_argument("--status-topic", default="/stpr/status")
    ap.add_argument("--frame", default="map")
    ap.add_argument("--width", type=int, required=True)
    ap.add_argument("--height", type=int, required=True)
    ap.add_argument("--resolution", type=float, required=True)
    ap.add_argument("--origin", type=float, nargs=2, required=True)
    ap.add_argument("--predicates", required=True, help="folder of validated predicate files")
    ap.add_argument("--radius", type=float, required=True)
    ap.add_argument("--heights", type=float, nargs="+", required=True)
    ap.add_argument("--spacing", type=float, default=0.02)
    ap.add_argument("--timeout", type=float, default=60.0)
    a = ap.parse_args()

    for cls in (OccupancyGrid, CostmapFilterInfo, String):
        keep_raw(cls)
    f = Failures()
    dp = DomainParticipant(a.domain)
    qos = Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(1),
    )
    readers = {}
    for key, cls, name in (
        ("mask", OccupancyGrid, a.mask_topic),
        ("info", CostmapFilterInfo, a.info_topic),
        ("status", String, a.status_topic),
    ):
        readers[key] = DataReader(dp, Topic(dp, "rt" + name, cls), qos=qos)
    deadline = time.monotonic() + a.timeout
    got = {k: take_one(r, deadline) for k, r in readers.items()}
    seen = {k: v is not None for k, v in got.items()}
    out = {"received": seen}
    if not all(seen.values()):
        f.check(False, f"not every topic delivered within {a.timeout} s: {seen}")
        out["failures"] = f.items
        print(json.dumps(out))
        return 1

    # Who wrote them: the writers' DDS type names as discovery reports them.
    types = {}
    for key, r in readers.items():
        names = set()
        for handle in r.get_matched_publications():
            names.add(r.get_matched_publication_data(handle).type_name)
        types[key] = sorted(names)
    out["writer_types"] = types
    f.check(types["mask"] == ["nav_msgs::msg::dds_::OccupancyGrid_"], f"mask writer type {types['mask']}")
    f.check(types["info"] == ["nav2_msgs::msg::dds_::CostmapFilterInfo_"], f"info writer type {types['info']}")
    f.check(types["status"] == ["std_msgs::msg::dds_::String_"], f"status writer type {types['status']}")

    ts = typestore()
    m_raw = ts.deserialize_cdr(RAW["OccupancyGrid"][-1], "nav_msgs/msg/OccupancyGrid")
    i_raw = ts.deserialize_cdr(RAW["CostmapFilterInfo"][-1], "nav2_msgs/msg/CostmapFilterInfo")
    s_raw = ts.deserialize_cdr(RAW["String"][-1], "std_msgs/msg/String")
    m, info, st = got["mask"], got["info"], got["status"]

    # The two decoders agree.
    f.check(list(m_raw.data) == list(m.data), "rosbags and Cyclone decode different mask data")
    f.check(
        (m_raw.info.width, m_raw.info.height, m_raw.header.frame_id) == (m.info.width, m.info.height, m.header.frame_id),
        "rosbags and Cyclone decode different mask metadata",
    )
    f.check(
        (i_raw.type, i_raw.filter_mask_topic, i_raw.base, i_raw.multiplier)
        == (info.type, info.filter_mask_topic, info.base, info.multiplier),
        "rosbags and Cyclone decode different filter info",
    )
    f.check(s_raw.data == st.data, "rosbags and Cyclone decode different status text")

    # The mask's metadata.
    mi = m_raw.info
    f.check(m_raw.header.frame_id == a.frame, f"mask frame {m_raw.header.frame_id!r}")
    f.check((mi.width, mi.height) == (a.width, a.height), f"mask size {mi.width} x {mi.height}, expected {a.width} x {a.height}")
    f.check(abs(mi.resolution - a.resolution) < 1e-6, f"mask resolution {mi.resolution}")
    o = mi.origin
    f.check(
        abs(o.position.x - a.origin[0]) < 1e-9 and abs(o.position.y - a.origin[1]) < 1e-9 and o.position.z == 0.0,
        f"mask origin {o.position.x}, {o.position.y}, {o.position.z}; expected {a.origin}",
    )
    f.check((o.orientation.x, o.orientation.y, o.orientation.z, o.orientation.w) == (0.0, 0.0, 0.0, 1.0), "mask origin is rotated")
    data = [int(v) for v in m_raw.data]
    f.check(len(data) == mi.width * mi.height, f"mask has {len(data)} cells, not width x height")
    values = sorted(set(data))
    f.check(set(values) <= {0, 100}, f"mask values {values} (only 0 and 100 are expected)")
    free = data.count(0)
    keepout = data.count(100)

    # The filter info.
    f.check(i_raw.type == 0, f"filter type {i_raw.type} (0 = keepout)")
    f.check(i_raw.filter_mask_topic == a.mask_topic, f"filter_mask_topic {i_raw.filter_mask_topic!r}")
    f.check(i_raw.base == 0.0 and i_raw.multiplier == 1.0, f"base {i_raw.base}, multiplier {i_raw.multiplier}")
    f.check(i_raw.header.frame_id == a.frame, f"filter info frame {i_raw.header.frame_id!r}")

    # The status counts what was published.
    status = json.loads(s_raw.data)
    f.check(status.get("event") == "mask_published", f"status event {status.get('event')!r}: {status}")
    f.check(status.get("cells") == len(data), f"status cells {status.get('cells')} vs {len(data)}")
    f.check(status.get("free") == free, f"status free {status.get('free')} vs {free} zeros in the mask")
    f.check(
        status.get("blocked", 0) + status.get("undecided", 0) == keepout,
        f"status blocked + undecided {status.get('blocked')} + {status.get('undecided')} vs {keepout} keepout cells",
    )
    f.check(free > 0, "no cell is free")

    grid = {"width": mi.width, "height": mi.height, "resolution": float(mi.resolution),
            "origin": [o.position.x, o.position.y], "data": data}
    preds = load_predicates(a.predicates)
    f.check(len(preds) > 0, "no predicate files")
    near = check_mask_against_predicates(grid, preds, a.radius, a.heights, a.spacing, f)

    out.update({
        "width": mi.width, "height": mi.height, "resolution": float(mi.resolution),
        "origin": [o.position.x, o.position.y], "frame": m_raw.header.frame_id,
        "free": free, "keepout": keepout,
        "filter_info": {"type": int(i_raw.type), "filter_mask_topic": i_raw.filter_mask_topic,
                        "base": float(i_raw.base), "multiplier": float(i_raw.multiplier)},
        "status": status, "predicates": [p[0] for p in preds], **near,
        "failures": f.items,
    })
    print(json.dumps(out))
    return 0 if not f.items else 1


if __name__ == "__main__":
    sys.exit(main())
