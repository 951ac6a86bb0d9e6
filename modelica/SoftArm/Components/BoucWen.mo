within SoftArm.Components;
block BoucWen "Bouc-Wen hysteresis state (Song and Der Kiureghian notation)"
  parameter SoftArm.Types.DimensionlessRatio A = 0.15
    "Gain of the rate term A*v (A > 0)";
  parameter SoftArm.Types.DimensionlessRatio beta = 0.98
    "Coefficient of the |v|*|z|^(n-1)*z term";
  parameter SoftArm.Types.DimensionlessRatio gamma = 0.25
    "Coefficient of the v*|z|^n term";
  parameter SoftArm.Types.DimensionlessRatio n = 3
    "Exponent, a real number n > 0";
  parameter SoftArm.Types.Angle z0 = 0 "Initial value of z";
  SoftArm.Interfaces.RealInput v(unit="rad/s")
    "Driving rate (the bending rate qd)"
    annotation (Placement(transformation(extent={{-140,-20},{-100,20}})));
  SoftArm.Interfaces.RealOutput z(unit="rad", start=z0, fixed=true)
    "Bouc-Wen hysteresis state"
    annotation (Placement(transformation(extent={{90,-20},{130,20}})));
equation
  // |z|^(n-1)*z is written sign(z)*|z|^n: for a real n the power is only
  // ever taken of a non-negative number, and it is 0 (not NaN) at z = 0.
  // sign(z)*|z|^n is continuous (and zero) where sign switches, so no event
  // is needed there: noEvent says so.
  der(z) = A*v - beta*abs(v)*noEvent(sign(z))*abs(z)^n - gamma*v*abs(z)^n;
  annotation (
    Icon(coordinateSystem(extent={{-100,-100},{100,100}}), graphics={
      Rectangle(extent={{-100,100},{100,-100}}, lineColor={0,0,127},
        fillColor={255,255,255}, fillPattern=FillPattern.Solid),
      Text(extent={{-150,150},{150,110}}, textString="%name", textColor={0,0,255}),
      Text(extent={{-90,40},{90,-40}}, textString="z(t)", textColor={0,0,0})}),
    Documentation(info="<html>
<p>Bouc-Wen model of the hysteretic part of the elastic moment, in the
notation of Song and Der Kiureghian (2006):</p>
<pre>  dz/dt = A*v - beta*|v|*|z|^(n-1)*z - gamma*v*|z|^n,   z(0) = z0</pre>
<p>with the driving rate v = dq/dt. The term |z|^(n-1)*z is evaluated as
sign(z)*|z|^n, which is the same function for every real n &gt; 0 and never
raises a negative number to a real power. With beta &gt; gamma, z stays in
|z| &lt;= (A/(beta+gamma))^(1/n) when it starts there.</p>
<p>Defaults: the paper's identified values A = 0.15, beta = 0.98,
gamma = 0.25, n = 3.</p>
</html>"));
end BoucWen;
