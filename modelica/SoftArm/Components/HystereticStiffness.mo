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
equation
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
q &lt; -0.046 rad, which is unphysical; the default evaluates it at |q|.
Defaults: k = (0.91, 21, 21, 18, 7.3, 1.2)*1e-4 N.m/rad, alpha = 0.62.</p>
</html>"));
end HystereticStiffness;
