within ;
package BadServos "Servo models ffc import-modelica must refuse (tests/test_modelica_msl.py)"
  import SI = Modelica.Units.SI;

  model FrictionServo "Linear axis with friction on the tool head: a motor carriage driving a tool head through a compliant coupling, PID position loop"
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
    Modelica.Mechanics.Translational.Components.SupportFriction friction(f_pos = [0, 5; 1, 6]) "Friction of the tool head guide (to the machine frame)";
    Modelica.Mechanics.Translational.Sensors.PositionSensor encoder "Linear encoder on the carriage";
  equation
    connect(r, error.u1);
    connect(error.y, controller.u);
    connect(controller.y, motorForce.f);
    connect(motorForce.flange, motor.flange_a);
    connect(motor.flange_b, coupling.flange_a);
    connect(coupling.flange_b, load.flange_a);
    connect(load.flange_b, friction.flange_a);
    connect(motor.flange_b, encoder.flange);
    connect(encoder.s, error.u2);
    connect(encoder.s, y);
  end FrictionServo;

  model StopServo "Linear axis with a hard stop: a motor carriage driving a tool head through a compliant coupling, PID position loop"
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
    Modelica.Mechanics.Translational.Components.ElastoGap stop(c = 1e7, d = 1e3, s_rel0 = 1e-3) "Hard stop 1 mm ahead";
    Modelica.Mechanics.Translational.Components.Fixed frame;
    Modelica.Mechanics.Translational.Sensors.PositionSensor encoder "Linear encoder on the carriage";
  equation
    connect(r, error.u1);
    connect(error.y, controller.u);
    connect(controller.y, motorForce.f);
    connect(motorForce.flange, motor.flange_a);
    connect(motor.flange_b, coupling.flange_a);
    connect(coupling.flange_b, load.flange_a);
    connect(load.flange_b, stop.flange_a);
    connect(stop.flange_b, frame.flange);
    connect(motor.flange_b, encoder.flange);
    connect(encoder.s, error.u2);
    connect(encoder.s, y);
  end StopServo;

  annotation(uses(Modelica(version = "4.1.0")));
end BadServos;
