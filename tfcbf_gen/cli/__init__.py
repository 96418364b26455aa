"""The ``tfcbf-gen`` command line: argument parsing and exit codes (:mod:`.main`) and the
command bodies (:mod:`.commands`).

Owns: argv -> output and exit code.  The top stage: may import everything; nothing imports it.
"""
