"""The virtual lab: every generator of the book's data, the independent truth simulator, the sweep.

Nothing outside this package imports it (checked by ``make test``): the analysis stays blind to the
truth.  Every file the lab writes is written atomically; its truth files carry the stamp
:data:`STAMP`, so that ``gymbar lab`` replaces only what it wrote itself.
"""

#: the ``written_by`` stamp of the lab's truth files (:func:`gymbar.files.write_json_atomic`)
STAMP = "gymbar lab"
