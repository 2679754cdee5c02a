"""Batches: many grasps (specs x configurations) on a local process pool or a Ray cluster.

In: a spec and its configurations, a folder of specs or a list file (:mod:`.dataset`). Out: one
row per grasp (:mod:`.output`), streamed to Parquet or ``.npz``, resumable; a :class:`~.run.BatchReport`."""

from .run import BatchReport, run_batch

__all__ = ["run_batch", "BatchReport"]
