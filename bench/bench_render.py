#!/usr/bin/env python
"""Benchmark of render-views: the default 200 views (20 yaws x 10 rolls) at 448 px of a 5k-vertex FAUST mesh.

Prints a table: seconds in total and per view for face ids (embree ray casting) and shading, the artifact
write and its size, peak RSS; then the agreement of the face-id buffers with the exact float64 ray caster
on every 10th view, for embree and (``--gl``, default on) for an OpenGL flat-colour id pass through pyrender
with OSMesa and multisampling disabled, the alternative this project measured and rejected. pyrender is not
part of nssm's install; the GL pass needs

    apt-get install -y libosmesa6
    .venv/bin/python -m pip install pyrender==0.1.45 && .venv/bin/python -m pip install PyOpenGL==3.1.10

(pyrender pins PyOpenGL 3.1.0, which breaks OSMesa; pip's warning about the pin is expected), and is skipped,
saying so, without them.

    python bench/bench_render.py [--mesh PATH] [--resolution 448] [--no-gl]
"""

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path


import numpy as np

from nssm.views import render
from nssm.artifact import write_artifact
from nssm.config import section_defaults
from nssm.data.meshio import read_mesh

DEFAULT_MESH = Path(__file__).resolve().parents[2] / "shared" / "data" / "faust_r" / "vtx_5k" / "tr_reg_000.off"


def normalised(V):
    lo, hi = V.min(0), V.max(0)
    return (V - 0.5 * (lo + hi)) / (hi - lo).max()


def agreement(a, b):
    union = (a >= 0) | (b >= 0)
    return float((a == b)[union].mean())


def gl_face_ids(V, F, rotations, res, yfov_deg, distance):
    """Face ids from a pyrender flat-colour pass (id + 1 in RGB), multisampling disabled; None if no GL."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    np.infty = np.inf  # pyrender 0.1.45 still uses the alias numpy 2 removed
    try:
        import pyrender
        import pyrender.renderer as pyrender_renderer
        from OpenGL import GL

        renderer = pyrender.OffscreenRenderer(res, res)
    except Exception as exc:  # noqa: BLE001 - a benchmark reports and goes on
        print(f"GL id pass skipped: {type(exc).__name__}: {exc} "
              "(not part of nssm's install: see this script's docstring)")
        return None, None
    ids = np.arange(1, len(F) + 1)
    colour = np.stack([ids & 255, (ids >> 8) & 255, (ids >> 16) & 255, np.full_like(ids, 255)], -1) / 255.0
    primitive = pyrender.Primitive(positions=V[F].reshape(-1, 3).astype(np.float32),
                                   color_0=np.repeat(colour, 3, axis=0).astype(np.float32), mode=4)
    scene = pyrender.Scene(bg_color=(0.0, 0.0, 0.0, 0.0), ambient_light=(0.0, 0.0, 0.0))
    node = scene.add(pyrender.Mesh([primitive]))
    camera_pose = np.eye(4)
    camera_pose[2, 3] = distance
    scene.add(pyrender.PerspectiveCamera(yfov=np.radians(yfov_deg), znear=distance - 1, zfar=distance + 1,
                                         aspectRatio=1.0), pose=camera_pose)
    enable = pyrender_renderer.glEnable
    pyrender_renderer.glEnable = lambda cap: None if cap == GL.GL_MULTISAMPLE else enable(cap)
    out, started = [], time.perf_counter()
    try:
        for R in rotations:
            pose = np.eye(4)
            pose[:3, :3] = R
            scene.set_pose(node, pose)
            rgb, _ = renderer.render(scene, flags=pyrender.RenderFlags.FLAT)
            c = rgb.astype(np.int64)
            out.append((c[..., 0] + (c[..., 1] << 8) + (c[..., 2] << 16) - 1).astype(np.int32))
    finally:
        pyrender_renderer.glEnable = enable
        renderer.delete()
    return out, (time.perf_counter() - started) / len(rotations)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mesh", type=Path, default=DEFAULT_MESH)
    parser.add_argument("--resolution", type=int, default=448)
    parser.add_argument("--gl", action=argparse.BooleanOptionalAction, default=True)
    args = parser.parse_args()

    V, F = read_mesh(args.mesh)
    V = normalised(V)
    params = {**section_defaults("render_views"), "resolution": args.resolution}
    rows = []

    started = time.perf_counter()
    renderer = render.ViewRenderer(V, F, params["resolution"], params["yfov_deg"], params["camera_distance"],
                                   params["lights"], params["shadows"])
    rows.append(("set-up (BVH, normals, rays)", time.perf_counter() - started, None))
    R = render.view_rotations(params["n_yaw"], params["n_roll"], params["elevations_deg"])[0]
    n = len(R)
    t_ids = t_shade = 0.0
    for k in range(n):
        t0 = time.perf_counter()
        ids = renderer.face_ids(R[k])
        t1 = time.perf_counter()
        renderer.shade(R[k], ids)
        t_ids, t_shade = t_ids + t1 - t0, t_shade + time.perf_counter() - t1
    rows += [("face ids (embree)", t_ids, t_ids / n), ("shading (+ shadow rays)", t_shade, t_shade / n)]

    started = time.perf_counter()
    views = render.render_views(V, F, params, progress=False, source=str(args.mesh))
    t_render = time.perf_counter() - started
    rows.append(("render_views() total", t_render, t_render / n))
    views.pop("n_clipped_views")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "render-views.h5"
        started = time.perf_counter()
        write_artifact(path, "render-views", views, params=params)
        t_write = time.perf_counter() - started
        size_mb = path.stat().st_size / 2**20
        import h5py

        with h5py.File(path, "r") as h5:
            started = time.perf_counter()
            h5["rgb"][n // 2], h5["face_id"][n // 2]
            t_one = time.perf_counter() - started
            chunks = {name: h5[name].chunks for name in ("rgb", "face_id")}
    rows += [("write artifact (gzip)", t_write, None), ("read one view back", t_one, None)]

    foreground = np.mean([(f >= 0).mean() for f in views["face_id"]])
    print(f"mesh {args.mesh} ({len(V)} vertices, {len(F)} faces), {n} views at {params['resolution']} px, "
          f"fov {params['yfov_deg']} deg, foreground {foreground:.1%} of the pixels")
    print(f"{'step':32s} {'seconds':>9s} {'ms / view':>10s}")
    for name, total, per in rows:
        print(f"{name:32s} {total:9.2f} {'' if per is None else f'{1000 * per:10.1f}'}")
    print(f"{'artifact size (MB)':32s} {size_mb:9.1f}   raw {sum(v.nbytes for v in views.values()) / 2**20:.0f} MB, "
          f"chunks {chunks}")
    print(f"{'peak RSS (MB)':32s} {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:9.0f}")

    check = list(range(0, n, 10))
    started = time.perf_counter()
    exact = [render.reference_face_ids(V, F, R[k], params["resolution"], params["yfov_deg"], params["camera_distance"])
             for k in check]
    t_exact = (time.perf_counter() - started) / len(check)
    embree = [agreement(views["face_id"][k], e) for k, e in zip(check, exact)]
    print(f"\nface-id agreement with exact float64 ray casting ({len(check)} views, over foreground pixels):")
    print(f"  embree ray casting    min {min(embree):.5f}  mean {np.mean(embree):.5f}  {1000 * t_ids / n:6.1f} ms/view")
    if args.gl:
        gl, t_gl = gl_face_ids(V, F, R[check], params["resolution"], params["yfov_deg"], params["camera_distance"])
        if gl is not None:
            ratio = [agreement(g, e) for g, e in zip(gl, exact)]
            print(f"  OpenGL flat pass      min {min(ratio):.5f}  mean {np.mean(ratio):.5f}  "
                  f"{1000 * t_gl:6.1f} ms/view")
    print(f"  (exact reference caster {1000 * t_exact:.0f} ms/view)")


if __name__ == "__main__":
    main()
