within ;
model ServoTF "Position servo, hand-written in TransferFunction form"
  // G(s) = K (1 - s/z) / ((1 + s/p) (s^2/wn^2 + 2 zeta s/wn + 1)), coefficients in rad/s,
  // expanded by hand:  b = K wn^2 p {-1/z, 1},
  //                    a = {1, p + 2 zeta wn, wn^2 + 2 zeta wn p, wn^2 p}.
  // States: poles at -zeta wn +- j wn sqrt(1 - zeta^2) and -p, a right-half-plane zero at z,
  // DC gain K.
  import Modelica.Constants.pi;
  import SI = Modelica.Units.SI;
  parameter SI.Frequency f_n = 2300 "Natural frequency of the servo mode";
  parameter Real zeta = 0.35 "Damping ratio";
  parameter SI.AngularFrequency wn = 2*pi*f_n;
  parameter SI.AngularFrequency p = 4.0e4 "Real pole (amplifier)";
  parameter SI.AngularFrequency z = 9.0e4 "Non-minimum-phase zero";
  parameter Real K = 0.98 "DC gain [m/m]";
  Modelica.Blocks.Interfaces.RealInput u(unit = "m") "Position command";
  Modelica.Blocks.Interfaces.RealOutput y(unit = "m") "Encoder position";
  Modelica.Blocks.Continuous.TransferFunction G(
    b = K*wn^2*p*{-1/z, 1},
    a = {1, p + 2*zeta*wn, wn^2 + 2*zeta*wn*p, wn^2*p},
    initType = Modelica.Blocks.Types.Init.InitialState);
equation
  connect(u, G.u);
  connect(G.y, y);
  annotation(Documentation(info = "<html><p>Test servo for ffc import-modelica.</p></html>"));
end ServoTF;
