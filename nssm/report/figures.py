"""Diagnostic figures of one pair: the pictures to look at first when a map looks wrong.

* ``cones_cut_{A,B}.png``: a front render (yaw 0, roll 0: the identity rotation) of each intake
  mesh with the three cones as coloured dots (cone k has the same colour on A and B; the centre
  cone is a star) and the two cut paths as lines, each in the colour of the cone it leads to from
  the centre. Parts hidden behind the surface are drawn faint and dashed.
* ``uv_{A,B}.png``: the cut-slim layout on the square (triangles, boundary in the cut-path
  colours, corners labelled a, b, c, b' and coloured as their cones).
* ``transfer.png``, ``transfer_{A,B}.ply``: A coloured by position (bounding box -> rgb) and B
  coloured by pulling A's colours back through the B -> A map (barycentric interpolation); a
  good map gives B the same colour layout as A.

Everything is a pure function of arrays plus :func:`run_figures`, which reads the artifacts.
Files are written atomically (temporary file + ``os.replace``). Uses matplotlib's Agg backend.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np

from nssm.geometry.triangles import barycentric_interpolate

log = logging.getLogger(__name__)

#: Colour of cone k (cone-selection order), shared by A and B.
CONE_COLOURS = ("#e6194b", "#3cb44b", "#4363d8")
CORNER_NAMES = ("a", "b", "c", "b'")
FIGURE_FILES = ("cones_cut_A.png", "cones_cut_B.png", "uv_A.png", "uv_B.png", "transfer.png",
                "transfer_A.ply", "transfer_B.ply")
#: Field of view of the figures: tighter than render-views' 7 deg, so a normalised mesh fills ~80 % of the image.
FIGURE_YFOV_DEG = 5.0
_DEPTH_TOLERANCE = 0.01  # mesh units (longest side 1): a point this far behind the visible surface is hidden


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path) -> Path:
    """Save a matplotlib figure as PNG atomically and close it."""
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        fig.savefig(tmp, format="png", dpi=fig.dpi)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return path


def _image_figure(resolution: int, width_images: int = 1):
    """A figure of exactly ``resolution * width_images`` x ``resolution`` pixels with one full-bleed
    axes per image."""
    plt = _pyplot()
    dpi = 100
    fig = plt.figure(figsize=(resolution * width_images / dpi, resolution / dpi), dpi=dpi)
    axes = []
    for i in range(width_images):
        ax = fig.add_axes((i / width_images, 0.0, 1.0 / width_images, 1.0))
        ax.set_axis_off()
        ax.set_xlim(0, resolution)
        ax.set_ylim(resolution, 0)
        axes.append(ax)
    return fig, axes


def cone_roles(corners, vertex_origin, cones) -> tuple[int, int, int]:
    """Cone indices ``(k0, k_centre, k1)`` (into ``cones (3,)``) at the corners a, b, c of a cut.

    ``corners (4,) int64`` cut vertices at a, b, c, b'; ``vertex_origin (n_cut,) int64``.
    Raises ``ValueError`` if a corner is not one of the cones.
    """
    cones = np.asarray(cones, dtype=np.int64)
    roles = []
    for corner in np.asarray(corners)[:3]:
        hit = np.flatnonzero(cones == vertex_origin[corner])
        if len(hit) != 1:
            raise ValueError(f"corner vertex {int(vertex_origin[corner])} is not one of the cones {cones.tolist()}")
        roles.append(int(hit[0]))
    return roles[0], roles[1], roles[2]


def cut_edges(boundary, corners, vertex_origin) -> tuple[np.ndarray, np.ndarray]:
    """The two cut paths as intake-vertex edges, from the cut mesh's boundary loop.

    ``boundary (b,) int64`` loop starting anywhere, counter-clockwise (b' -> c -> b -> a -> b');
    ``corners (4,)`` at a, b, c, b'. The loop side b' -> c -> b is the path centre -> cone1
    (bottom and right copies), b -> a -> b' the path centre -> cone0. Returns
    ``(edges0 (k0,2), edges1 (k1,2)) int64``, each edge once, in intake vertex ids.
    """
    loop = np.asarray(boundary, dtype=np.int64)
    start = int(np.flatnonzero(loop == corners[3])[0])
    loop = np.roll(loop, -start)  # now starts at b'
    at_b = int(np.flatnonzero(loop == corners[1])[0])
    closed = np.r_[loop, loop[:1]]
    pairs = np.stack([closed[:-1], closed[1:]], axis=1)
    origin = np.asarray(vertex_origin, dtype=np.int64)

    def unique(edges):
        edges = np.sort(origin[edges], axis=1)
        return np.unique(edges, axis=0) if len(edges) else edges.reshape(0, 2)

    return unique(pairs[at_b:]), unique(pairs[:at_b])


def position_colours(V) -> np.ndarray:
    """Vertex colours ``(n,3) float64`` in [0,1]: each coordinate normalised over the bounding box."""
    V = np.asarray(V, dtype=np.float64)
    lo, hi = V.min(axis=0), V.max(axis=0)
    return (V - lo) / np.where(hi > lo, hi - lo, 1.0)


def transfer_colours(colours_a, F_a, map_face, map_bary) -> np.ndarray:
    """Colours of B pulled back through a dense map B -> A: ``sum_i bary_i colours_a[F_a[face, i]]``.

    ``colours_a (n_a,c)``, ``F_a (m_a,3)``, ``map_face (n_b,) int64``, ``map_bary (n_b,3)``.
    """
    F_a = np.asarray(F_a, dtype=np.int64)
    map_face = np.asarray(map_face, dtype=np.int64)
    if map_face.min() < 0 or map_face.max() >= len(F_a):
        raise ValueError(f"map faces must lie in 0..{len(F_a) - 1}")
    return barycentric_interpolate(colours_a, F_a, map_face, np.asarray(map_bary, dtype=np.float64))


class _View:
    """A front render (identity rotation) of one mesh with its depth buffer, for overlays."""

    def __init__(self, V, F, resolution: int, yfov_deg: float, camera_distance: float):
        from nssm.views.render import ViewRenderer, lift_pixels

        self.V, self.F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
        self.resolution, self.yfov_deg, self.camera_distance = resolution, yfov_deg, camera_distance
        renderer = ViewRenderer(self.V, self.F, resolution, yfov_deg, camera_distance, lights="white", shadows=False)
        self.R = np.eye(3)
        self.rgb, self.face_id = renderer.render(self.R)
        rows, cols = np.nonzero(self.face_id >= 0)
        pixels = np.stack([cols + 0.5, rows + 0.5], axis=1).astype(np.float64)
        face, bary = lift_pixels(self.V, self.F, self.R, self.face_id, pixels, resolution, yfov_deg, camera_distance)
        self.pixels, self.hit_face, self.hit_bary = (rows, cols), face, bary
        points = barycentric_interpolate(self.V, self.F, face, bary)
        self.depth = np.full(self.face_id.shape, np.inf)
        self.depth[rows, cols] = self.camera_distance - points[:, 2]

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Image positions ``(k,2)`` and visibility ``(k,) bool`` of mesh points ``(k,3)``."""
        from nssm.views.render import project_points

        xy, depth = project_points(np.asarray(points, dtype=np.float64) @ self.R.T, self.resolution, self.yfov_deg,
                                   self.camera_distance)
        res = self.resolution
        inside = (xy >= 0).all(axis=1) & (xy < res).all(axis=1)
        visible = np.zeros(len(xy), dtype=bool)
        c = np.clip(np.floor(xy[:, 0]).astype(int), 0, res - 1)
        r = np.clip(np.floor(xy[:, 1]).astype(int), 0, res - 1)
        # the nearest surface over the 3x3 neighbourhood: silhouette points stay visible
        nearest = np.full(len(xy), np.inf)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                nearest = np.minimum(nearest, self.depth[np.clip(r + dr, 0, res - 1), np.clip(c + dc, 0, res - 1)])
        visible[inside] = depth[inside] <= nearest[inside] + _DEPTH_TOLERANCE
        return xy, visible

    def vertex_colour_image(self, vertex_colours, shading: float = 0.6) -> np.ndarray:
        """``(h,w,3) float`` image: vertex colours interpolated at each hit, modulated by the grey render;
        background white."""
        image = np.ones(self.face_id.shape + (3,))
        colour = barycentric_interpolate(vertex_colours, self.F, self.hit_face, self.hit_bary)
        grey = self.rgb[self.pixels].astype(np.float64).mean(axis=1, keepdims=True) / 255.0
        image[self.pixels] = np.clip(colour * ((1 - shading) + shading * grey), 0, 1)
        return image


def _background(view: _View) -> np.ndarray:
    image = np.ones(view.face_id.shape + (3,))
    fg = view.face_id >= 0
    image[fg] = 0.3 + 0.55 * view.rgb[fg].astype(np.float64) / 255.0
    return image


def plot_cones_cut(path, V, F, cones, centre: int, paths, path_cone, title: str, resolution: int = 512,
                   yfov_deg: float = FIGURE_YFOV_DEG, camera_distance: float = 15.0, samples_per_edge: int = 4) -> Path:
    """Front render with cones and cut paths (module docstring).

    ``cones (3,) int64`` intake vertices (cone-selection order, which fixes the colours); ``centre``
    indexes the centre; ``paths``: the cut paths as ``(k,2)`` intake-vertex edges; ``path_cone``:
    the cone index each path leads to (its colour). Returns the path written.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    view = _View(V, F, resolution, yfov_deg, camera_distance)
    fig, (ax,) = _image_figure(resolution)
    ax.imshow(_background(view), extent=(0, resolution, resolution, 0), interpolation="nearest")
    t = (np.arange(samples_per_edge) + 0.5) / samples_per_edge
    scale = resolution / 512
    for edges, k in zip(paths, path_cone):
        edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        if not len(edges):
            continue
        p, q = view.V[edges[:, 0]], view.V[edges[:, 1]]
        # sub-segments, each shown or hidden by the visibility of its midpoint
        knots = p[:, None] + np.r_[0.0, (t[:-1] + t[1:]) / 2, 1.0][None, :, None] * (q - p)[:, None]
        mids = p[:, None] + t[None, :, None] * (q - p)[:, None]
        xy_knots, _ = view.project(knots.reshape(-1, 3))
        _, visible = view.project(mids.reshape(-1, 3))
        xy_knots = xy_knots.reshape(len(edges), samples_per_edge + 1, 2)
        segments = np.stack([xy_knots[:, :-1], xy_knots[:, 1:]], axis=2).reshape(-1, 2, 2)
        ax.add_collection(LineCollection(segments[~visible], colors=CONE_COLOURS[k], linewidths=1.6 * scale,
                                         alpha=0.6, linestyles=(0, (2, 2))))
        ax.add_collection(LineCollection(segments[visible], colors=CONE_COLOURS[k], linewidths=2.5 * scale))
    xy, visible = view.project(view.V[np.asarray(cones, dtype=np.int64)])
    for k, ((x, y), vis) in enumerate(zip(xy, visible)):
        marker, size = ("*", 22) if k == centre else ("o", 13)
        ax.plot(x, y, marker=marker, markersize=size * scale, color=CONE_COLOURS[k], markeredgecolor="black",
                markeredgewidth=1.2 * scale, alpha=1.0 if vis else 0.45, linestyle="none", zorder=5)
    handles = [Line2D([], [], marker="*" if k == centre else "o", color=CONE_COLOURS[k], markeredgecolor="black",
                      linestyle="none", markersize=10 * scale,
                      label=f"cone {k}{' (centre)' if k == centre else ''}{'' if visible[k] else ', hidden'}")
               for k in range(len(cones))]
    handles.append(Line2D([], [], color="grey", linewidth=2.5 * scale, label="cut: centre to cone (solid)"))
    handles.append(Line2D([], [], color="grey", linewidth=1.2 * scale, alpha=0.6, linestyle=(0, (2, 2)),
                          label="hidden part"))
    ax.legend(handles=handles, loc="lower left", fontsize=8 * scale, framealpha=0.8)
    ax.text(0.02 * resolution, 0.04 * resolution, title, fontsize=10 * scale, va="top")
    return _save(fig, path)


def plot_uv(path, uv, faces, boundary, corners, corner_cone, title: str, resolution: int = 512) -> Path:
    """The layout on [-1,1]^2: triangles, boundary (b' -> c -> b in cone1's colour, b -> a -> b' in
    cone0's), corners labelled and coloured by ``corner_cone (4,)`` (cone index at a, b, c, b')."""
    plt = _pyplot()
    uv = np.asarray(uv, dtype=np.float64)
    dpi = 100
    fig = plt.figure(figsize=(resolution / dpi, resolution / dpi), dpi=dpi)
    ax = fig.add_axes((0.06, 0.06, 0.88, 0.88))
    scale = resolution / 512
    ax.triplot(uv[:, 0], uv[:, 1], np.asarray(faces, dtype=np.int64), color="0.55", linewidth=0.25 * scale)
    loop = np.asarray(boundary, dtype=np.int64)
    loop = np.roll(loop, -int(np.flatnonzero(loop == corners[3])[0]))
    at_b = int(np.flatnonzero(loop == corners[1])[0])
    closed = np.r_[loop, loop[:1]]
    ax.plot(*uv[closed[:at_b + 1]].T, color=CONE_COLOURS[corner_cone[2]], linewidth=2.0 * scale)
    ax.plot(*uv[closed[at_b:]].T, color=CONE_COLOURS[corner_cone[0]], linewidth=2.0 * scale)
    offsets = ((-0.07, 0.07), (0.07, 0.07), (0.07, -0.07), (-0.07, -0.07))
    for name, corner, k, (dx, dy) in zip(CORNER_NAMES, corners, corner_cone, offsets):
        x, y = uv[corner]
        centre = name in ("b", "b'")
        ax.plot(x, y, marker="*" if centre else "o", markersize=(18 if centre else 11) * scale,
                color=CONE_COLOURS[k], markeredgecolor="black", linestyle="none", zorder=5)
        ax.text(x + dx, y + dy, f"{name} (cone {k})", ha="center", va="center", fontsize=9 * scale,
                fontweight="bold", zorder=6)
    ax.set_xlim(-1.2, 1.2)
    ax.set_ylim(-1.2, 1.2)
    ax.set_aspect("equal")
    ax.set_xticks([-1, 0, 1])
    ax.set_yticks([-1, 0, 1])
    ax.tick_params(labelsize=7 * scale)
    ax.set_title(title, fontsize=9 * scale)
    return _save(fig, path)


def plot_transfer(path, V_a, F_a, colours_a, V_b, F_b, colours_b, titles, resolution: int = 512,
                  yfov_deg: float = FIGURE_YFOV_DEG, camera_distance: float = 15.0) -> Path:
    """Front renders of A and B side by side, each pixel the interpolated vertex colour x grey shading."""
    fig, axes = _image_figure(resolution, 2)
    scale = resolution / 512
    for ax, V, F, colours, title in zip(axes, (V_a, V_b), (F_a, F_b), (colours_a, colours_b), titles):
        view = _View(V, F, resolution, yfov_deg, camera_distance)
        ax.imshow(view.vertex_colour_image(colours), extent=(0, resolution, resolution, 0), interpolation="nearest")
        ax.text(0.02 * resolution, 0.04 * resolution, title, fontsize=10 * scale, va="top")
    return _save(fig, path)


def pair_figures(out_dir, intake_a: dict, intake_b: dict, cones: dict, cut_a: dict, cut_b: dict, dense_map: dict,
                 resolution: int = 512, yfov_deg: float = FIGURE_YFOV_DEG, camera_distance: float = 15.0,
                 names: tuple[str, str] = ("A", "B")) -> list[Path]:
    """Write every file of :data:`FIGURE_FILES` into ``out_dir`` from plain arrays.

    ``intake_*``: ``vertices``, ``faces``; ``cones``: ``vertices_a``, ``vertices_b`` (3,), ``centre``
    (int); ``cut_*``: ``uv``, ``faces``, ``vertex_origin``, ``boundary``, ``corners``;
    ``dense_map``: ``map_ba_face`` (n_b,), ``map_ba_bary`` (n_b,3). Returns the paths written.
    """
    from nssm.data.meshio import write_ply

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    centre = int(cones["centre"])
    written = []
    render = dict(resolution=resolution, yfov_deg=yfov_deg, camera_distance=camera_distance)
    for side, name, intake, cut, key in (("A", names[0], intake_a, cut_a, "vertices_a"),
                                         ("B", names[1], intake_b, cut_b, "vertices_b")):
        cone_vertices = np.asarray(cones[key], dtype=np.int64)
        k0, kb, k1 = cone_roles(cut["corners"], cut["vertex_origin"], cone_vertices)
        if kb != centre:
            log.warning("side %s: the cut's centre corner is cone %d, cone-selection says %d", side, kb, centre)
        edges0, edges1 = cut_edges(cut["boundary"], cut["corners"], cut["vertex_origin"])
        written.append(plot_cones_cut(out_dir / f"cones_cut_{side}.png", intake["vertices"], intake["faces"],
                                      cone_vertices, centre, (edges0, edges1), (k0, k1),
                                      f"{side}: {name} - cones and cut (front view)", **render))
        written.append(plot_uv(out_dir / f"uv_{side}.png", cut["uv"], cut["faces"], cut["boundary"], cut["corners"],
                               (k0, kb, k1, kb), f"{side}: {name} - cut-slim layout", resolution=resolution))
    colours_a = position_colours(intake_a["vertices"])
    colours_b = transfer_colours(colours_a, intake_a["faces"], dense_map["map_ba_face"], dense_map["map_ba_bary"])
    write_ply(out_dir / "transfer_A.ply", intake_a["vertices"], intake_a["faces"], colours_a)
    write_ply(out_dir / "transfer_B.ply", intake_b["vertices"], intake_b["faces"], colours_b)
    written.append(plot_transfer(out_dir / "transfer.png", intake_a["vertices"], intake_a["faces"], colours_a,
                                 intake_b["vertices"], intake_b["faces"], colours_b,
                                 (f"A: {names[0]} - colour = position", f"B: {names[1]} - colour pulled back via B->A"),
                                 **render))
    written += [out_dir / "transfer_A.ply", out_dir / "transfer_B.ply"]
    return written


