"""`python3 -m skein sweep-runner --scheduler ADDR`: the runner behind `skein sweep --scheduler`
(skein/sweeps.py; docs/sweeps.md)."""
import sys

from skein.sweeps import runner_main

if len(sys.argv) < 2 or sys.argv[1] != "sweep-runner":
    print("usage: python3 -m skein sweep-runner --scheduler tcp://HOST:PORT", file=sys.stderr)
    sys.exit(2)
sys.exit(runner_main(sys.argv[2:]))
