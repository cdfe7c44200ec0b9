#!/usr/bin/env python3
"""Benchmark of the F/T sensor's per-tick cost and sample timing (issue 19's figures).

A Net F/T source (:class:`cutctl.ft.netft.NetFtSource`, pynetft) reads the RDT double
(``python -m tests.ft.rdt_double``, its own process, ``--rate-hz`` records per second,
every ``--drop-every``-th dropped) while this process runs a 1 kHz loop paced by sleeping
to absolute deadlines, as the executor's tick would call it:
:meth:`cutctl.ft.source.SampleLog.record` once per tick. Printed (no assertions; the
machine is shared, so the load average is printed with them):

1. the per-tick cost of ``record`` [us]: median, p99, max;
2. the sample age at each tick (tick time - the sample's receive time) [ms]: median,
   p99, max;
3. the ticks that saw a new sample, and the lost records pynetft counted against the
   records the double dropped.

Usage: python tools/ft_bench.py [--ticks 10000] [--rate-hz 1000] [--drop-every 50]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cutctl.ft.netft import NetFtSource  # noqa: E402
from cutctl.ft.source import SampleLog  # noqa: E402
from cutctl.ft.spec import parse_ft_spec  # noqa: E402
from tests.ft.double_process import rdt_double  # noqa: E402


def main() -> int:
    """Run the loop and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=10_000)
    parser.add_argument("--rate-hz", type=float, default=1000.0)
    parser.add_argument("--drop-every", type=int, default=50)
    args = parser.parse_args()
    with rdt_double("--rate-hz", str(args.rate_hz), "--drop-every", str(args.drop_every)
                    ) as double:
        source = NetFtSource(parse_ft_spec(f"netft:127.0.0.1:{double.port},cpf=1e6,cpt=1e6"))
        source.start()
        log = SampleLog(source, args.ticks, stall_s=10.0)  # figures, not a stop
        cost = np.zeros(args.ticks, dtype=np.int64)
        clock = time.perf_counter_ns
        deadline = time.monotonic()
        try:
            for k in range(args.ticks):
                deadline += 1e-3
                pause = deadline - time.monotonic()
                if pause > 0:
                    time.sleep(pause)
                t0 = clock()
                log.record(k)
                cost[k] = clock() - t0
            report = source.report()
        finally:
            source.close()
    timing = log.timing(args.ticks)
    us = cost / 1e3
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; {args.ticks} ticks, "
          f"double at {args.rate_hz:g} Hz dropping every {args.drop_every}th record")
    print(f"SampleLog.record per tick [us]: median {np.median(us):.2f}, "
          f"p99 {np.percentile(us, 99):.2f}, max {us.max():.1f}")
    age = timing["sample_age_ms"]
    print(f"sample age at the tick [ms]: median {age['median']:.3f}, p99 {age['p99']:.3f}, "
          f"max {age['max']:.3f}")
    print(f"ticks with a new sample: {timing['ticks_with_a_new_sample']} of {args.ticks}; "
          f"lost records (pynetft): {report['lost']}, out of order: {report['out_of_order']}; "
          f"receive rate {report['receive_rate_hz']:.0f} Hz")
    return 0


if __name__ == "__main__":
    sys.exit(main())
