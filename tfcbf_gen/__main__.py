import sys

from .cli.main import main, exit_code_after_interrupt

sys.exit(exit_code_after_interrupt(main()))
