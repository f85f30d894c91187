from cloth import Scene

# Self-collision's test (cloth/selfcollision.py): a sheet stood on its lower edge, tilted a
# little, collapses onto the ground and folds onto itself; without self-collision its layers
# would pass through each other.
SCENE = Scene(
    name="fold",
    summary="a sheet stood on its edge collapses onto the ground and folds onto itself (self-collision)",
    n=32, size=1.0, mass=0.4,
    ks=930.0, ks_shear=131.5, ks_bend=0.0323, kd=0.01, drag=0.1,   # the tear scene's material
    dt=1 / 60 / 40, substeps=40, strain_limit=0.1, strain_iters=4,
    origin=(-0.5, 1.02, -0.1), axis_u=(1.0, 0.0, 0.0), axis_v=(0.0, -0.995, 0.0998),
    ground=0.0, friction=0.5, self_collision=1,
    camera=((0.0, 0.8, 1.3), (0.0, 0.05, 0.0)),
)
