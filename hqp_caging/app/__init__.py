"""Application layer: scenarios in, missions run, results out.

================  ============================================================
``scenario``      the scenario file's schema and loader (TOML)
``runner``        builders and :func:`run_mission`: one mission in the simulator
``report``        time series and figures of one run
``mcaplog``       the run's MCAP log (Foxglove), written as the run goes
``logio``         crash-safe files: MCAP stream, line log, atomic JSON
``cli``           ``hqp-caging`` and its subcommands
``bench``         the merger and solver benchmark
``campaign/``     scenario sets, campaigns (local pool, Dask), comparison reports
================  ============================================================
"""
