"""Batches of twin work on Dask: a fleet's recordings diagnosed (``twin fleet diagnose``), a
scenario's shift calibration swept (``twin sweep``), and what a batch costs (``twin fleet bench``).

Every task is keyed by a content hash of its inputs (:mod:`twin.fleet.store`); a batch keeps each
finished task in its output folder as it finishes, so a rerun computes only what is missing, and
its results do not depend on how many workers computed them (docs/fleet.md)."""
