"""Stand-alone simulated dome processes: ``python -m simulators.dome NAME --pty | --tcp PORT``."""
