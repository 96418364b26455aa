"""What the commands print and draw: the offline STL robustness monitor
(:mod:`.robustness`), the text and JSON of ``check``, ``bounds`` and ``compare``
(:mod:`.texts`), what they say about the design step (:mod:`.design`) and about
``[safety]`` (:mod:`.safety`), and the figures (:mod:`.plots`; the paths figure
:mod:`.plot_paths` with the task regions of :mod:`.plot_tasks`; shared drawing helpers
:mod:`.canvas`).

Owns: the presentation of results.  Returns strings, dicts and files; never builds a
design itself (the caller passes it in).
May import: :mod:`tfcbf_gen.harness` and everything below it; not :mod:`tfcbf_gen.api` or
:mod:`tfcbf_gen.cli`.
"""
