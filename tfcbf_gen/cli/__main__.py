import sys

from .main import exit_code_after_interrupt, main

sys.exit(exit_code_after_interrupt(main()))
