"""Thresholds from data: ``rvmon calibrate`` and ``rvmon inject``.

drives --collect (a gated run)--> samples of every attribute difference + the compatible graph of
every evaluation --propose--> limits (quantile + margin) --rates--> red episodes per hour / km at
any limits (exact, without re-running) --faults--> detection against false alarms --> calibration.json,
report.html, a spec with the proposed limits
"""
