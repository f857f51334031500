"""The interface classes of the Modelica Standard Library (MSL 4) that ffcore reads without the library.

Connectors (``RealInput``, ``RealOutput``), the partial blocks they are
declared in (``SISO``, ``MIMO``, ...), icons, the ``Init`` enumeration,
``Modelica.Constants`` and the unit types: what a model needs to *declare*
its signals, and all that ffcore's own export (:mod:`ffc.modelica.export`)
uses, so that an exported package reads back, and ``ffc export-modelica``
checks what it writes, on a machine with no Modelica library. Written in
Modelica with the MSL names, parsed by the same grammar as the user's file.

No block with behaviour is here (no ``Gain``, ``FirstOrder``,
``TransferFunction``, ``Mass`` ...): a model built from library blocks is
read from the real library by the Modelica compiler rumoca
(:mod:`ffc.modelica.compiler`), so that its equations are the library's own,
with every parameter, initialisation option and variant the library has.

Every name under ``Modelica.Units.SI``, ``Modelica.SIunits`` (MSL 3) and
``Modelica.Units.NonSI`` is taken as ``Real``.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

if TYPE_CHECKING:   # the parser is imported where the stub is parsed: the export needs MSL_VERSION alone
    from . import syntax as S

__all__ = ["MSL_VERSION", "msl_root", "REAL_TYPE_PACKAGES"]

#: the MSL version the export declares in ``annotation(uses(...))`` (MSL 4.1.0 reads it unchanged)
MSL_VERSION = "4.0.0"

REAL_TYPE_PACKAGES = ("Modelica.Units.SI.", "Modelica.SIunits.", "Modelica.Units.NonSI.")

_STUB = r'''
package Modelica
  package Constants
    constant Real pi = 3.141592653589793;
    constant Real e = 2.718281828459045;
    constant Real g_n = 9.80665;
    constant Real eps = 2.220446049250313e-16;
    constant Real small = 1e-60;
    constant Real inf = 1e60;
    constant Real D2R = 0.017453292519943295;
    constant Real R2D = 57.29577951308232;
  end Constants;
  package Icons
    partial package Package end Package;
    partial class Information end Information;
    partial class Library end Library;
    partial package ExamplesPackage end ExamplesPackage;
    partial model Example end Example;
  end Icons;
  package Blocks
    package Icons
      partial block Block end Block;
    end Icons;
    package Types
      type Init = enumeration(NoInit, SteadyState, InitialState, InitialOutput);
    end Types;
    package Interfaces
      connector RealInput = input Real;
      connector RealOutput = output Real;
      partial block SO
        RealOutput y;
      end SO;
      partial block MO
        parameter Integer nout = 1;
        RealOutput y[nout];
      end MO;
      partial block SISO
        RealInput u;
        RealOutput y;
      end SISO;
      partial block SI2SO
        RealInput u1;
        RealInput u2;
        RealOutput y;
      end SI2SO;
      partial block MISO
        parameter Integer nin = 1;
        RealInput u[nin];
        RealOutput y;
      end MISO;
      partial block SIMO
        parameter Integer nout = 1;
        RealInput u;
        RealOutput y[nout];
      end SIMO;
      partial block MIMO
        parameter Integer nin = 1;
        parameter Integer nout = 1;
        RealInput u[nin];
        RealOutput y[nout];
      end MIMO;
      partial block MIMOs
        parameter Integer n = 1;
        RealInput u[n];
        RealOutput y[n];
      end MIMOs;
    end Interfaces;
  end Blocks;
  package Units
    package SI
    end SI;
    package NonSI
    end NonSI;
  end Units;
  package SIunits
  end SIunits;
  package Math
  end Math;
end Modelica;
'''


@functools.lru_cache(maxsize=1)
def msl_root() -> S.ClassDef:
    """The ``Modelica`` package of interface classes (parsed once)."""
    from .parse import parse_text

    return parse_text(_STUB, filename="<MSL interfaces>").classes[0]
