"""Controller tuning over a campaign's envelope (``vtol-sitl tune``), Optuna on the campaign's Dask runner.

A trial is one set of parameters flown over the cases of a campaign spec (the
same cases every trial, so trials compare case by case); its objectives and
constraints are statistics of the campaign's rows. One concept per module:

- :mod:`sitl.tune.space`: the parameters a spec may search, their bounds and scales from the declarations;
- :mod:`sitl.tune.objectives`: objectives and constraints as statistics of the rows' columns;
- :mod:`sitl.tune.spec`: the tune spec (a campaign spec plus ``[tune]``), read and checked before anything runs;
- :mod:`sitl.tune.study`: the Optuna study: storage that survives a kill, samplers seeded per trial, pruners;
- :mod:`sitl.tune.trials`: one trial's flights as they come in: case prefix, partial values, pruning;
- :mod:`sitl.tune.driver`: the loop: batches of trials flown on :func:`sitl.campaign.runner.run_campaign`;
- :mod:`sitl.tune.outputs`: the trials table, the Pareto front, the gains file;
- :mod:`sitl.tune.plots`: the Pareto-front and parameter-importance figures;
- :mod:`sitl.tune.cli`: ``vtol-sitl tune``.
"""
