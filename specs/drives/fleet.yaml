# The shipped drives as a fleet manifest (docs/fleet.md#inputs): metadata for the report's breakdowns,
# km for the per-km rates. Written by tools/make_drives.py.
drives:
  - path: d01.jsonl
    vehicle: model-car-2
    date: 2026-12-01
    km: 0.008
  - path: d02.jsonl
    vehicle: model-car-1
    date: 2026-12-02
    km: 0.008
  - path: d03.jsonl
    vehicle: model-car-2
    date: 2026-12-03
    km: 0.008
  - path: d04.jsonl
    vehicle: model-car-1
    date: 2026-12-04
    km: 0.008
  - path: d05.jsonl
    vehicle: model-car-2
    date: 2026-12-05
    km: 0.008
