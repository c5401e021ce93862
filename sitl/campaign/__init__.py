"""Monte-Carlo campaigns: every controller over sampled cases of a scenario, on Dask.

One concept per module:

- :mod:`sitl.campaign.case`: the inputs a campaign may sample and the scenario of one case;
- :mod:`sitl.campaign.sampling`: distributions and designs (random, Latin hypercube, Sobol);
- :mod:`sitl.campaign.spec`: the spec TOML, read and checked before anything runs;
- :mod:`sitl.campaign.task`: the tasks of a spec and one flight (in process or the three-process stack);
- :mod:`sitl.campaign.metrics`: the numbers and pass/fail of one flight;
- :mod:`sitl.campaign.results`: the rows on disk (Parquet parts, resume);
- :mod:`sitl.campaign.runner`: Dask (local cluster or a scheduler) or a plain loop, rows streamed as they finish;
- :mod:`sitl.campaign.report`, :mod:`sitl.campaign.plots`: summary, sensitivity ranking, Markdown, figures;
- :mod:`sitl.campaign.cli`: ``vtol-sitl campaign``.
"""
