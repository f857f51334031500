within ;
package VendorServo "Servo models written the way a machine builder writes them, with the Modelica Standard Library 4"
  extends Modelica.Icons.Package;
  import SI = Modelica.Units.SI;

  model Servo "Linear axis: a motor carriage driving a tool head through a compliant coupling, PID position loop"
    extends Modelica.Icons.Example;
    parameter SI.Mass m_motor = 0.5 "Motor carriage";
    parameter SI.Mass m_load = 0.1 "Tool head";
    parameter SI.TranslationalSpringConstant c = 4e4 "Coupling stiffness";
    parameter SI.TranslationalDampingConstant d = 20 "Coupling damping";
    parameter Real kp(unit = "N/m") = 2e3 "Position loop gain";
    parameter SI.Time Ti = 0.05 "Integral time";
    parameter SI.Time Td = 0.02 "Derivative time";
    parameter Real Nd = 5 "Derivative filter: the derivative acts up to Nd/Td";
    Modelica.Blocks.Interfaces.RealInput r(unit = "m") "Position command"
      annotation(Placement(transformation(extent = {{-140, -20}, {-100, 20}})));
    Modelica.Blocks.Interfaces.RealOutput y(unit = "m") "Motor encoder position"
      annotation(Placement(transformation(extent = {{100, -10}, {120, 10}})));
    Modelica.Blocks.Math.Feedback error "Command minus encoder";
    Modelica.Blocks.Continuous.PID controller(k = kp, Ti = Ti, Td = Td, Nd = Nd,
      initType = Modelica.Blocks.Types.Init.InitialState) "Position controller [N/m]";
    Modelica.Mechanics.Translational.Sources.Force motorForce "Linear motor";
    Modelica.Mechanics.Translational.Components.Mass motor(m = m_motor) "Motor carriage";
    Modelica.Mechanics.Translational.Components.SpringDamper coupling(c = c, d = d) "Coupling to the tool head";
    Modelica.Mechanics.Translational.Components.Mass load(m = m_load) "Tool head";
    Modelica.Mechanics.Translational.Sensors.PositionSensor encoder "Linear encoder on the carriage";
  equation
    connect(r, error.u1);
    connect(error.y, controller.u);
    connect(controller.y, motorForce.f);
    connect(motorForce.flange, motor.flange_a);
    connect(motor.flange_b, coupling.flange_a);
    connect(coupling.flange_b, load.flange_a);
    connect(motor.flange_b, encoder.flange);
    connect(encoder.s, error.u2);
    connect(encoder.s, y);
    annotation(Documentation(info = "<html><p>Closed loop from position command r to encoder position y.
      The motor mass m_motor is driven by the force of a PID controller on the position error and is coupled
      to the tool head m_load by a spring-damper (c, d); the encoder reads the motor carriage.</p>
      <p>Hand-derived transfer function (tests/test_modelica_msl.py): with the plant
      P(s) = (m_load s^2 + d s + c) / (s^2 (m_motor m_load s^2 + (m_motor + m_load)(d s + c))) and
      C(s) = kp (1 + 1/(Ti s) + Td s/(Td/Nd s + 1)), y/r = C P / (1 + C P).</p></html>"));
  end Servo;

  model SignalChain "Command shaping and loop blocks of Modelica.Blocks.Continuous in one chain"
    extends Modelica.Icons.Example;
    parameter Integer n = 3 "First-order stages";
    parameter SI.Frequency f_stage[n] = {150, 250, 400} "Corner frequencies of the stages";
    parameter SI.AngularFrequency w_notch = 2*Modelica.Constants.pi*600 "Notch frequency";
    parameter Real zeta_zero = 0.05 "Notch depth (damping of its zeros)";
    parameter Real zeta_pole = 0.5 "Notch width (damping of its poles)";
    Modelica.Blocks.Interfaces.RealInput u(unit = "m") "Command";
    Modelica.Blocks.Interfaces.RealOutput y(unit = "m") "Shaped command";
    Modelica.Blocks.Math.Feedback piError;
    Modelica.Blocks.Continuous.PI pi(k = 2, T = 0.1, initType = Modelica.Blocks.Types.Init.InitialState)
      "PI loop around a first-order actuator";
    Modelica.Blocks.Continuous.FirstOrder actuator(k = 1, T = 0.05, initType = Modelica.Blocks.Types.Init.SteadyState);
    Modelica.Blocks.Math.Feedback integratorError;
    Modelica.Blocks.Continuous.Integrator integrator(k = 30, use_reset = false, use_set = false,
      initType = Modelica.Blocks.Types.Init.InitialState, y_start = 0) "Integrator loop: 30/(s + 30)";
    Modelica.Blocks.Continuous.LowpassButterworth butterworth(n = 3, f = 200);
    Modelica.Blocks.Continuous.CriticalDamping critical(n = 2, f = 300);
    Modelica.Blocks.Continuous.Filter filter(analogFilter = Modelica.Blocks.Types.AnalogFilter.Butterworth,
      filterType = Modelica.Blocks.Types.FilterType.LowPass, order = 2, f_cut = 500);
    Modelica.Blocks.Continuous.TransferFunction stage[n](each b = {1},
      a = {{1/(2*Modelica.Constants.pi*f_stage[i]), 1} for i in 1:n},
      each initType = Modelica.Blocks.Types.Init.SteadyState) "First-order stages 1/(s/(2 pi f) + 1)";
    Modelica.Blocks.Continuous.StateSpace notch(
      A = [0, 1; -w_notch^2, -2*zeta_pole*w_notch], B = [0; 1], C = [0, 2*(zeta_zero - zeta_pole)*w_notch], D = [1],
      initType = Modelica.Blocks.Types.Init.SteadyState) "Notch (s^2 + 2 zeta_zero w s + w^2)/(s^2 + 2 zeta_pole w s + w^2)";
    Modelica.Blocks.Continuous.SecondOrder resonance(k = 1, w = 2*Modelica.Constants.pi*800, D = 0.3,
      final initType = Modelica.Blocks.Types.Init.SteadyState);
    Modelica.Electrical.PowerConverters.ACDC.Control.Filter measurementFilter(f = 100)
      "First-order lowpass and two allpass sections (the power converters' measurement filter)";
  equation
    connect(u, piError.u1);
    connect(piError.y, pi.u);
    connect(pi.y, actuator.u);
    connect(actuator.y, piError.u2);
    connect(actuator.y, integratorError.u1);
    connect(integratorError.y, integrator.u);
    connect(integrator.y, integratorError.u2);
    connect(integrator.y, butterworth.u);
    connect(butterworth.y, critical.u);
    connect(critical.y, filter.u);
    connect(filter.y, stage[1].u);
    for i in 1:n - 1 loop
      connect(stage[i].y, stage[i + 1].u);
    end for;
    connect(stage[n].y, notch.u[1]);
    connect(notch.y[1], resonance.u);
    connect(resonance.y, measurementFilter.u);
    connect(measurementFilter.y, y);
  end SignalChain;

  annotation(uses(Modelica(version = "4.1.0")), Documentation(info = "<html><p>Read with
    <code>ffc import-modelica examples/vendor_servo.mo --class VendorServo.Servo --library DIR --out servo.json</code>,
    DIR holding the Modelica Standard Library 4 source (or set MODELICAPATH).</p></html>"));
end VendorServo;
