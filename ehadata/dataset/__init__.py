"""Labelled fault-diagnosis datasets: writing (shards, merge), checking, summarising, reading.

* :mod:`~ehadata.dataset.schema` — the file format (documented in ``datasets/README.md``);
* :mod:`~ehadata.dataset.labels` — per-run label columns;
* :mod:`~ehadata.dataset.shards` — per-task shard files, published atomically;
* :mod:`~ehadata.dataset.tasks` — batching runs into tasks, and what a worker runs;
* :mod:`~ehadata.dataset.merge` — assembling the final file;
* :mod:`~ehadata.dataset.merge_process` — the merge in a process of its own, failed writes;
* :mod:`~ehadata.dataset.lock` — one generation per output;
* :mod:`~ehadata.dataset.generate` — the whole generation, with resume;
* :mod:`~ehadata.dataset.integrity` — the metadata digest, refusing storage outside the file;
* :mod:`~ehadata.dataset.validate`, :mod:`~ehadata.dataset.info` — checking and summarising;
* :mod:`~ehadata.dataset.loader` — :func:`open_dataset` for analysers.
"""

from ehadata.dataset.generate import GenerationSummary, generate
from ehadata.dataset.info import DatasetInfo, dataset_info
from ehadata.dataset.loader import Dataset, Signal, open_dataset
from ehadata.dataset.validate import validate_dataset

__all__ = ["Dataset", "DatasetInfo", "GenerationSummary", "Signal", "dataset_info", "generate",
           "open_dataset", "validate_dataset"]
