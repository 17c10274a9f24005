"""rtiacq.bench — benchmarks, one module per stage, kept out of the tests.

Run ``python -m rtiacq.bench STAGE [options]``. Every benchmark reports time together
with error, and each time also as a ratio to a baseline (usually decode-only time)
measured in the same run, since the machine may be shared and noisy.
"""

STAGES = {
    # stage name → module under rtiacq.bench
    "decode": "decode",
    "render": "render",
    "calibrate": "calibrate",
    "fit": "fit",
    "export": "export",
    "synthrti": "synthrti",
    "realrti": "realrti",
    "devices": "devices",
    "align": "align",
}
