from lessons import Lesson

# Provot 1995 (seed section 2): soft springs let a hanging cloth stretch far past what cloth
# does ("super-elasticity"); the strain limit pulls every spring back within 10 %.
LESSON = Lesson(
    name="super_elastic",
    title="Super-elasticity: the same cloth without and with Provot's strain limit",
    look_for="max strain: the left cloth sags past 10 % near the pins, the right one stays at 10 %",
    scene="hanging",
    compare=("strain_limit=0", "strain_limit=0.1"),
    frames=90,
)
