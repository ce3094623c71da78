"""Draws the arm in 3D at the touch from a softtouch MCAP log, with matplotlib.

    softtouch run --env concrete --method proposed --duration 5 --out touch.mcap
    python python/examples/draw_arm3d.py touch.mcap docs/arm3d.png

Everything drawn comes from the log: the URDF from ``/robot_description`` (its ``<visual>``
cylinders, spheres and boxes in their materials' colours), the link poses from ``/tf``
(``foxglove.FrameTransforms``), the plate and the contact-force arrow from ``/scene``
(``foxglove.SceneUpdate``), at the ``/scene`` sample with the largest contact force in the
200 ms after first contact (the impact). ``/record`` and ``/robot_description`` are read with
``softtouch.read_log``; ``/tf`` and ``/scene`` are protobuf, decoded with the ``mcap`` and
``mcap-protobuf-support`` packages (``pip install matplotlib mcap mcap-protobuf-support``).
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from typing import Any, Dict, List, Tuple

import numpy as np

import softtouch

Pose = Tuple[np.ndarray, np.ndarray]  # rotation (3x3), origin (3,)


def quat_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def floats(s: str | None, n: int = 3) -> List[float]:
    return [float(v) for v in s.split()] if s else [0.0] * n


def urdf_visuals(urdf: str) -> List[Dict[str, Any]]:
    """Every ``<visual>`` of the URDF: link, local pose, geometry, RGBA."""
    root = ET.fromstring(urdf)
    named = {
        m.get("name"): floats(m.find("color").get("rgba"), 4)  # type: ignore[union-attr]
        for m in root.findall("material")
        if m.find("color") is not None
    }
    out = []
    for link in root.findall("link"):
        for v in link.findall("visual"):
            o = v.find("origin")
            pose = (
                rpy_matrix(*floats(o.get("rpy") if o is not None else None)),
                np.array(floats(o.get("xyz") if o is not None else None)),
            )
            g = v.find("geometry")
            assert g is not None and len(g) == 1, "one geometry per visual"
            geom = g[0]
            m = v.find("material")
            rgba = [0.7, 0.7, 0.7, 1.0]
            if m is not None:
                c = m.find("color")
                rgba = floats(c.get("rgba"), 4) if c is not None else named.get(m.get("name"), rgba)
            out.append({"link": link.get("name"), "pose": pose, "type": geom.tag, "attr": geom.attrib, "rgba": rgba})
    return out


def decoded(path: str, topic: str) -> List[Tuple[int, Any]]:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(m.log_time, msg) for _, _, m, msg in reader.iter_decoded_messages(topics=[topic])]


def link_poses(tf: Any, root: str = "base_link") -> Dict[str, Pose]:
    poses: Dict[str, Pose] = {root: (np.eye(3), np.zeros(3))}
    for t in tf.transforms:
        rp, op = poses[t.parent_frame_id]
        r = quat_matrix(t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w)
        p = np.array([t.translation.x, t.translation.y, t.translation.z])
        poses[t.child_frame_id] = (rp @ r, op + rp @ p)
    return poses


def cylinder_mesh(radius: float, length: float, n: int = 32) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n)
    z = np.array([-length / 2, length / 2])
    aa, zz = np.meshgrid(a, z)
    return np.stack([radius * np.cos(aa), radius * np.sin(aa), zz])


def sphere_mesh(radius: float, n: int = 16) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n))
    return radius * np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])


def box_faces(size: np.ndarray) -> List[np.ndarray]:
    h = size / 2
    c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    idx = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [c[list(f)] for f in idx]


def place(mesh: np.ndarray, r: np.ndarray, o: np.ndarray) -> np.ndarray:
    flat = mesh.reshape(3, -1)
    return (r @ flat + o[:, None]).reshape(mesh.shape)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("log", help="a softtouch MCAP log (softtouch run --out)")
    ap.add_argument("png", help="the PNG to write")
    args = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    log = softtouch.read_log(args.log)
    rec = log["/record"]
    urdf = str(log["/robot_description"]["data"][0])
    touch = np.flatnonzero(rec["contact_force"] > 0)
    if touch.size == 0:
        print(f"{args.log}: the run never touched the plate", file=sys.stderr)
        return 2
    t0 = rec["time"][touch[0]]
    scenes = decoded(args.log, "/scene")
    tfs = dict(decoded(args.log, "/tf"))

    def force(t_ns: int) -> float:
        """/record's contact force (N) at the time of a /scene message."""
        return float(rec["contact_force"][np.argmin(np.abs(rec["time"] - t_ns * 1e-9))])

    window = [(t, s) for t, s in scenes if t0 <= t * 1e-9 <= t0 + 0.2]
    t_ns, scene = max(window, key=lambda ts: force(ts[0]))
    poses = link_poses(tfs[t_ns])

    fig = plt.figure(figsize=(7.5, 7.0), dpi=120)
    ax = fig.add_subplot(projection="3d")
    # Drawn in order (no depth sort): the plate (translucent), the arm, the arrow on top.
    ax.computed_zorder = False
    for e in scene.entities:
        for c in e.cubes:
            r = quat_matrix(c.pose.orientation.x, c.pose.orientation.y, c.pose.orientation.z, c.pose.orientation.w)
            o = np.array([c.pose.position.x, c.pose.position.y, c.pose.position.z])
            faces = [(r @ f.T + o[:, None]).T for f in box_faces(np.array([c.size.x, c.size.y, c.size.z]))]
            ax.add_collection3d(
                Poly3DCollection(faces, facecolor=(c.color.r, c.color.g, c.color.b), alpha=0.45, edgecolor="k", linewidth=0.3)
            )
    for v in urdf_visuals(urdf):
        rl, ol = poses[v["link"]]
        rv, ov = v["pose"]
        r, o = rl @ rv, ol + rl @ ov
        a = v["attr"]
        if v["type"] == "cylinder":
            m = place(cylinder_mesh(float(a["radius"]), float(a["length"])), r, o)
            ax.plot_surface(*m, color=v["rgba"][:3], alpha=v["rgba"][3], shade=True, linewidth=0)
            for z in (-1, 1):  # end caps
                cap = m[:, 0 if z < 0 else 1, :]
                ax.add_collection3d(Poly3DCollection([cap.T], color=v["rgba"][:3], alpha=v["rgba"][3]))
        elif v["type"] == "sphere":
            m = place(sphere_mesh(float(a["radius"])), r, o)
            ax.plot_surface(*m, color=v["rgba"][:3], shade=True, linewidth=0)
        elif v["type"] == "box":
            faces = [(r @ f.T + o[:, None]).T for f in box_faces(np.array(floats(a["size"])))]
            ax.add_collection3d(Poly3DCollection(faces, color=v["rgba"][:3], alpha=v["rgba"][3]))
    for e in scene.entities:
        for a in e.arrows:
            r = quat_matrix(a.pose.orientation.x, a.pose.orientation.y, a.pose.orientation.z, a.pose.orientation.w)
            p = np.array([a.pose.position.x, a.pose.position.y, a.pose.position.z])
            d = r[:, 0] * (a.shaft_length + a.head_length)
            ax.quiver(*p, *d, color=(a.color.r, a.color.g, a.color.b), linewidth=3, arrow_length_ratio=0.3)
    # The frames' origins.
    pts = np.array([o for _, o in poses.values()])
    ax.scatter(*pts.T, color="k", s=6)
    lim = np.array([[-0.35, 0.85], [-0.6, 0.6], [0.0, 1.2]])
    ax.set_xlim(*lim[0])
    ax.set_ylim(*lim[1])
    ax.set_zlim(*lim[2])
    ax.set_box_aspect(lim[:, 1] - lim[:, 0])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=12, azim=-72)
    f = force(t_ns)
    env = log.metadata.get("scenario", {}).get("env", "?")
    method = log.metadata.get("scenario", {}).get("method", "?")
    ax.set_title(
        f"arm3 touching {env} ({method}) at t = {t_ns * 1e-9:.3f} s, contact force {f:.0f} N\n"
        f"URDF visuals posed by /tf, plate and force arrow (2 mm/N) from /scene",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(args.png)
    print(f"wrote {args.png}: t = {t_ns * 1e-9:.3f} s (first contact {t0:.3f} s), contact force {f:.1f} N")
    return 0


if __name__ == "__main__":
    sys.exit(main())
