within SoftArm.Components;
block HystereticStiffness
  "Elastic moment alpha*K(q)*q + (1-alpha)*K(q)*z with polynomial stiffness K"
  parameter SoftArm.Types.DimensionlessRatio alpha = 0.62
    "Share of the non-hysteretic elastic moment, 0 < alpha < 1";
  parameter SoftArm.Types.RotationalSpringConstant k[6] = {0.91e-4, 21e-4,
    21e-4, 18e-4, 7.3e-4, 1.2e-4}
    "Coefficients of K(s) = k[1] + k[2]*s + ... + k[6]*s^5 (s dimensionless)";
  parameter Boolean symmetricStiffness = true
    "= true: K evaluated at s = |q| (same stiffness both ways); false: at s = q";
  SoftArm.Interfaces.RealInput q(unit="rad") "Tip angle"
    annotation (Placement(transformation(extent={{-140,20},{-100,60}})));
  SoftArm.Interfaces.RealInput z(unit="rad") "Bouc-Wen hysteresis state"
    annotation (Placement(transformation(extent={{-140,-60},{-100,-20}})));
  SoftArm.Interfaces.RealOutput tau_el(unit="N.m") "Elastic restoring moment"
    annotation (Placement(transformation(extent={{90,-20},{130,20}})));
  SoftArm.Types.RotationalSpringConstant K "Bending stiffness K(q)";
  SoftArm.Types.DimensionlessRatio s "Argument of the stiffness polynomial";
protected
  constant SoftArm.Types.Angle qMax = 1.5707963267948966
    "The model's angle range is |q| <= qMax (pi/2), where K must be positive";
  constant SoftArm.Types.DimensionlessRatio h = qMax/2
    "Half of the angle range: K is checked on [0, h] and [h, 2*h] of |q|";
  final parameter SoftArm.Types.RotationalSpringConstant dRise1_0 =
    k[1] "Taylor coefficient 0 of K(s), 0 <= s <= h, scaled by h^0";
  final parameter SoftArm.Types.RotationalSpringConstant dRise1_1 =
    h*k[2] "Taylor coefficient 1 of K(s), 0 <= s <= h, scaled by h^1";
  final parameter SoftArm.Types.RotationalSpringConstant dRise1_2 =
    h^2*k[3] "Taylor coefficient 2 of K(s), 0 <= s <= h, scaled by h^2";
  final parameter SoftArm.Types.RotationalSpringConstant dRise1_3 =
    h^3*k[4] "Taylor coefficient 3 of K(s), 0 <= s <= h, scaled by h^3";
  final parameter SoftArm.Types.RotationalSpringConstant dRise1_4 =
    h^4*k[5] "Taylor coefficient 4 of K(s), 0 <= s <= h, scaled by h^4";
  final parameter SoftArm.Types.RotationalSpringConstant dRise1_5 =
    h^5*k[6] "Taylor coefficient 5 of K(s), 0 <= s <= h, scaled by h^5";
  final parameter Boolean positiveRise1 = dRise1_0 > 0 and dRise1_0 + dRise1_1/5 > 0 and dRise1_0 + 2*dRise1_1/5 + dRise1_2/10 > 0
    and dRise1_0 + 3*dRise1_1/5 + 3*dRise1_2/10 + dRise1_3/10 > 0
    and dRise1_0 + 4*dRise1_1/5 + 3*dRise1_2/5 + 2*dRise1_3/5 + dRise1_4/5 > 0
    and dRise1_0 + dRise1_1 + dRise1_2 + dRise1_3 + dRise1_4 + dRise1_5 > 0
    "= true: the Bernstein coefficients of K(s), 0 <= s <= h are all positive";
  final parameter SoftArm.Types.RotationalSpringConstant dRise2_0 =
    k[1] + h*(k[2] + h*(k[3] + h*(k[4] + h*(k[5] + h*k[6])))) "Taylor coefficient 0 of K(s), h <= s <= 2*h, scaled by h^0";
  final parameter SoftArm.Types.RotationalSpringConstant dRise2_1 =
    h*(k[2] + h*(2*k[3] + h*(3*k[4] + h*(4*k[5] + 5*h*k[6])))) "Taylor coefficient 1 of K(s), h <= s <= 2*h, scaled by h^1";
  final parameter SoftArm.Types.RotationalSpringConstant dRise2_2 =
    h^2*(k[3] + h*(3*k[4] + h*(6*k[5] + 10*h*k[6]))) "Taylor coefficient 2 of K(s), h <= s <= 2*h, scaled by h^2";
  final parameter SoftArm.Types.RotationalSpringConstant dRise2_3 =
    h^3*(k[4] + h*(4*k[5] + 10*h*k[6])) "Taylor coefficient 3 of K(s), h <= s <= 2*h, scaled by h^3";
  final parameter SoftArm.Types.RotationalSpringConstant dRise2_4 =
    h^4*(k[5] + 5*h*k[6]) "Taylor coefficient 4 of K(s), h <= s <= 2*h, scaled by h^4";
  final parameter SoftArm.Types.RotationalSpringConstant dRise2_5 =
    h^5*k[6] "Taylor coefficient 5 of K(s), h <= s <= 2*h, scaled by h^5";
  final parameter Boolean positiveRise2 = dRise2_0 > 0 and dRise2_0 + dRise2_1/5 > 0 and dRise2_0 + 2*dRise2_1/5 + dRise2_2/10 > 0
    and dRise2_0 + 3*dRise2_1/5 + 3*dRise2_2/10 + dRise2_3/10 > 0
    and dRise2_0 + 4*dRise2_1/5 + 3*dRise2_2/5 + 2*dRise2_3/5 + dRise2_4/5 > 0
    and dRise2_0 + dRise2_1 + dRise2_2 + dRise2_3 + dRise2_4 + dRise2_5 > 0
    "= true: the Bernstein coefficients of K(s), h <= s <= 2*h are all positive";
  final parameter SoftArm.Types.RotationalSpringConstant dFall1_0 =
    k[1] "Taylor coefficient 0 of K(-s), 0 <= s <= h, scaled by h^0";
  final parameter SoftArm.Types.RotationalSpringConstant dFall1_1 =
    h*(-k[2]) "Taylor coefficient 1 of K(-s), 0 <= s <= h, scaled by h^1";
  final parameter SoftArm.Types.RotationalSpringConstant dFall1_2 =
    h^2*k[3] "Taylor coefficient 2 of K(-s), 0 <= s <= h, scaled by h^2";
  final parameter SoftArm.Types.RotationalSpringConstant dFall1_3 =
    h^3*(-k[4]) "Taylor coefficient 3 of K(-s), 0 <= s <= h, scaled by h^3";
  final parameter SoftArm.Types.RotationalSpringConstant dFall1_4 =
    h^4*k[5] "Taylor coefficient 4 of K(-s), 0 <= s <= h, scaled by h^4";
  final parameter SoftArm.Types.RotationalSpringConstant dFall1_5 =
    h^5*(-k[6]) "Taylor coefficient 5 of K(-s), 0 <= s <= h, scaled by h^5";
  final parameter Boolean positiveFall1 = dFall1_0 > 0 and dFall1_0 + dFall1_1/5 > 0 and dFall1_0 + 2*dFall1_1/5 + dFall1_2/10 > 0
    and dFall1_0 + 3*dFall1_1/5 + 3*dFall1_2/10 + dFall1_3/10 > 0
    and dFall1_0 + 4*dFall1_1/5 + 3*dFall1_2/5 + 2*dFall1_3/5 + dFall1_4/5 > 0
    and dFall1_0 + dFall1_1 + dFall1_2 + dFall1_3 + dFall1_4 + dFall1_5 > 0
    "= true: the Bernstein coefficients of K(-s), 0 <= s <= h are all positive";
  final parameter SoftArm.Types.RotationalSpringConstant dFall2_0 =
    k[1] + h*((-k[2]) + h*(k[3] + h*((-k[4]) + h*(k[5] + h*(-k[6]))))) "Taylor coefficient 0 of K(-s), h <= s <= 2*h, scaled by h^0";
  final parameter SoftArm.Types.RotationalSpringConstant dFall2_1 =
    h*((-k[2]) + h*(2*k[3] + h*(3*(-k[4]) + h*(4*k[5] + 5*h*(-k[6]))))) "Taylor coefficient 1 of K(-s), h <= s <= 2*h, scaled by h^1";
  final parameter SoftArm.Types.RotationalSpringConstant dFall2_2 =
    h^2*(k[3] + h*(3*(-k[4]) + h*(6*k[5] + 10*h*(-k[6])))) "Taylor coefficient 2 of K(-s), h <= s <= 2*h, scaled by h^2";
  final parameter SoftArm.Types.RotationalSpringConstant dFall2_3 =
    h^3*((-k[4]) + h*(4*k[5] + 10*h*(-k[6]))) "Taylor coefficient 3 of K(-s), h <= s <= 2*h, scaled by h^3";
  final parameter SoftArm.Types.RotationalSpringConstant dFall2_4 =
    h^4*(k[5] + 5*h*(-k[6])) "Taylor coefficient 4 of K(-s), h <= s <= 2*h, scaled by h^4";
  final parameter SoftArm.Types.RotationalSpringConstant dFall2_5 =
    h^5*(-k[6]) "Taylor coefficient 5 of K(-s), h <= s <= 2*h, scaled by h^5";
  final parameter Boolean positiveFall2 = dFall2_0 > 0 and dFall2_0 + dFall2_1/5 > 0 and dFall2_0 + 2*dFall2_1/5 + dFall2_2/10 > 0
    and dFall2_0 + 3*dFall2_1/5 + 3*dFall2_2/10 + dFall2_3/10 > 0
    and dFall2_0 + 4*dFall2_1/5 + 3*dFall2_2/5 + 2*dFall2_3/5 + dFall2_4/5 > 0
    and dFall2_0 + dFall2_1 + dFall2_2 + dFall2_3 + dFall2_4 + dFall2_5 > 0
    "= true: the Bernstein coefficients of K(-s), h <= s <= 2*h are all positive";
equation
  // With s = |q| only s >= 0 occurs; with s = q both signs do.
  // A polynomial lies in the convex hull of its Bernstein coefficients
  // b_j = sum_i C(j,i)/C(5,i)*d_i on an interval (d_i its Taylor
  // coefficients at the start, times the width^i), so all b_j > 0 proves it
  // positive there; b_0 and b_5 are its values at the ends.
  assert(positiveRise1 and positiveRise2 and (symmetricStiffness or
    (positiveFall1 and positiveFall2)),
    "the stiffness K(s) = k[1] + k[2]*s + ... + k[6]*s^5 must be positive over the model's angle range |q| <= pi/2 (s = |q|, or s = q when symmetricStiffness = false); checked by its Bernstein coefficients on [0, pi/4] and [pi/4, pi/2] of |q|");
  s = if symmetricStiffness then abs(q) else q;
  K = k[1] + s*(k[2] + s*(k[3] + s*(k[4] + s*(k[5] + s*k[6]))));
  tau_el = alpha*K*q + (1 - alpha)*K*z;
  annotation (
    Icon(coordinateSystem(extent={{-100,-100},{100,100}}), graphics={
      Rectangle(extent={{-100,100},{100,-100}}, lineColor={0,0,127},
        fillColor={255,255,255}, fillPattern=FillPattern.Solid),
      Text(extent={{-150,150},{150,110}}, textString="%name", textColor={0,0,255}),
      Text(extent={{-90,40},{90,-40}}, textString="K(q)", textColor={0,0,0})}),
    Documentation(info="<html>
<p>Elastic moment of the segment, split into a non-hysteretic part and a
Bouc-Wen part (paper eq. 1):</p>
<pre>  tau_el = alpha*K(q)*q + (1 - alpha)*K(q)*z
  K(q)   = k[1] + k[2]*s + k[3]*s^2 + k[4]*s^3 + k[5]*s^4 + k[6]*s^5
  s      = |q| if symmetricStiffness, else q</pre>
<p>The polynomial was identified for bending toward the pressurised chamber
(q &gt;= 0). Taken literally (symmetricStiffness = false) it is negative for
q &lt; -0.046 rad, which is unphysical; the default evaluates it at |q|.</p>
<p>An assert checks that K is positive over the model's angle range
|q| &lt;= pi/2 (s in [0, pi/2], or in [-pi/2, pi/2] when symmetricStiffness
= false): up to a quarter turn the truncated Taylor series of M(q) and G(q)
(<code>CurvedSegment</code>) are within 1e-3 (relative) of the closed forms
of the constant-curvature arc; beyond, G's error grows (1% at 2.52 rad,
4.7% at pi). The check is the sign of the Bernstein coefficients
of K on two halves of the range on each side: sufficient for positivity, so
a K that is positive but comes very close to zero inside the range can be
refused, while a K that is not positive somewhere in the range always is.
With the literal polynomial (symmetricStiffness = false) the default k is
refused, since K(-0.3) &lt; 0.
Defaults: k = (0.91, 21, 21, 18, 7.3, 1.2)*1e-4 N.m/rad, alpha = 0.62.</p>
</html>"));
end HystereticStiffness;
