"""What the measurements and the pipeline hand to a reader: Markdown tables and figures.

:mod:`.bands` (``shearband bands``), :mod:`.validation` (a validate folder's ``report.md``),
:mod:`.sweep` (``shearband gather``'s table and figure), :mod:`.compare` (``shearband
compare``'s table and the s/p- and delta-against-U figure).  Numbers are formatted by
:mod:`theory.numfmt`.  Nothing here measures or solves: each function takes the values it
shows.
"""
