"""The model, on which the tasks are built: conventions, parameters
(:class:`~quadenv.sim.params.QuadParams`, Table 1 and the presets), rotors and mixer, dynamics and
integrators, action modes, disturbances, the Euler-Lagrange cross-check, the reference trajectories,
the generators' PCG64, the packed arrays' layouts (:mod:`~quadenv.sim.layout`,
:mod:`~quadenv.sim.rows`) and the compiled step (:mod:`~quadenv.sim.kernel`, with the building
blocks a task calls: :mod:`~quadenv.sim.blocks`).

Nothing here imports the tasks, the envs or anything above them.
"""
