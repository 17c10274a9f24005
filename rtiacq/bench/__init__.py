"""rtiacq.bench — benchmarks, one module per stage, kept out of the tests.

Run ``python -m rtiacq.bench STAGE [options]``. Every benchmark reports time together
with error, and each time also as a ratio to a baseline (usually decode-only time)
measured in the same run, since the machine may be shared and noisy.
"""

import os
from pathlib import Path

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
    "registration": "registration",
    "stress": "stress",
}


def shared_data_dir() -> Path:
    """The shared datasets folder: ``$RTIACQ_SHARED_DATA``, else ``../shared/data`` beside the
    repository."""
    here = Path(__file__).resolve().parents[2]
    return Path(os.environ.get("RTIACQ_SHARED_DATA", here.parent / "shared" / "data"))
