within;
package MiniLib "Small library exercising what the exporter must handle"
  package Types "Derived types"
    type Angle = Real(final quantity="Angle", final unit="rad");
    type AngularVelocity = Real(final quantity="AngularVelocity", final unit="rad/s");
    type Torque = Real(final quantity="Torque", final unit="N.m");
    type Stiffness = Real(final unit="N.m/rad");
  end Types;

  package Interfaces "Short signal connectors, as in the MSL"
    connector RealInput = input Real "Input signal";
    connector RealOutput = output Real "Output signal";
  end Interfaces;

  block Spring "Linear spring with a stiffness polynomial in a Boolean-selected argument"
    parameter Types.Stiffness k[2] = {1.0, 0.0} "K(s) = k[1] + k[2]*s";
    parameter Boolean useAbs = true "= true: s = |q|";
    Interfaces.RealInput q(unit="rad") "Angle";
    Interfaces.RealOutput tau(unit="N.m") "Spring moment";
  equation
    tau = (k[1] + k[2]*(if useAbs then abs(q) else q))*q;
  end Spring;

  block Inertia "Integrates the angle and velocity of a rotating inertia"
    parameter Real J(unit="kg.m2") = 1 "Inertia";
    parameter Real d(unit="N.m.s/rad") = 0.5 "Damping";
    parameter Types.Angle q0 = 0 "Initial angle";
    Interfaces.RealInput tau(unit="N.m") "Applied moment";
    Interfaces.RealInput tau_spring(unit="N.m") "Spring moment";
    Interfaces.RealOutput q(unit="rad", start=q0, fixed=true) "Angle";
    Interfaces.RealOutput w(unit="rad/s", start=0, fixed=true) "Velocity";
  equation
    der(q) = w;
    J*der(w) = tau - tau_spring - d*w;
  end Inertia;

  model Oscillator "Damped oscillator: J q'' + d q' + k q = u"
    parameter Real J(unit="kg.m2") = 1 "Inertia";
    parameter Real d(unit="N.m.s/rad") = 0.5 "Damping";
    parameter Types.Stiffness k[2] = {4.0, 0.0} "Stiffness coefficients";
    parameter Boolean useAbs = true "= true: K evaluated at |q|";
    parameter Types.Angle q0 = 0.1 "Initial angle";
    Interfaces.RealInput u(unit="N.m", start=0) "Applied moment";
    Interfaces.RealOutput q(unit="rad") "Angle";
    Interfaces.RealOutput w(unit="rad/s") "Angular velocity";
    Inertia inertia(final J=J, final d=d, final q0=q0) "Mass and damper";
    Spring spring(final k=k, final useAbs=useAbs) "Spring";
  equation
    assert(J > 0, "J must be > 0");
    assert(d >= 0, "d must be >= 0");
    connect(u, inertia.tau);
    connect(spring.tau, inertia.tau_spring);
    connect(inertia.q, spring.q);
    connect(inertia.q, q);
    connect(inertia.w, w);
    annotation (experiment(StartTime=0, StopTime=10, Tolerance=1e-9, Interval=0.01),
      Documentation(info="<html><p>J*der(w) = u - k*q - d*w, der(q) = w.</p></html>"));
  end Oscillator;

  model LinearLoop "Two algebraic variables in one linear loop"
    parameter Real a = 2 "Coupling";
    input Real u "Input";
    output Real y "Output";
    Real x(start=1, fixed=true) "State";
    Real v1 "Loop variable 1";
    Real v2 "Loop variable 2";
  equation
    v1 + a*v2 = x;
    a*v1 - v2 = u;
    der(x) = -v1;
    y = v2;
  end LinearLoop;

  model InitialEquation "State initialised by an initial equation"
    parameter Real c = 3 "Initial value";
    Real x "State";
    output Real y "Output";
  initial equation
    x = 2*c;
  equation
    der(x) = -x;
    y = x;
  end InitialEquation;
  model ArrayStates "Array states with each-modifiers, set in a for loop"
    parameter Real a[2] = {1, 2} "Decay rates";
    parameter Real w0 = 3 "Initial value of w";
    Real x[2](each start = 1, each fixed = true) "Decaying states";
    Real w[2](each start = w0, each fixed = true) "States started at w0";
    output Real y "Sum of x";
  equation
    for i in 1:2 loop
      der(x[i]) = -a[i]*x[i];
      der(w[i]) = -w[i];
    end for;
    y = x[1] + x[2];
  end ArrayStates;
  model StateOutput "Outputs that are states themselves"
    parameter Real r = 0.5 "Decay rate";
    parameter Real x0 = 2 "Initial value of x";
    output Real x(start = x0, fixed = true) "Decaying output, start from a parameter";
    output Real z(start = 1, fixed = true) "Decaying output, fixed start";
  equation
    der(x) = -r*x;
    der(z) = -z;
  end StateOutput;
end MiniLib;
