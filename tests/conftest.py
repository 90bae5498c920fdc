import os
import sys

sys.path.insert(0, os.path.dirname(__file__))  # tests/helpers.py

# every call of a compiled kernel is checked against its signature (gebeam.aot.SIGNATURES): the
# ahead-of-time entry points do not check types themselves (set before gebeam is imported, and
# inherited by the command-line runs the tests start)
os.environ["GEBEAM_CHECK_KERNELS"] = "1"
