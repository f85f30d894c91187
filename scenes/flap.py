from cloth import Drag, Scene

# Self-collision with tearing: a sheet lying on the ground, its far edge pinned; a scripted
# hand pulls the middle of the near edge up and away until a flap rips out, carries the flap
# back over the sheet and lets go: it falls onto the sheet and stays on it (without
# self-collision it falls through to the ground).
SCENE = Scene(
    name="flap",
    summary="a flap ripped from a sheet on the ground falls back onto it (self-collision with tearing)",
    n=32, size=1.0, mass=0.4,
    ks=930.0, ks_shear=131.5, ks_bend=0.0323, kd=0.01, drag=0.1,   # the tear scene's material
    dt=1 / 60 / 40, substeps=40, strain_limit=0.1, strain_iters=4, tear_strain=0.3,
    tear_max_per_step=4,
    origin=(-0.5, 0.004, -0.5), axis_u=(1.0, 0.0, 0.0), axis_v=(0.0, 0.0, 1.0),
    pinned_edges=("v0",), ground=0.0, friction=0.5, self_collision=1,
    camera=((0.0, 1.2, 1.6), (0.0, 0.0, 0.0)),
    drags=(Drag(grab=(0.5, 1.0), radius=0.12, start=0.2, end=1.0, offset=(0.0, 0.45, 0.7),
                release=False),
           Drag(grab=(0.5, 1.0), radius=0.12, start=1.0, end=1.6, offset=(0.0, 0.0, -1.1))),
)
