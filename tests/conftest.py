"""The suite checks every call the package makes at a kernel's entry point against the types the entry was
bound to (``jit.entry_point``): a call site that passed an array of another dtype or layout would otherwise
read it wrongly without a word. Subprocesses the tests start inherit the setting."""

import os

from omni3_gym.jit import CHECK_CALLS

os.environ[CHECK_CALLS] = "1"
