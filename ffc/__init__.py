"""ffc: the command line, reports, plots and co-simulation around :mod:`ffcore`.

This package sits at the edge: it may import matplotlib (plots) and fmpy
(co-simulation master); :mod:`ffcore` never does.
"""
