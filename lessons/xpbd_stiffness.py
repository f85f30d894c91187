from lessons import Lesson

# XPBD (Macklin et al. 2016): a spring is a constraint of compliance 1/k; it reaches that
# stiffness only as the sweeps converge, so the cloth is as stiff as sweeps and substeps allow.
LESSON = Lesson(
    name="xpbd_stiffness",
    title="XPBD: the stiffness you get depends on sweeps and substeps",
    look_for="max strain: one sweep of one step stretches most; 10 sweeps or 10 substeps hold the cloth tighter",
    scene="hanging",
    sets=("integrator=xpbd", "strain_limit=0"),
    compare=("substeps=1;xpbd_iters=1", "substeps=1;xpbd_iters=10", "substeps=10;xpbd_iters=1"),
    frames=90,
)
