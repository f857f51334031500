"""The plant engine: the built-in stage's equations as C, with a pure-Python twin.

* ``plant_engine.c`` / ``plant_engine.h``: the one C source of the stage's
  equations (modal linear part, input delay, friction on its sub-step grid,
  integer time quanta, measurement). The native FMU (:mod:`ffc.native`) compiles
  it into the FMU; ffcore compiles it on this machine at first use and loads it
  with ctypes (:mod:`.build`, :mod:`.binding`).
* :mod:`.cgen`: ``plant_physics.h``, generated from the parameter table and the
  friction law.
* :mod:`.oracle`: the same operations in the same order in Python: the fallback
  where no C compiler is present, and the test oracle (equal to the last bit).
* :mod:`.common`: the clock and the failures both share.

:class:`ffcore.plant.PhysicalPlant` picks the backend (:func:`.build.load_engine`):
``FFCORE_ENGINE=python`` forces the pure-Python one, ``FFCORE_ENGINE=c`` the
compiled one (an error where it cannot be built); by default the compiled one,
and the pure-Python one with a single warning where no compiler works.
"""
