from cloth import Scene

# A flag on its pole (the u = 0 edge) flapping in a wind with a little cross component.
SCENE = Scene(
    name="flag",
    summary="a flag pinned along its pole flaps in the wind",
    n=32, size=1.0, mass=0.3,
    ks=930.0, ks_shear=131.5, ks_bend=0.0323, kd=0.01, drag=0.05,  # the tear scene's sheet
    wind=(8.0, 0.0, 3.0), wind_coeff=1.5,
    dt=1 / 60 / 48, substeps=48, strain_limit=0.1, strain_iters=4,
    origin=(-0.5, 1.6, 0.0), axis_u=(1.0, 0.0, 0.0), axis_v=(0.0, -0.7, 0.0),
    pinned_edges=("u0",),
    camera=((0.3, 1.3, 2.6), (0.1, 1.2, 0.0)),
)
