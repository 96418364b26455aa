"""Files, folders and caches: every byte the tool reads or writes from disk goes through here
(:mod:`.fsio`: atomic, link-safe, size-bounded), the generated folder's crash-safe swap and
lock (:mod:`.folders`), validated caches (:mod:`.cache`), the one JSON writer
(:mod:`.jsonio`), the trajectory CSV schema and its reader/writer (:mod:`.columns`,
:mod:`.trajio`), and the progress bar of long computations (:mod:`.progress`).

Owns: formats and the file system.  Knows nothing of barriers, controllers or C.
May import: :mod:`tfcbf_gen.errors`.
"""
