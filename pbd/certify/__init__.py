"""Certification: a task's success rate over many perturbed dry-runs on the sim cell.

- :mod:`pbd.certify.sample` — ``draw_trial(spec, cell, seed)``: one trial's cell.
- :mod:`pbd.certify.trial` — ``run_trial(TrialJob)``, ``trial_engine``, ``replay_engine``,
  ``load_spec`` (a preset name or a perturbation file).
- :mod:`pbd.certify.pool`, :mod:`pbd.certify.ray_backend` — the two backends.
- :mod:`pbd.certify.report` — Wilson interval, distributions, failure groups.
- :mod:`pbd.certify.html` — the self-contained HTML page.
- :mod:`pbd.certify.run` — ``certify(task, cell, spec, trials=..., ...)``: all of it.

The spec and report formats are models of :mod:`pbd.dsl` (``perturbation``,
``certification``); see ``docs/certify.md``.
"""
