"""``fesgait batch``: many subjects on many trajectories, one result per pair, on one machine or a Dask cluster.

:func:`~fesgait.batch.runner.run_batch` takes a checked :class:`~fesgait.config.plan.Plan` and an executor
(:class:`~fesgait.batch.executors.SerialExecutor`, :class:`~fesgait.batch.executors.ProcessPool`,
:class:`~fesgait.batch.dask_executor.DaskExecutor`); every executor runs the same per-pair function,
:func:`~fesgait.batch.task.run_pair`.  The format of plans and of ``summary.csv``, and the resume rule, are in
``docs/batch.md``.
"""
