"""render-views (per shape): renders of the normalised intake mesh on the yaw x roll grid (plus optional
elevation views) from a fixed camera under fixed point lights, with a face-id buffer per view from exact
ray casting, so that lifting image matches to the surface needs no ray casting. A view that shows no
part of the mesh is refused with the shape, the view and the cause.
"""

from __future__ import annotations

import logging
from pathlib import Path


from nssm.layout import Field, Layout
from nssm.cli import Context, StageSpec

log = logging.getLogger(__name__)

SPEC = StageSpec(
    id="render-views", section="render_views", inputs={"intake": "intake artifact of the shape (.h5)"}, outputs={"out": "render-views artifact (.h5)"},
    doc=__doc__,
)

LAYOUTS = (
    Layout(
        stage="render-views",
        doc=(
            "One per shape. Renders of the intake mesh rotated by `rotation[k]` (camera and lights fixed): the camera "
            "is at (0, 0, `camera_distance`) looking down -Z, +Y up, square images, vertical field of view `yfov_deg`. "
            "Grid view `k = i * n_roll + j` has `rotation = Rz(roll_j) @ Ry(yaw_i)`, yaw_i = 360 i / n_yaw deg, "
            "roll_j = -90 + 180 j / n_roll deg, so rotating a mesh by s yaw steps shifts the yaw index by s; "
            "elevation views (`roll_index` -1) follow with `Rx(elevation) @ Ry(yaw_i)`. Pixel (row r, column c) "
            "is the ray through image position (x, y) = (c + 0.5, r + 0.5), x right, y down; "
            "`nssm.views.render.lift_pixels` turns a pixel and `face_id` into (face, barycentrics) without ray casting. "
            "`rgb` and `face_id` come from the same exact ray hits, so rgb is black exactly where face_id is -1."
        ),
        fields=(
            Field("rgb", "uint8", ("v", "h", "w", 3),
                  "Lambertian grey under five point lights, gamma 1/2.2, each view rescaled to max 255; background 0"),
            Field("face_id", "int32", ("v", "h", "w"), "index of the face hit through each pixel centre, -1 = background"),
            Field("rotation", "float64", ("v", 3, 3), "mesh rotation of each view (world = camera frame)"),
            Field("yaw_index", "int64", ("v",), "yaw index i of each view"),
            Field("roll_index", "int64", ("v",), "roll index j of each view, -1 for elevation views"),
            Field("elevation_deg", "float64", ("v",), "elevation of each view in degrees (0 on the yaw x roll grid)"),
        ),
        attrs=(
            ("resolution", "image side h = w in pixels"),
            ("yfov_deg", "vertical field of view in degrees"),
            ("camera_distance", "camera distance from the origin"),
            ("n_yaw", "yaw steps of the grid"),
            ("n_roll", "roll steps of the grid"),
            ("lights", "`coloured` or `white`"),
            ("n_clipped_views", "views whose foreground touches the image border (0 = the shape is whole in every view)"),
        ),
    ),
)


def run(inputs: dict, out: Path, params: dict, ctx: Context):
    """Read the intake artifact, run :func:`render_views`, write the ``render-views`` artifact."""
    from nssm.views.render import render_views
    intake_path = inputs["intake"]
    from nssm.artifact import read_artifact, write_artifact

    intake = read_artifact(intake_path, "intake", fields=["vertices", "faces"])
    source = f"{intake_path} (mesh {intake.attrs.get('source_path', '?')})"
    views = render_views(intake["vertices"], intake["faces"], params, progress=True, source=source)
    n_clipped = views.pop("n_clipped_views")
    write_artifact(
        out,
        "render-views",
        views,
        params=params,
        inputs={"intake": intake_path},
        attrs={
            "resolution": int(params["resolution"]),
            "yfov_deg": float(params["yfov_deg"]),
            "camera_distance": float(params["camera_distance"]),
            "n_yaw": int(params["n_yaw"]),
            "n_roll": int(params["n_roll"]),
            "lights": str(params["lights"]),
            "n_clipped_views": int(n_clipped),
        },
        code_fingerprint=ctx.fingerprint,
        clock=ctx.clock,
    )
    log.info("%s: %d views at %d px (%d touch the border) -> %s", intake_path, len(views["rotation"]),
             params["resolution"], n_clipped, out)
    return views
