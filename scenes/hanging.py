from cloth import Scene

# Provot's test: a square cloth held at two corners falls from horizontal and swings.
# No contact, so integrator errors converge cleanly.
SCENE = Scene(
    name="hanging",
    summary="a square cloth pinned at two corners swings down under gravity (Provot 1995)",
    n=24, size=1.0, mass=0.5,
    ks=1150.0, ks_shear=162.6, ks_bend=0.087, kd=0.01, drag=0.1,   # the rope rule's 50, 10, 1 at n = 24
    dt=1 / 60 / 32, substeps=32, strain_limit=0.1, strain_iters=4,
    origin=(-0.5, 1.2, -0.5), axis_u=(1.0, 0.0, 0.0), axis_v=(0.0, 0.0, 1.0),
    pins=((0.0, 0.0), (1.0, 0.0)),
    camera=((0.4, 0.9, 2.8), (0.0, 0.6, 0.0)),
)
