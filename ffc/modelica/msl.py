"""The part of the Modelica Standard Library (MSL 4.0.0) the importer knows.

Written in Modelica and parsed with the same grammar as the user's file, so
the same evaluator handles both. Each block has the MSL name, connectors and
parameters (names, defaults; a parameter that MSL gives only a ``start``
value has no value here either, so leaving it unset is an error, as a strict
tool would report). Equations give the same transfer function as MSL; the
internal states may differ (e.g. SecondOrder keeps ``der(y)/w`` as its second
state, better scaled than ``der(y)``). ``TransferFunction`` is built in
Python (:data:`PYTHON_BLOCKS`) so that coefficients in rad/s can be scaled
before a state space is formed.

Parameters that only set initial values (``initType``, ``x_start``,
``y_start``, ...) are accepted and do not enter the transfer function: an
imported model is taken from rest.

Every name under ``Modelica.Units.SI``, ``Modelica.SIunits`` (MSL 3) and
``Modelica.Units.NonSI`` is taken as ``Real``.
"""

from __future__ import annotations

import functools

from . import syntax as S
from .parse import parse_text

__all__ = ["MSL_VERSION", "msl_root", "PYTHON_BLOCKS", "INIT_PARAMETERS", "REAL_TYPE_PACKAGES"]

MSL_VERSION = "4.0.0"

REAL_TYPE_PACKAGES = ("Modelica.Units.SI.", "Modelica.SIunits.", "Modelica.Units.NonSI.")

#: blocks whose equations are built in Python by ffc.modelica.flatten
PYTHON_BLOCKS = {"Modelica.Blocks.Continuous.TransferFunction"}

#: parameters of MSL blocks that only affect initialization
INIT_PARAMETERS = frozenset({"initType", "x_start", "y_start", "yd_start", "x_scaled", "x0"})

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
    package Math
      block Gain
        parameter Real k;
        Interfaces.RealInput u;
        Interfaces.RealOutput y;
      equation
        y = k*u;
      end Gain;
      block Add
        extends Interfaces.SI2SO;
        parameter Real k1 = 1;
        parameter Real k2 = 1;
      equation
        y = k1*u1 + k2*u2;
      end Add;
      block Add3
        parameter Real k1 = 1;
        parameter Real k2 = 1;
        parameter Real k3 = 1;
        Interfaces.RealInput u1;
        Interfaces.RealInput u2;
        Interfaces.RealInput u3;
        Interfaces.RealOutput y;
      equation
        y = k1*u1 + k2*u2 + k3*u3;
      end Add3;
      block Feedback
        Interfaces.RealInput u1;
        Interfaces.RealInput u2;
        Interfaces.RealOutput y;
      equation
        y = u1 - u2;
      end Feedback;
    end Math;
    package Continuous
      block Integrator
        parameter Real k = 1;
        parameter Integer initType = 0;
        parameter Real y_start = 0;
        extends Interfaces.SISO;
      equation
        der(y) = k*u;
      end Integrator;
      block Derivative
        parameter Real k = 1;
        parameter Real T = 0.01;
        parameter Integer initType = 0;
        parameter Real x_start = 0;
        parameter Real y_start = 0;
        extends Interfaces.SISO;
        Real x;
      equation
        der(x) = (u - x)/T;
        y = k/T*(u - x);
      end Derivative;
      block FirstOrder
        parameter Real k = 1;
        parameter Real T;
        parameter Integer initType = 0;
        parameter Real y_start = 0;
        extends Interfaces.SISO;
      equation
        der(y) = (k*u - y)/T;
      end FirstOrder;
      block SecondOrder
        parameter Real k = 1;
        parameter Real w;
        parameter Real D;
        parameter Integer initType = 0;
        parameter Real y_start = 0;
        parameter Real yd_start = 0;
        extends Interfaces.SISO;
        Real x2 "der(y)/w";
      equation
        der(y) = w*x2;
        der(x2) = w*(k*u - y - 2*D*x2);
      end SecondOrder;
      block StateSpace
        parameter Real A[:, size(A, 1)] = [1, 0; 0, 1];
        parameter Real B[size(A, 1), :] = [1; 1];
        parameter Real C[:, size(A, 1)] = [1, 1];
        parameter Real D[size(C, 1), size(B, 2)] = zeros(size(C, 1), size(B, 2));
        parameter Integer initType = 0;
        parameter Real x_start[:] = zeros(0);
        parameter Real y_start[:] = zeros(0);
        extends Interfaces.MIMO(final nin = size(B, 2), final nout = size(C, 1));
        Real x[size(A, 1)];
      equation
        der(x) = A*x + B*u;
        y = C*x + D*u;
      end StateSpace;
      block TransferFunction
        parameter Real b[:] = {1};
        parameter Real a[:] = {1};
        parameter Integer initType = 0;
        parameter Real x_start[:] = zeros(0);
        parameter Real y_start = 0;
        extends Interfaces.SISO;
      end TransferFunction;
    end Continuous;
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
    """The stub ``Modelica`` package (parsed once)."""
    return parse_text(_STUB, filename="<MSL stub>").classes[0]
