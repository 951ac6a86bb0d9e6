within SoftArm.Components;
block TipForceJacobian "Bending moment J(q)^T*F of an in-plane tip force"
  parameter SoftArm.Types.Length L = 0.056 "Segment length";
  SoftArm.Interfaces.RealInput q(unit="rad") "Tip angle"
    annotation (Placement(transformation(extent={{-140,40},{-100,80}})));
  SoftArm.Interfaces.RealInput F_x(unit="N")
    "Tip force, lateral component (in the bending plane)"
    annotation (Placement(transformation(extent={{-140,-20},{-100,20}})));
  SoftArm.Interfaces.RealInput F_y(unit="N")
    "Tip force along the undeformed, hanging axis (base to tip, with gravity)"
    annotation (Placement(transformation(extent={{-140,-80},{-100,-40}})));
  SoftArm.Interfaces.RealOutput tau(unit="N.m")
    "Moment of the tip force about the bending axis"
    annotation (Placement(transformation(extent={{90,-20},{130,20}})));
  SoftArm.Types.Length Jx "Jacobian dx_tip/dq";
  SoftArm.Types.Length Jy "Jacobian dy_tip/dq";
protected
  constant SoftArm.Types.Angle qSeries = 0.1
    "Below this |q| the Taylor series of Jx and Jy are used";
equation
  // The closed forms are 0/0 at q = 0 and Jy's numerator cancels (relative
  // error about 3*eps/q^2); below |q| = 0.1 the series, truncated after the
  // terms shown, are exact to 1e-14 relative and the closed forms to 3e-14
  // above it, so the switch is continuous to rounding. 1 - cos(q) is written 2*sin(q/2)^2 (no cancellation).
  // The series is the else-branch: a tool that evaluates the expression
  // before its relations are initialised (rumoca does) then gets a finite value.
  // Continuous at the switch, so it needs no event: noEvent.
  Jx = if noEvent(abs(q) >= qSeries) then L*(q*sin(q) - 2*sin(q/2)^2)/q^2
       else L*(1/2 - q^2/8 + q^4/144 - q^6/5760 + q^8/403200);
  Jy = if noEvent(abs(q) >= qSeries) then L*(q*cos(q) - sin(q))/q^2
       else L*(-q/3 + q^3/30 - q^5/840 + q^7/45360);
  tau = Jx*F_x + Jy*F_y;
  annotation (
    Icon(coordinateSystem(extent={{-100,-100},{100,100}}), graphics={
      Rectangle(extent={{-100,100},{100,-100}}, lineColor={0,0,127},
        fillColor={255,255,255}, fillPattern=FillPattern.Solid),
      Text(extent={{-150,150},{150,110}}, textString="%name", textColor={0,0,255}),
      Text(extent={{-90,40},{90,-40}}, textString="J^T F", textColor={0,0,0})}),
    Documentation(info="<html>
<p>An in-plane tip force F = (F_x, F_y) enters the equation of motion as the
moment tau = J(q)^T*F, with the tip position of the constant-curvature arc</p>
<pre>  p(q) = L*((1 - cos q)/q, sin q/q)
  Jx(q) = L*(q*sin q - (1 - cos q))/q^2   = L*(1/2 - q^2/8 + q^4/144 - ...)
  Jy(q) = L*(q*cos q - sin q)/q^2         = L*(-q/3 + q^3/30 - q^5/840 + ...)
  tau   = Jx*F_x + Jy*F_y</pre>
<p>x is lateral (in the bending plane), y along the undeformed, hanging axis
from base to tip. For |q| &lt; 0.1 the Taylor series (through q^8 for Jx and
q^7 for Jy) are used, which avoids the division by zero at q = 0 and the
cancellation of the closed form of Jy near it.</p>
</html>"));
end TipForceJacobian;
