"""Benchmarks, the speed-versus-error study and its plots: beside the simulation core, which
they import like any other user (python main.py --bench ..., or python -m bench.NAME):

    bench.scene          one scene's simulation timed (--bench --scene NAME), Taichi's example
    bench.scaling        cost against size, a tearable cloth, each feature (--bench --scaling)
    bench.study          speed against error for every integrator (--bench [--quick])
    bench.plot           the study's work-precision figure
    bench.tearing        python -m bench.tearing: tearing idle against off, a scripted rip
    bench.stiff          python -m bench.stiff: 100x stiffer springs, one step a frame
    bench.taichi_example python -m bench.taichi_example: Taichi's own cloth example alone
    bench.startup        python -m bench.startup: a new user's wait, cold and warm (the window, a recording)
"""
