from lessons import Lesson
from scenes.tear import SMALL as TEAR_SMALL

# Seed section 5: tearing by vertex splitting keeps a manifold surface with clean edges;
# breaking springs (the JavaScript demo) only removes them, so holes fray into gaps and
# nothing is added. The same scripted hand pulls both (fraying, a third model, has its issue).
LESSON = Lesson(
    name="break_vs_split",
    title="Spring breaking against vertex splitting, on the same drag",
    look_for="left: springs vanish and leave holes, the particle count stays; right: vertices split into a clean cut",
    scene="tear",
    sets=TEAR_SMALL,                 # two copies side by side: the 32 x 32 sheet
    compare=("tear_model=break", "tear_model=split"),
    frames=110,
)
