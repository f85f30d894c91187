from lessons import Lesson

# Seed section 3: symplectic Euler is stable while h^2 w^2 + 2 h g < 4, and w grows as the
# square root of the stiffness: at a fixed h, a stiff enough cloth blows up.
LESSON = Lesson(
    name="stable_step",
    title="The largest stable step shrinks as the springs get stiffer (h fixed at 1/1920 s)",
    look_for="the panel's predicted limit falls as 1/sqrt(ks): at ks=4600 it drops below h and that copy blows up",
    scene="hanging",
    sets=("strain_limit=0", "substeps=32"),
    compare=("ks=1150", "ks=2300", "ks=4600"),
    frames=90,
)
