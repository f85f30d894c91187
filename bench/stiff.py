"""Springs 100 times stiffer than each scene's defaults, one step a frame (dt = 1/60 s) with
implicit Euler and XPBD, against symplectic Euler at 0.9 of its predicted stability limit:
ms per frame, strain, the kinetic energy left after a second (artificial damping), CG effort.

    python -m bench.stiff [--frames 60]
"""
import argparse
import dataclasses
import statistics
import time

import taichi as ti

import scenes
from cloth import Cloth, stability


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=60)
    a = ap.parse_args()
    for name in ("hanging", "drape"):
        sc = scenes.load(name)
        stiff = dataclasses.replace(sc, ks=100 * sc.ks, ks_shear=100 * sc.ks_shear,
                                    ks_bend=100 * sc.ks_bend).validate()
        for integ, k in (("symplectic_euler", stability.stable_substeps(stiff, margin=0.9)),
                         ("implicit_euler", 1), ("xpbd", 1), ("xpbd", 10)):
            c = Cloth(dataclasses.replace(stiff, integrator=integ, dt=sc.frame_time / k,
                                          substeps=k).validate())
            ms, its = [], []
            for _ in range(a.frames):
                t0 = time.perf_counter()
                c.step()
                ti.sync()
                ms.append(1e3 * (time.perf_counter() - t0))
                cg = c.solver_of("implicit_euler")
                if cg is not None and integ == "implicit_euler":
                    its.append(cg.iterations)
            st = c.stats()
            cg = (f", CG iterations median {statistics.median(its):.0f} (max {max(its)}), "
                  f"last residual {c.solver.residual:.1e}" if its else "")
            print(f"{name} {integ} substeps={k}: {statistics.median(ms[2:]):.1f} ms/frame, "
                  f"max structural strain {c.spring_strains((0,)).max():.4f}, kinetic energy "
                  f"{st['kinetic_energy']:.4g} J after {c.time:.2f} s, penetration "
                  f"{st['penetration']:.1e} m{cg}", flush=True)


if __name__ == "__main__":
    from .common import run_tool
    run_tool(main)
