import dataclasses

from .tear import SCENE as TEAR

# The tear scene at scale: the same sheet, material and scripted hand at 128 x 128 (the
# tear-at-scale issue's case), on XPBD's small steps (Macklin et al. 2019) with long-range
# attachments to the pinned edge (Kim et al. 2012) that hold the sheet its length where one
# sweep a substep would let it sag; a tear cuts the tethers across it.
SCENE = dataclasses.replace(
    TEAR, name="rip",
    summary="the tear scene at 128 x 128 on XPBD's small steps with tethers to the pinned edge",
    n=128, integrator="xpbd", dt=1 / 60 / 20, substeps=20, tethers=1,
)
