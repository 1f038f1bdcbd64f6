"""Fleet scale: one spec over many recorded drives on Dask, with results identical to ``rvmon run``.

The pipeline, each stage its own module:

    inputs --manifest--> drives --units--> work units (a drive, or a time chunk of one)
    --Dask--> per-unit verdicts (cached by content) --results--> per-drive files, Parquet tables,
    evidence.json (hashes, Merkle root) --report--> report.html

Workers only read drives and write their own unit files; the client assembles
everything else, so nothing half-written is ever presented as a result.
"""
