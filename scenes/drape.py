from cloth import Scene, Sphere

# The exact configuration of Taichi's GGUI cloth example (examples/ggui_examples/
# mass_spring_3d_ggui.py): the like-for-like comparison for speed and answer. The example
# restarts itself when its cloth has slid off the ball; here a floor half a metre below the
# ball catches it (reached after about two seconds, long after the 0.5 s the benchmark compares).
n = 128
SCENE = Scene(
    name="drape",
    summary="Taichi's own GGUI cloth example, same settings: a 128x128 cloth drops onto a ball",
    n=n, size=(n - 1) / n, mass=float(n * n),       # spacing 1/n, one kilogram a particle
    spring_scaling="rope", ks=3e4, ks_shear=3e4, ks_bend=3e4,   # as the example: Y = 3e4 on strain, k = Y / L
    kd=1e4 / n, drag=1.0, drag_model="linear", gravity=9.8,
    dt=4e-2 / n, substeps=53, strain_limit=0.0,
    origin=(-0.5, 0.6, -0.5), axis_u=(1.0, 0.0, 0.0), axis_v=(0.0, 0.0, 1.0), jitter=0.1,
    spheres=(Sphere((0.0, 0.0, 0.0), 0.3),), friction=0.0, thickness=0.0, ground=-0.5,
    camera=((0.0, 0.0, 3.0), (0.0, 0.0, 0.0)),
)
