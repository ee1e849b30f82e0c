"""Independent reading of an OSM extract with pyosmium (libosmium), for the loader tests.

    osm_peer.py FILE [--window LAT LON SIZE]

Prints JSON: road ways, distinct road nodes, total road length (haversine, osmium.geom), and with --window
the road length inside the square window, measured by sampling each segment every 0.1 m in the window's
local frame (no clipping code shared with the Rust side). The road rule is the documented one: a way with
a `highway` tag whose value is not excluded, and not area=yes or access=no.
"""
import json
import math
import sys

import osmium

EXCLUDED = {"proposed", "construction", "abandoned", "disused", "razed", "planned", "platform", "bus_stop",
            "elevator", "emergency_bay", "rest_area", "services", "raceway", "escape", "no", "none"}
R = 6371008.8


def is_road(tags):
    highway = tags.get("highway")
    if highway is None or highway in EXCLUDED:
        return False
    return tags.get("area") != "yes" and tags.get("access") != "no"


def main():
    path = sys.argv[1]
    window = None
    if len(sys.argv) > 2 and sys.argv[2] == "--window":
        window = tuple(float(v) for v in sys.argv[3:6])
    ways = 0
    nodes = set()
    length = 0.0
    inside = 0.0
    for obj in osmium.FileProcessor(path).with_locations():
        if not obj.is_way() or not is_road(obj.tags):
            continue
        ways += 1
        points = [(n.ref, n.location) for n in obj.nodes]
        for ref, loc in points:
            if loc.valid():
                nodes.add(ref)
        if all(loc.valid() for _, loc in points):
            length += osmium.geom.haversine_distance(obj.nodes)
        else:
            # A way cut by the extract's boundary: libosmium's formula over the pairs it has both ends of.
            length += sum(_haversine(a, b) for (_, a), (_, b) in zip(points, points[1:]) if a.valid() and b.valid())
        if window:
            inside += sum(_inside_length(a, b, window) for (_, a), (_, b) in zip(points, points[1:]) if a.valid() and b.valid())
    out = {"ways": ways, "nodes": len(nodes), "length_m": length}
    if window:
        out["window_length_m"] = inside
        out["window_density_km_per_km2"] = inside / 1e3 / (window[2] * window[2] / 1e6)
    print(json.dumps(out))


OSMIUM_RADIUS = 6372797.560856  # libosmium's haversine radius


def _haversine(a, b):
    la1, la2 = math.radians(a.lat), math.radians(b.lat)
    h = math.sin((la2 - la1) / 2) ** 2 + math.cos(la1) * math.cos(la2) * math.sin(math.radians(b.lon - a.lon) / 2) ** 2
    return 2 * OSMIUM_RADIUS * math.asin(math.sqrt(h))


def _inside_length(a, b, window):
    lat0, lon0, size = window
    def local(loc):
        x = R * math.cos(math.radians(lat0)) * math.radians(loc.lon - lon0) + size / 2
        y = R * math.radians(loc.lat - lat0) + size / 2
        return x, y
    (ax, ay), (bx, by) = local(a), local(b)
    seg = math.hypot(bx - ax, by - ay)
    if seg == 0:
        return 0.0
    if max(ax, bx) < 0 or min(ax, bx) > size or max(ay, by) < 0 or min(ay, by) > size:
        return 0.0
    n = max(1, math.ceil(seg / 0.1))
    count = 0
    for i in range(n):
        t = (i + 0.5) / n
        x, y = ax + t * (bx - ax), ay + t * (by - ay)
        if 0 <= x <= size and 0 <= y <= size:
            count += 1
    return seg * count / n


if __name__ == "__main__":
    main()
