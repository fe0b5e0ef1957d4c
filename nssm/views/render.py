"""Views of one shape: the yaw x roll grid, the camera model, face-id buffers, shading and lifting.

The mesh rotates, the camera and the lights stay fixed. The camera is a pinhole at
``(0, 0, camera_distance)`` looking at the origin down -Z, +Y up, square images of
``resolution`` pixels with vertical field of view ``yfov_deg``. Image coordinates are continuous
``(x, y)``: x to the right (column), y downwards (row); pixel ``(row r, column c)`` covers
``[c, c+1) x [r, r+1)`` and its centre is ``(c + 0.5, r + 0.5)``. World = camera frame.

Face ids come from exact ray casting (embree, one BVH per mesh, rays rotated into the mesh frame)
through every pixel centre. On a 5k-vertex FAUST mesh at 448 px, against an exact float64 ray caster
(:func:`reference_face_ids`), embree agreed on >= 99.986 % of the foreground pixels of every view
checked, an OpenGL flat-colour id pass (pyrender/OSMesa, multisampling off) on only 99.78-99.9 %:
its rasteriser snaps vertices to a sub-pixel grid (``bench/bench_render.py`` measures both).
Colour is computed from the same hits, so image and face-id buffer agree pixel for pixel:
Lambertian grey (albedo 0.5) with smooth (area-weighted, interpolated) vertex normals, five point
lights with inverse-square fall-off and (by default) hard shadows from embree occlusion rays, as
Mitsuba's direct integrator (the paper's renderer) gives them; no ambient term, black background,
gamma 1/2.2, each image rescaled to max 1 and stored as uint8. No OpenGL context is needed.
"""

from __future__ import annotations

import logging
import sys

import numpy as np

from nssm.progress import tick as progress_tick
from nssm.errors import ConfigError, InputMeshError
from nssm.geometry.rotations import rot_x, rot_y, rot_z
from nssm.geometry.triangles import barycentric_interpolate, clip_barycentrics, face_normals, unit_rows, vertex_normals

log = logging.getLogger(__name__)

#: Point-light positions in the world (camera) frame, as upstream.
LIGHT_POSITIONS = np.array([[-0.5, 3.0, 0.5], [0.5, -1.0, 0.5], [1.0, 1.0, 1.0], [-1.0, 1.0, 1.0], [0.0, 1.5, 0.0]])
#: Light colours per ``lights`` setting: the paper's white, yellow, red, blue, green, or all white.
LIGHT_COLOURS = {
    "coloured": np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]),
    "white": np.ones((5, 3)),
}
ALBEDO = 0.5
GAMMA = 1.0 / 2.2
_SHADOW_OFFSET = 1e-5  # shadow-ray origin offset along the face normal (mesh units; a pixel is ~4e-3)


def view_rotations(n_yaw: int, n_roll: int, elevations_deg=()) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The mesh rotation of every view.

    Grid view ``i * n_roll + j`` (yaw index ``i < n_yaw``, roll index ``j < n_roll``) has
    ``R = Rz(roll_j) @ Ry(yaw_i)`` with ``yaw_i = 360 i / n_yaw`` degrees about +Y and
    ``roll_j = -90 + 180 j / n_roll`` degrees about the camera axis (+Z), right-handed. Roll is
    applied after yaw, so ``R(i, j) @ Ry(360 k / n_yaw) = R(i + k mod n_yaw, j)``: a mesh rotated by
    k yaw steps is seen in view (i, j) as the original is in view (i + k, j).
    After the grid, for each elevation ``e`` in ``elevations_deg`` and each yaw i:
    ``R = Rx(e) @ Ry(yaw_i)`` (positive e tilts the top towards the camera: seen from above),
    with roll index -1.

    Returns ``R (v,3,3) float64``, ``yaw_index (v,) int64``, ``roll_index (v,) int64`` and
    ``elevation_deg (v,) float64`` (0 for grid views), ``v = n_yaw * (n_roll + len(elevations_deg))``.
    """
    if n_yaw < 1 or n_roll < 1:
        raise ValueError(f"n_yaw and n_roll must be >= 1, got {n_yaw}, {n_roll}")
    rotations, yaw_index, roll_index, elevation = [], [], [], []
    for i in range(n_yaw):
        for j in range(n_roll):
            rotations.append(rot_z(-90.0 + 180.0 * j / n_roll) @ rot_y(360.0 * i / n_yaw))
            yaw_index.append(i), roll_index.append(j), elevation.append(0.0)
    for e in elevations_deg:
        for i in range(n_yaw):
            rotations.append(rot_x(float(e)) @ rot_y(360.0 * i / n_yaw))
            yaw_index.append(i), roll_index.append(-1), elevation.append(float(e))
    return (np.array(rotations, dtype=np.float64), np.array(yaw_index, dtype=np.int64),
            np.array(roll_index, dtype=np.int64), np.array(elevation, dtype=np.float64))


def focal_length_px(resolution: int, yfov_deg: float) -> float:
    """Focal length in pixels: ``resolution / 2 / tan(yfov / 2)``."""
    return 0.5 * resolution / np.tan(0.5 * np.radians(yfov_deg))


def pixel_rays(resolution: int, yfov_deg: float, camera_distance: float, pixels) -> tuple[np.ndarray, np.ndarray]:
    """World-frame rays through image positions ``pixels (k,2) float`` = ``(x, y)`` (module conventions;
    pass ``(c + 0.5, r + 0.5)`` for the centre of pixel row r, column c).

    Returns ``origins (k,3) float64`` (all the camera centre) and unit ``directions (k,3) float64``.
    """
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    f = focal_length_px(resolution, yfov_deg)
    half = 0.5 * resolution
    directions = np.stack([(pixels[:, 0] - half) / f, (half - pixels[:, 1]) / f, -np.ones(len(pixels))], axis=1)
    directions = unit_rows(directions, 0.0)  # never zero (z = -1): plain division
    origins = np.broadcast_to(np.array([0.0, 0.0, camera_distance]), directions.shape).copy()
    return origins, directions


def project_points(points, resolution: int, yfov_deg: float, camera_distance: float) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`pixel_rays`: world points ``(k,3)`` -> image positions ``(k,2) float64``
    (module conventions) and depth along the view axis ``(k,) float64``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    f = focal_length_px(resolution, yfov_deg)
    depth = camera_distance - points[:, 2]
    half = 0.5 * resolution
    return np.stack([half + f * points[:, 0] / depth, half - f * points[:, 1] / depth], axis=1), depth


def intersect_faces(V, F, faces, origins, directions) -> tuple[np.ndarray, np.ndarray]:
    """Intersect ray k with the plane of triangle ``faces[k]`` (Moller-Trumbore, float64, no culling).

    ``V (n,3)``, ``F (m,3)``, ``faces (k,) int``, ``origins, directions (k,3)``. Returns barycentrics
    ``(k,3) float64`` (``point = sum_i bary_i V[F[face, i]]``; may be outside [0,1] when the ray misses
    the triangle) and ray parameters ``t (k,) float64``. A ray parallel to its face gets NaN.
    """
    V = np.asarray(V, dtype=np.float64)
    tri = V[np.asarray(F)[np.asarray(faces, dtype=np.int64)]]  # (k,3,3)
    a = tri[:, 0]
    e1, e2 = tri[:, 1] - a, tri[:, 2] - a
    p = np.cross(directions, e2)
    det = np.einsum("ij,ij->i", e1, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(np.abs(det) > 1e-300, 1.0 / det, np.nan)
        s = origins - a
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = np.einsum("ij,ij->i", directions, q) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
    return np.stack([1.0 - u - v, u, v], axis=1), t


def _clip_bary(bary: np.ndarray) -> np.ndarray:
    """Project barycentrics onto the triangle by clipping negatives and renormalising; NaN -> centroid."""
    return clip_barycentrics(np.where(np.isfinite(bary).all(axis=1, keepdims=True), bary, 1.0 / 3.0))


def _pixel_index(pixels, resolution: int) -> tuple[np.ndarray, np.ndarray]:
    pixels = np.asarray(pixels, dtype=np.float64)
    if pixels.ndim != 2 or pixels.shape[1] != 2:
        raise ValueError(f"pixels must have shape (k,2) (x, y), got {pixels.shape}")
    if not np.isfinite(pixels).all() or (pixels < 0).any() or (pixels >= resolution).any():
        raise ValueError(f"pixels must be finite positions inside the {resolution}x{resolution} image")
    return np.floor(pixels[:, 1]).astype(np.int64), np.floor(pixels[:, 0]).astype(np.int64)


def lift_pixels(V, F, R, face_id_buffer, pixels, resolution: int, yfov_deg: float,
                camera_distance: float) -> tuple[np.ndarray, np.ndarray]:
    """Surface points seen at image positions of one view, without ray casting.

    ``V (n,3)``, ``F (m,3)``: the unrotated mesh; ``R (3,3)``: the view's rotation;
    ``face_id_buffer (h,w) int``: its face-id buffer; ``pixels (k,2) float``: positions (module
    conventions; the centre of pixel row r, column c is ``(c + 0.5, r + 0.5)``). The face is read
    from the pixel that contains the position, then the position's ray is intersected with that face
    of the rotated mesh; barycentrics are clipped onto the triangle (they differ from the exact hit
    only for positions away from pixel centres or within rounding of an edge).

    Returns ``face (k,) int64`` (-1 on background) and ``bary (k,3) float64`` (NaN on background);
    the point is ``sum_i bary_i V[F[face, i]]`` in the mesh's own frame.
    """
    rows, cols = _pixel_index(pixels, resolution)
    buffer = np.asarray(face_id_buffer)
    if buffer.shape != (resolution, resolution):
        raise ValueError(f"face_id_buffer has shape {buffer.shape}, expected ({resolution}, {resolution})")
    face = buffer[rows, cols].astype(np.int64)
    bary = np.full((len(face), 3), np.nan)
    hit = face >= 0
    if hit.any():
        origins, directions = pixel_rays(resolution, yfov_deg, camera_distance, np.asarray(pixels, float)[hit])
        R = np.asarray(R, dtype=np.float64)
        raw, _ = intersect_faces(V, F, face[hit], origins @ R, directions @ R)  # rays into the mesh frame
        bary[hit] = _clip_bary(raw)
    return face, bary


def reference_face_ids(V, F, R, resolution: int, yfov_deg: float, camera_distance: float) -> np.ndarray:
    """Exact float64 ray casting through every pixel centre (for validation; slower than :class:`ViewRenderer`).

    Every (face, pixel) pair whose pixel centre lies in the face's projected bounding box is tested;
    the nearest hit (bary >= 0, t > 0; ties to the lower face id) wins. Returns ``(h,w) int32``, -1 = background.
    """
    V = np.asarray(V, dtype=np.float64) @ np.asarray(R, dtype=np.float64).T
    F = np.asarray(F, dtype=np.int64)
    px, _ = project_points(V, resolution, yfov_deg, camera_distance)
    tri = px[F]  # (m,3,2)
    c0 = np.clip(np.ceil(tri[..., 0].min(1) - 0.5), 0, resolution).astype(np.int64)
    c1 = np.clip(np.floor(tri[..., 0].max(1) - 0.5), -1, resolution - 1).astype(np.int64)
    r0 = np.clip(np.ceil(tri[..., 1].min(1) - 0.5), 0, resolution).astype(np.int64)
    r1 = np.clip(np.floor(tri[..., 1].max(1) - 0.5), -1, resolution - 1).astype(np.int64)
    nc, nr = np.maximum(c1 - c0 + 1, 0), np.maximum(r1 - r0 + 1, 0)
    count = nc * nr
    best_t = np.full(resolution * resolution, np.inf)
    best_f = np.full(resolution * resolution, -1, dtype=np.int64)
    cum = np.cumsum(count)
    start = 0
    while start < len(F):  # chunks of about two million (face, pixel) pairs
        before = cum[start - 1] if start else 0
        stop = max(start + 1, int(np.searchsorted(cum, before + 2_000_000, side="right")))
        n = count[start:stop]
        faces = np.repeat(np.arange(start, stop), n)
        start = stop
        if not len(faces):
            continue
        offset = np.arange(len(faces)) - np.repeat(np.cumsum(n) - n, n)
        rows = r0[faces] + offset // nc[faces]
        cols = c0[faces] + offset % nc[faces]
        origins, directions = pixel_rays(resolution, yfov_deg, camera_distance, np.stack([cols + 0.5, rows + 0.5], 1))
        bary, t = intersect_faces(V, F, faces, origins, directions)
        ok = (bary >= 0).all(axis=1) & (t > 0)
        pix, t, faces = rows[ok] * resolution + cols[ok], t[ok], faces[ok]
        order = np.lexsort((faces, t, pix))
        pix, t, faces = pix[order], t[order], faces[order]
        first = np.r_[True, pix[1:] != pix[:-1]]
        pix, t, faces = pix[first], t[first], faces[first]
        better = (t < best_t[pix]) | ((t == best_t[pix]) & (faces < best_f[pix]))
        best_t[pix[better]], best_f[pix[better]] = t[better], faces[better]
    return best_f.reshape(resolution, resolution).astype(np.int32)


class ViewRenderer:
    """Renders one mesh from the fixed camera under any rotation: built once (BVH, normals), queried per view.

    ``V (n,3) float``, ``F (m,3) int``: the mesh (normalised: longest bounding-box side 1, centred);
    ``lights``: ``"coloured"`` or ``"white"``; ``shadows``: cast shadow rays to the lights.
    Raises :class:`ConfigError` when the camera is inside the mesh's bounding sphere.
    """

    def __init__(self, V, F, resolution: int, yfov_deg: float, camera_distance: float, lights: str = "coloured",
                 shadows: bool = True):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.V = np.ascontiguousarray(V, dtype=np.float64)
        self.F = np.ascontiguousarray(F, dtype=np.int64)
        if self.V.ndim != 2 or self.V.shape[1] != 3 or self.F.ndim != 2 or self.F.shape[1] != 3 or not len(self.F):
            raise ValueError(f"expected V (n,3) and F (m,3) with m > 0, got {self.V.shape}, {self.F.shape}")
        if not np.isfinite(self.V).all() or self.F.min() < 0 or self.F.max() >= len(self.V):
            raise ValueError("V must be finite and F must index into V")
        if lights not in LIGHT_COLOURS:
            raise ConfigError(f"config key 'render_views.lights': {lights!r} is not one of {sorted(LIGHT_COLOURS)}")
        self.resolution, self.yfov_deg, self.camera_distance = int(resolution), float(yfov_deg), float(camera_distance)
        self.radius = float(np.linalg.norm(self.V, axis=1).max())
        if self.camera_distance <= 1.001 * self.radius:
            raise ConfigError(
                f"config key 'render_views.camera_distance': {camera_distance} puts the camera inside the mesh's "
                f"bounding sphere (radius {self.radius:.3g}); use a larger distance or a normalised mesh"
            )
        self.light_colours = LIGHT_COLOURS[lights]
        self.normals = vertex_normals(self.V, self.F)
        self._face_normals = face_normals(self.V, self.F, unit=True)  # zero for degenerate faces
        self.shadows = bool(shadows)
        self._scene = rtcore_scene.EmbreeScene()
        TriangleMesh(scene=self._scene, vertices=self.V.astype(np.float32), indices=self.F.astype(np.int32))
        centres = np.arange(self.resolution) + 0.5
        xs, ys = np.meshgrid(centres, centres)
        _, self._directions = pixel_rays(self.resolution, self.yfov_deg, self.camera_distance,
                                         np.stack([xs.ravel(), ys.ravel()], 1))
        self._camera = np.array([0.0, 0.0, self.camera_distance])
        # Rays start just outside the bounding sphere: float32 origins near the mesh keep embree precise.
        self._t_near = max(0.0, self.camera_distance - 1.001 * self.radius)

    def face_ids(self, R) -> np.ndarray:
        """Face-id buffer ``(h,w) int32`` (-1 = background) of the mesh rotated by ``R (3,3)``."""
        R = np.asarray(R, dtype=np.float64)
        res = self.resolution
        buffer = np.full((res, res), -1, dtype=np.int32)
        px, _ = project_points(self.V @ R.T, res, self.yfov_deg, self.camera_distance)
        # Only pixels whose centre lies in the projected bounding box can be hit (one pixel of slack).
        c0, r0 = np.maximum(np.floor(px.min(0) - 0.5).astype(int) - 1, 0)
        c1, r1 = np.minimum(np.ceil(px.max(0) - 0.5).astype(int) + 1, res - 1)
        if c1 < c0 or r1 < r0:
            return buffer
        directions = self._directions.reshape(res, res, 3)[r0:r1 + 1, c0:c1 + 1].reshape(-1, 3)
        origins = self._camera + self._t_near * directions
        hit = self._scene.run(np.ascontiguousarray(origins @ R, dtype=np.float32),
                              np.ascontiguousarray(directions @ R, dtype=np.float32))
        buffer[r0:r1 + 1, c0:c1 + 1] = np.asarray(hit, dtype=np.int32).reshape(r1 - r0 + 1, c1 - c0 + 1)
        return buffer

    def shade(self, R, face_id) -> np.ndarray:
        """Image ``(h,w,3) uint8`` of the mesh rotated by ``R`` given its face-id buffer (module docstring)."""
        R = np.asarray(R, dtype=np.float64)
        flat = np.asarray(face_id).ravel()
        fg = np.flatnonzero(flat >= 0)
        image = np.zeros((len(flat), 3), dtype=np.uint8)
        if not len(fg):
            return image.reshape(self.resolution, self.resolution, 3)
        faces = flat[fg].astype(np.int64)
        directions = self._directions[fg]
        camera = self._camera @ R  # everything below is in the mesh frame, where shading is the same
        bary, _ = intersect_faces(self.V, self.F, faces, np.broadcast_to(camera, directions.shape), directions @ R)
        bary = _clip_bary(bary)
        points = barycentric_interpolate(self.V, self.F, faces, bary)
        normals = unit_rows(barycentric_interpolate(self.normals, self.F, faces, bary), 1e-300)
        if self.shadows:
            # shadow rays leave from just off the visible side of the hit face
            geometric = self._face_normals[faces]
            side = np.sign(np.einsum("ij,ij->i", geometric, camera - points))[:, None]
            lifted = points + _SHADOW_OFFSET * side * geometric
        radiance = np.zeros((len(fg), 3))
        for position, colour in zip(LIGHT_POSITIONS @ R, self.light_colours):
            to_light = position - points
            dist2 = np.einsum("ij,ij->i", to_light, to_light)
            cosine = np.maximum(np.einsum("ij,ij->i", normals, to_light), 0.0) / np.sqrt(dist2)
            if self.shadows:
                lit = np.flatnonzero(cosine > 0)
                ray = position - lifted[lit]
                length = np.linalg.norm(ray, axis=1)
                blocked = self._scene.run(np.ascontiguousarray(lifted[lit], dtype=np.float32),
                                          np.ascontiguousarray(ray / length[:, None], dtype=np.float32),
                                          dists=np.ascontiguousarray(length, dtype=np.float32), query="OCCLUDED")
                cosine[lit[np.asarray(blocked) >= 0]] = 0.0
            radiance += (cosine / dist2)[:, None] * colour
        value = (ALBEDO / np.pi * radiance) ** GAMMA
        peak = value.max()
        if peak > 0:
            image[fg] = np.round(255.0 / peak * value).astype(np.uint8)
        return image.reshape(self.resolution, self.resolution, 3)

    def render(self, R) -> tuple[np.ndarray, np.ndarray]:
        """``rgb (h,w,3) uint8`` and ``face_id (h,w) int32`` of the mesh rotated by ``R (3,3)``."""
        face_id = self.face_ids(R)
        return self.shade(R, face_id), face_id


def render_views(V, F, params: dict, progress: bool = True, source: str = "mesh") -> dict:
    """Render every view of :func:`view_rotations` for one normalised mesh.

    ``V (n,3) float64``, ``F (m,3) int64``; ``params``: the ``render_views`` config section (missing
    keys take their defaults); ``source`` names the shape in messages. Returns a dict with
    ``rgb (v,h,w,3) uint8``, ``face_id (v,h,w) int32``, ``rotation (v,3,3) float64``,
    ``yaw_index (v,) int64``, ``roll_index (v,) int64``, ``elevation_deg (v,) float64`` and
    ``n_clipped_views`` (int: views with foreground on the image border).
    Raises :class:`InputMeshError` when a view shows no part of the mesh.
    """
    from tqdm import tqdm

    from nssm.config import section_defaults, validate_section

    p = {**section_defaults("render_views"), **params}
    validate_section("render_views", p, "render_views")  # ConfigError naming the key
    R, yaw_index, roll_index, elevation = view_rotations(p["n_yaw"], p["n_roll"], p["elevations_deg"])
    renderer = ViewRenderer(V, F, p["resolution"], p["yfov_deg"], p["camera_distance"], p["lights"],
                              p["shadows"])
    res, n_views = renderer.resolution, len(R)
    rgb = np.zeros((n_views, res, res, 3), dtype=np.uint8)
    face_id = np.empty((n_views, res, res), dtype=np.int32)
    clipped = []
    bar = tqdm(range(n_views), desc="render-views", unit="view", file=sys.stderr, disable=not progress,
               mininterval=0.1 if sys.stderr.isatty() else 5.0)  # a log file gets a line every 5 s
    for k in bar:
        ids = renderer.face_ids(R[k])
        if not (ids >= 0).any():
            what = f"yaw index {yaw_index[k]}, " + (f"roll index {roll_index[k]}" if roll_index[k] >= 0
                                                    else f"elevation {elevation[k]:g} deg")
            pixel = 2 * renderer.camera_distance * np.tan(np.radians(renderer.yfov_deg) / 2) / res
            raise InputMeshError(
                source,
                f"view {k} ({what}) shows no part of the mesh: no pixel ray hits it (bounding radius "
                f"{renderer.radius:.3g}, pixel size {pixel:.3g} at the origin)",
                "the mesh is degenerate (flat or thinner than a pixel) or not centred; render-views needs the "
                "closed, normalised mesh written by intake",
            )
        border = np.r_[ids[0], ids[-1], ids[:, 0], ids[:, -1]]
        if (border >= 0).any():
            clipped.append(k)
        face_id[k] = ids
        rgb[k] = renderer.shade(R[k], ids)
        progress_tick("render-views", k + 1, n_views, "views")
    if clipped:
        log.warning(
            "%s: %d of %d views touch the image border (first: view %d), so part of the shape is cut off; "
            "increase render_views.yfov_deg (the shape's bounding radius is %.3g)",
            source, len(clipped), n_views, clipped[0], renderer.radius,
        )
    return {"rgb": rgb, "face_id": face_id, "rotation": R, "yaw_index": yaw_index, "roll_index": roll_index,
            "elevation_deg": elevation, "n_clipped_views": len(clipped)}


