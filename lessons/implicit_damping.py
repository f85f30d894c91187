from lessons import Lesson

# Seed eq. 10: backward Euler is stable at any step but damps every mode faster than h w;
# BDF2 (second order) at the same step keeps much more of the swing. Reference: symplectic
# Euler at 32 small steps a frame.
LESSON = Lesson(
    name="implicit_damping",
    title="Implicit Euler's artificial damping against BDF2, one step a frame",
    look_for="kinetic energy: implicit Euler's swing dies away first; BDF2 stays nearer the small-step reference",
    scene="hanging",
    sets=("strain_limit=0",),
    compare=("integrator=implicit_euler;substeps=1", "integrator=bdf2;substeps=1",
             "integrator=symplectic_euler;substeps=32"),
    frames=90,
)
