within SoftArm.Components;
block CurvedSegment
  "Constant-curvature segment: inertia, Coriolis, gravity, damping and the equation of motion"
  parameter SoftArm.Types.Length L = 0.056 "Segment length";
  parameter SoftArm.Types.Mass m = 0.006 "Segment mass";
  parameter SoftArm.Types.Acceleration g = 9.81
    "Gravitational acceleration (along the undeformed, hanging axis)";
  parameter SoftArm.Types.RotationalDampingConstant D = 1.91e-5
    "Viscous bending damping";
  parameter SoftArm.Types.Angle q0 = 0 "Initial tip angle";
  parameter SoftArm.Types.AngularVelocity qd0 = 0
    "Initial tip angular velocity";
  SoftArm.Interfaces.RealInput u(unit="N.m") "Actuation bending moment"
    annotation (Placement(transformation(extent={{-140,40},{-100,80}})));
  SoftArm.Interfaces.RealInput tau_ext(unit="N.m")
    "External moment about the bending axis"
    annotation (Placement(transformation(extent={{-140,0},{-100,40}})));
  SoftArm.Interfaces.RealInput tau_tip(unit="N.m")
    "Moment of the tip force, J(q)^T*F"
    annotation (Placement(transformation(extent={{-140,-40},{-100,0}})));
  SoftArm.Interfaces.RealInput tau_el(unit="N.m")
    "Elastic restoring moment, alpha*K*q + (1-alpha)*K*z"
    annotation (Placement(transformation(extent={{-140,-80},{-100,-40}})));
  SoftArm.Interfaces.RealOutput q(unit="rad", start=q0, fixed=true)
    "Tip angle (curvature times length)"
    annotation (Placement(transformation(extent={{90,20},{130,60}})));
  SoftArm.Interfaces.RealOutput qd(unit="rad/s", start=qd0, fixed=true)
    "Tip angular velocity"
    annotation (Placement(transformation(extent={{90,-60},{130,-20}})));
  SoftArm.Types.MomentOfInertia M "Generalised inertia M(q)";
  Real dMdq(unit="kg.m2/rad") "Derivative dM/dq";
  SoftArm.Types.RotationalDampingConstant C
    "Coriolis/centrifugal coefficient C(q,qd) = 0.5*dM/dq*qd";
  SoftArm.Types.Torque G "Gravity moment G(q)";
equation
  M = L^2*m*(q^4/25920 - q^2/504 + 1/20);
  dMdq = L^2*m*(q^3/6480 - q/252);
  C = 0.5*dMdq*qd;
  G = L*g*m*(q^5/6720 - q^3/180 + q/12);
  der(q) = qd;
  der(qd) = (u + tau_ext + tau_tip - tau_el - (C + D)*qd - G)/M;
  annotation (
    Icon(coordinateSystem(extent={{-100,-100},{100,100}}), graphics={
      Rectangle(extent={{-100,100},{100,-100}}, lineColor={0,0,127},
        fillColor={255,255,255}, fillPattern=FillPattern.Solid),
      Text(extent={{-150,150},{150,110}}, textString="%name", textColor={0,0,255}),
      Text(extent={{-90,40},{90,-40}}, textString="M(q)", textColor={0,0,0})}),
    Documentation(info="<html>
<p>Rigid-body part of the one-segment model (paper eq. 1): a distributed-mass
constant-curvature arc that hangs down, gravity along the undeformed axis,
expanded in a Taylor series of the tip angle q:</p>
<pre>  M(q)    = L^2*m*(q^4/25920 - q^2/504 + 1/20)
  dM/dq   = L^2*m*(q^3/6480 - q/252)
  C(q,qd) = 0.5*dM/dq*qd
  G(q)    = L*g*m*(q^5/6720 - q^3/180 + q/12)

  dq/dt   = qd
  M(q)*dqd/dt = u + tau_ext + tau_tip - tau_el - (C(q,qd) + D)*qd - G(q)</pre>
<p>C*qd = 0.5*M'(q)*qd^2 is the one-degree-of-freedom Coriolis/centrifugal
term (the paper prints the opposite sign; its size, about 4e-8 N.m.s, is
negligible next to D). M(q) &gt; 0 for every q.</p>
</html>"));
end CurvedSegment;
