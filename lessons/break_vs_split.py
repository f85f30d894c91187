from lessons import Lesson
from scenes.tear import SMALL as TEAR_SMALL

# Seed section 5: tearing by vertex splitting keeps a manifold surface with clean edges;
# breaking springs (the JavaScript demo) only removes them, so holes open and nothing is
# added; fraying (Metaaphanon et al. 2009) turns the torn edge into warp and weft yarns. The
# same scripted hand pulls all three.
LESSON = Lesson(
    name="break_vs_split",
    title="Spring breaking, vertex splitting and fraying, on the same drag",
    look_for="1: springs vanish and leave holes, the particle count stays; 2: vertices split into a clean cut; 3: the edge frays into yarns",
    scene="tear",
    sets=TEAR_SMALL,                 # three copies side by side: the 32 x 32 sheet
    compare=("tear_model=break", "tear_model=split", "tear_model=fray"),
    frames=110,
)
