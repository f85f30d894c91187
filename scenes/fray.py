import dataclasses

from cloth import Drag

from .tear import SCENE as TEAR

# The tear scene's sheet, material and step with the second tear model: torn edges fray into
# yarns (Metaaphanon et al. 2009; cloth/tearing/fray.py). A small hand pulls the bottom middle
# down, in the sheet's plane: the rip runs up as a line and threads pull out of it (the tear
# scene's pull, mostly out of the plane, punches the held patch out all round). The camera sits
# close to the rip.
SCENE = dataclasses.replace(
    TEAR, name="fray",
    summary="the tear scene's sheet ripped by a small hand, fraying into warp and weft yarns",
    tear_model="fray",
    camera=((0.35, 0.8, 1.0), (0.0, 0.62, 0.05)),
    drags=(Drag(grab=(0.5, 1.0), radius=0.05, start=0.3, end=1.8, offset=(0.0, -0.5, 0.15)),),
)
