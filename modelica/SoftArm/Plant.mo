within SoftArm;
model Plant
  "One-segment soft manipulator with hysteretic elasticity (Dias, Chen, Franco 2026, eq. 1)"
  parameter SoftArm.Types.Length L(min=0) = 0.056 "Segment length";
  parameter SoftArm.Types.Mass m(min=0) = 0.006 "Segment mass";
  parameter SoftArm.Types.Acceleration g = 9.81
    "Gravitational acceleration (along the undeformed, hanging axis)";
  parameter SoftArm.Types.RotationalDampingConstant D(min=0) = 1.91e-5
    "Viscous bending damping";
  parameter SoftArm.Types.DimensionlessRatio alpha(min=0, max=1) = 0.62
    "Share of the non-hysteretic elastic moment, 0 < alpha < 1";
  parameter SoftArm.Types.DimensionlessRatio A(min=0) = 0.15
    "Bouc-Wen gain of the rate term (A > 0)";
  parameter SoftArm.Types.DimensionlessRatio beta(min=0) = 0.98
    "Bouc-Wen coefficient of the |qd|*|z|^(n-1)*z term";
  parameter SoftArm.Types.DimensionlessRatio gamma(min=0) = 0.25
    "Bouc-Wen coefficient of the qd*|z|^n term";
  parameter SoftArm.Types.DimensionlessRatio n(min=0) = 3
    "Bouc-Wen exponent, a real number n > 0";
  parameter SoftArm.Types.RotationalSpringConstant k[6] = {0.91e-4, 21e-4,
    21e-4, 18e-4, 7.3e-4, 1.2e-4}
    "Stiffness coefficients, K(s) = k[1] + k[2]*s + ... + k[6]*s^5";
  parameter Boolean symmetricStiffness = true
    "= true: K evaluated at s = |q| (same stiffness both ways); false: at s = q";
  parameter SoftArm.Types.Angle q0 = 0 "Initial tip angle";
  parameter SoftArm.Types.AngularVelocity qd0 = 0
    "Initial tip angular velocity";
  parameter SoftArm.Types.Angle z0 = 0 "Initial Bouc-Wen state";

  SoftArm.Interfaces.RealInput u(unit="N.m", start=0)
    "Bending moment from the actuators"
    annotation (Placement(transformation(extent={{-140,60},{-100,100}})));
  SoftArm.Interfaces.RealInput tau_ext(unit="N.m", start=0)
    "External moment about the bending axis"
    annotation (Placement(transformation(extent={{-140,20},{-100,60}})));
  SoftArm.Interfaces.RealInput F_tip_x(unit="N", start=0)
    "Tip force, lateral component (in the bending plane)"
    annotation (Placement(transformation(extent={{-140,-60},{-100,-20}})));
  SoftArm.Interfaces.RealInput F_tip_y(unit="N", start=0)
    "Tip force along the undeformed, hanging axis (base to tip, with gravity)"
    annotation (Placement(transformation(extent={{-140,-100},{-100,-60}})));
  SoftArm.Interfaces.RealOutput q(unit="rad", displayUnit="deg") "Tip angle"
    annotation (Placement(transformation(extent={{90,40},{130,80}})));
  SoftArm.Interfaces.RealOutput qd(unit="rad/s") "Tip angular velocity"
    annotation (Placement(transformation(extent={{90,-20},{130,20}})));
  SoftArm.Interfaces.RealOutput z(unit="rad", displayUnit="deg")
    "Bouc-Wen hysteresis state (not measurable on the rig)"
    annotation (Placement(transformation(extent={{90,-80},{130,-40}})));

  SoftArm.Components.CurvedSegment segment(final L=L, final m=m, final g=g,
    final D=D, final q0=q0, final qd0=qd0)
    "Inertia, Coriolis, gravity, damping; integrates q and qd"
    annotation (Placement(transformation(extent={{-10,30},{30,70}})));
  SoftArm.Components.HystereticStiffness stiffness(final alpha=alpha,
    final k=k, final symmetricStiffness=symmetricStiffness)
    "Elastic moment"
    annotation (Placement(transformation(extent={{-10,-70},{30,-30}})));
  SoftArm.Components.BoucWen hysteresis(final A=A, final beta=beta,
    final gamma=gamma, final n=n, final z0=z0) "Bouc-Wen state z"
    annotation (Placement(transformation(extent={{40,-30},{80,10}})));
  SoftArm.Components.TipForceJacobian tipForce(final L=L)
    "Moment of the in-plane tip force"
    annotation (Placement(transformation(extent={{-70,-70},{-30,-30}})));
equation
  assert(alpha > 0, "alpha must be in (0, 1)");
  assert(alpha < 1, "alpha must be in (0, 1)");
  assert(n > 0, "n must be > 0");
  assert(L > 0, "L must be > 0");
  assert(m > 0, "m must be > 0");
  assert(D > 0, "D must be > 0");
  assert(A > 0, "A must be > 0");

  connect(u, segment.u)
    annotation (Line(points={{-100,80},{-14,62}}, color={0,0,127}));
  connect(tau_ext, segment.tau_ext)
    annotation (Line(points={{-100,40},{-14,54}}, color={0,0,127}));
  connect(tipForce.tau, segment.tau_tip)
    annotation (Line(points={{-28,-50},{-14,46}}, color={0,0,127}));
  connect(stiffness.tau_el, segment.tau_el)
    annotation (Line(points={{32,-50},{-14,38}}, color={0,0,127}));
  connect(segment.q, stiffness.q)
    annotation (Line(points={{32,58},{-14,-42}}, color={0,0,127}));
  connect(segment.q, tipForce.q)
    annotation (Line(points={{32,58},{-74,-38}}, color={0,0,127}));
  connect(F_tip_x, tipForce.F_x)
    annotation (Line(points={{-100,-40},{-74,-50}}, color={0,0,127}));
  connect(F_tip_y, tipForce.F_y)
    annotation (Line(points={{-100,-80},{-74,-62}}, color={0,0,127}));
  connect(segment.qd, hysteresis.v)
    annotation (Line(points={{32,42},{36,-10}}, color={0,0,127}));
  connect(hysteresis.z, stiffness.z)
    annotation (Line(points={{82,-10},{-14,-58}}, color={0,0,127}));
  connect(segment.q, q)
    annotation (Line(points={{32,58},{100,60}}, color={0,0,127}));
  connect(segment.qd, qd)
    annotation (Line(points={{32,42},{100,0}}, color={0,0,127}));
  connect(hysteresis.z, z)
    annotation (Line(points={{82,-10},{100,-60}}, color={0,0,127}));
  annotation (
    Icon(coordinateSystem(extent={{-100,-100},{100,100}}), graphics={
      Rectangle(extent={{-100,100},{100,-100}}, lineColor={0,0,127},
        fillColor={255,255,255}, fillPattern=FillPattern.Solid),
      Text(extent={{-150,150},{150,110}}, textString="%name", textColor={0,0,255}),
      Line(points={{0,-80},{0,-40}}, color={95,95,95}, thickness=1),
      Line(points={{0,-40},{20,0},{50,30},{80,45}}, color={95,95,95}, thickness=1,
        smooth=Smooth.Bezier)}),
    experiment(StartTime=0, StopTime=20, Tolerance=1e-8, Interval=0.01),
    Documentation(info="<html>
<p>One pneumatic soft segment bending in a plane, with constant curvature and
hysteretic elasticity (Dias, Chen, Franco, <i>Observer-Based Control of Soft
Manipulators with Hysteretic Elasticity</i>, Appl. Sci. 2026, eq. 1). States
q (tip angle), qd and the Bouc-Wen state z:</p>
<pre>  dq/dt  = qd
  dqd/dt = (u + tau_ext + Jx(q)*F_tip_x + Jy(q)*F_tip_y
            - alpha*K(q)*q - (1-alpha)*K(q)*z - (C(q,qd) + D)*qd - G(q))/M(q)
  dz/dt  = A*qd - beta*|qd|*|z|^(n-1)*z - gamma*qd*|z|^n</pre>
<p>with M, C, G from <code>Components.CurvedSegment</code>, K from
<code>Components.HystereticStiffness</code>, Jx, Jy from
<code>Components.TipForceJacobian</code>. Inputs: u, tau_ext [N.m],
F_tip_x, F_tip_y [N]. Outputs: q [rad], qd [rad/s], z [rad]. Parameter
defaults are the paper's identified values (section 4). Parameter domains
(alpha in (0, 1); n, L, m, D, A &gt; 0) are checked by asserts.</p>
<p>This model's interface is the interface of the SoftArm FMUs.</p>
</html>"));
end Plant;
