"""Where a GPU process's start goes before a sweep's first stage: imports, the backends' start, the config.

    python benchmarks/gpu/startup.py CONFIG.toml

Prints the seconds since the process started (`process_age`, from /proc) after each step, in one fresh
process: jax imported, the package's CLI imported, `jax.devices()` (CUDA's start on a GPU), the config
read and validated, and the sweep module imported. Run it in a fresh process for each reading.
"""

import sys
import time

marks = [("interpreter started, this script read", time.perf_counter())]
import jax  # noqa: E402

marks.append(("import jax", time.perf_counter()))
import fdc_jax.cli  # noqa: E402,F401

marks.append(("import fdc_jax.cli", time.perf_counter()))
jax.devices()
marks.append(("jax.devices() (the backends start)", time.perf_counter()))
from fdc_jax.studies.config_reader import load_study_config  # noqa: E402

cfg = load_study_config(sys.argv[1])
marks.append(("config read and validated", time.perf_counter()))
import fdc_jax.studies.sweep  # noqa: E402,F401

marks.append(("import fdc_jax.studies.sweep", time.perf_counter()))
from fdc_jax.common.benchmarking import machine, process_age  # noqa: E402

age, now = process_age(), time.perf_counter()
print(machine())
last = 0.0
for name, t in marks:
    print(f"{age - (now - t):7.2f} s  (+{age - (now - t) - last:5.2f})  {name}")
    last = age - (now - t)
